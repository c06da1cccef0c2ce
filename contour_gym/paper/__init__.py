"""The paper's experiments (Section V), their figures and `contour-gym reproduce`."""
