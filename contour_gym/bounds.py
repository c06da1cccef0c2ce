"""Bounding circles of a contour's pieces: they let the loop prove its contour error is global.

The parameter range is cut into leaves (equal pieces, also cut at the contour's
analytic break points such as cusps). Each leaf gets a circle (centre, radius, mm)
that holds every curve point of the leaf. A position p can only have a curve point
closer than d in a leaf whose circle passes within d of p; the loop refines only
those leaves (kernels/estimators.py: exact_contour_error).

Row layout: [n_leaves, then per leaf theta_a, theta_b, cx, cy, radius].
"""
import numpy as np

LEAF_FIELDS = 5
DEFAULT_LEAVES = 64
_SAMPLES_PER_LEAF = 65


def leaf_table(contour, n_leaves: int = DEFAULT_LEAVES) -> np.ndarray:
    """The bounding-circle row of a contour (see the module docstring)."""
    period = contour.period
    edges = np.linspace(0.0, period, n_leaves + 1)
    breaks = np.asarray(contour._breaks(), dtype=float)
    edges = np.unique(np.concatenate([edges, breaks[(breaks > 0.0) & (breaks < period)]]))
    rows = [float(len(edges) - 1)]
    for a, b in zip(edges[:-1], edges[1:]):
        theta = np.linspace(a, b, _SAMPLES_PER_LEAF)
        pts = contour.point(theta)
        centre = contour.point(0.5 * (a + b))
        spacing = theta[1] - theta[0]
        speed = np.hypot(*contour.derivative(theta).T).max()
        accel = np.hypot(*contour.second_derivative(theta).T).max()
        # between two samples a point is within spacing/2 * (max speed) of one of them;
        # the max speed of the leaf exceeds the sampled one by at most spacing/2 * max |r''|
        # (doubled for safety, as |r''| too is sampled)
        slack = 0.5 * spacing * (speed + spacing * accel) + 1e-12
        radius = np.hypot(*(pts - centre).T).max() + slack
        rows += [a, b, centre[0], centre[1], radius]
    return np.array(rows)
