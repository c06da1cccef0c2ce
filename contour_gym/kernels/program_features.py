"""What the controller knows of the program before it starts: the reference's peaks over the run.

A CNC interpolator parses and plans the whole program before the first move, so its cruise
feedrate, its sharpest curvature and its largest centripetal acceleration are known at rest.
They tell cases apart that the first observation's local reference features cannot: at t = 0
the feed is still on its start ramp, so every case looks nearly at rest (about 0.5 % of top
speed over the first 20 ms). Scales as in ``observe``: 100 mm/s, the bounded curvature
kappa R0 / (1 + kappa R0) with R0 = 10 mm, and 1000 mm/s^2.
"""
import numpy as np
from numba import njit

from .geometry import contour_eval
from .layout import TAU_S
from .feed_schedule import feed
from .observe import FEED_SCALE, OBS_BOUND, bounded_curvature

ACCEL_SCALE = 1000.0  # mm/s^2
N_PROGRAM_FEATURES = 3
PROGRAM_FEATURE_NAMES = ("program_feedrate_peak", "program_curvature_peak", "program_accel_peak")


@njit(cache=True)
def program_features(g, F, n_run_samples, n_points, out):
    """Fill out[0:3] with (peak feedrate / 100 mm/s, peak bounded curvature, peak normal
    acceleration / 1000 mm/s^2) of the reference over its run of n_run_samples samples,
    read at n_points evenly spaced times (ends included). Each is clipped to OBS_BOUND.

    The normal acceleration is |r' x r''| theta_dot^2 / |r'|, finite at a cusp, where the
    speed and the cross product vanish together; the curvature there is unbounded (1)."""
    t_end = (n_run_samples - 1) * TAU_S
    peak_feed = 0.0
    peak_curv = 0.0
    peak_acc = 0.0
    for i in range(n_points):
        t = t_end * i / (n_points - 1)
        theta, theta_dot, _ = feed(F, t)
        _, _, dx, dy, ddx, ddy = contour_eval(g, theta)
        speed = np.sqrt(dx * dx + dy * dy)
        cross = abs(dx * ddy - dy * ddx)
        feedrate = speed * abs(theta_dot)
        if speed > 1e-12:
            curv = bounded_curvature(cross / (speed * speed * speed))
            acc = cross / speed * theta_dot * theta_dot
        else:  # on a cusp
            curv = 1.0
            acc = 0.0
        peak_feed = max(peak_feed, feedrate)
        peak_curv = max(peak_curv, curv)
        peak_acc = max(peak_acc, acc)
    out[0] = min(peak_feed / FEED_SCALE, OBS_BOUND)
    out[1] = peak_curv
    out[2] = min(peak_acc / ACCEL_SCALE, OBS_BOUND)
