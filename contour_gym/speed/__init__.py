"""Speed measurement: the jitted loop against its plain-Python twin, batching, start-up, the envs
(`contour-gym speed`; figures are medians and ratios taken in one run)."""
