"""Bounding circles of a contour's pieces: they let the loop prove its contour error is global.

The parameter range is cut into leaves (equal pieces, also cut at the contour's
analytic break points such as cusps). Each leaf gets a circle (centre, radius, mm)
that holds every curve point of the leaf. A position p can only have a curve point
closer than d in a leaf whose circle passes within d of p; the loop refines only
those leaves (kernels/estimators.py: exact_contour_error).

Row layout: [n_leaves, then per leaf theta_a, theta_b, cx, cy, radius].
"""
import numpy as np

from ..contours import Contour

LEAF_FIELDS = 5
DEFAULT_LEAVES = 64
_SAMPLES_PER_LEAF = 65


def leaf_table(contour: Contour, n_leaves: int = DEFAULT_LEAVES) -> np.ndarray:
    """The bounding-circle row of a contour (see the module docstring)."""
    period = contour.period
    edges = np.linspace(0.0, period, n_leaves + 1)
    breaks = np.asarray(contour._breaks(), dtype=float)
    edges = np.unique(np.concatenate([edges, breaks[(breaks > 0.0) & (breaks < period)]]))
    a, b = edges[:-1], edges[1:]
    # every leaf's samples in one evaluation (the sums and maxima below are per leaf)
    theta = a[:, None] + (b - a)[:, None] * np.linspace(0.0, 1.0, _SAMPLES_PER_LEAF)[None, :]
    shape = theta.shape
    flat = theta.ravel()
    pts = contour.point(flat).reshape(shape + (2,))
    centre = contour.point(0.5 * (a + b))
    spacing = theta[:, 1] - theta[:, 0]
    speed = np.hypot(*contour.derivative(flat).T).reshape(shape).max(axis=1)
    accel = np.hypot(*contour.second_derivative(flat).T).reshape(shape).max(axis=1)
    # between two samples a point is within spacing/2 * (max speed) of one of them;
    # the max speed of the leaf exceeds the sampled one by at most spacing/2 * max |r''|
    # (doubled for safety, as |r''| too is sampled)
    slack = 0.5 * spacing * (speed + spacing * accel) + 1e-12
    radius = np.hypot(pts[..., 0] - centre[:, None, 0], pts[..., 1] - centre[:, None, 1]).max(axis=1) + slack
    leaves = np.column_stack([a, b, centre[:, 0], centre[:, 1], radius])
    return np.concatenate([[float(len(a))], leaves.ravel()])

