"""Run one CEE over a given trajectory of positions, without any controller (estimator sweeps)."""
import numpy as np
from numba import njit

from .estimators import cee_dispatch, window_args
from .geometry import contour_eval
from .layout import C_WINDOW


@njit(cache=True)
def cee_over_trajectory(kind, g, C, theta_ref, theta_dot, px, py, theta_hat0):
    """The CEE vectors (mm) at every sample of a trajectory; the Newton kind warm-starts sample to sample.

    theta_ref, theta_dot: the reference parameter (rad) and its rate (rad/s) per sample;
    px, py: the positions (mm); theta_hat0: the Newton estimate before the first sample.
    """
    n = theta_ref.shape[0]
    out = np.empty((n, 2))
    th = theta_hat0
    filt = 0.0
    for m in range(n):
        rx, ry, d1x, d1y, d2x, d2y = contour_eval(g, theta_ref[m])
        win = window_args(C[C_WINDOW], d1x, d1y, d2x, d2y)
        th, filt, ex, ey, _ = cee_dispatch(kind, g, C, px[m], py[m], th, filt, theta_ref[m], theta_dot[m], rx, ry,
                                           win)
        out[m, 0] = ex
        out[m, 1] = ey
    return out
