"""Jitted observation of the environments: one flat float32 row per stage, about unit size.

Columns (see OBS_NAMES; every entry is clipped to +-OBS_BOUND):
  0  signed CEE: |eps| with the sign of eps . n at the reference point, / CONTOUR_SCALE
  1  its rate: d/dt eps . n, / RATE_SCALE
  2  x tracking error r - p, / TRACK_SCALE          3  y tracking error
  4  x sliding variable sigma, / SIGMA_SCALE       5  y sliding variable
  6  window mean of eps*, / CONTOUR_SCALE          7  window max of eps*
  8  feedrate |dr/dt| at the reference point, / FEED_SCALE
  9  curvature at the reference point, kappa R0 / (1 + |kappa| R0), R0 = CURV_SCALE
  10, 11 ... feedrate and curvature at each preview point ahead
  then 5 gains (log(g / paper) / log(span)), the 2 commands / U_SCALE, and the last action.
"""
import numpy as np
from numba import njit

from .jit import njit_leaf

from .geometry import contour_eval
from .layout import A_WIN_COUNT, A_WIN_ESTAR_MAX, A_WIN_ESTAR_SUM, S_EPS, S_EPSD, S_M, S_PERR, S_SIGMA, S_U, TAU_S
from .feed_schedule import feed

CONTOUR_SCALE = 0.01  # mm (10 um)
RATE_SCALE = 1.0  # mm/s
TRACK_SCALE = 0.1  # mm
SIGMA_SCALE = 1.0  # mm/s
FEED_SCALE = 100.0  # mm/s
CURV_SCALE = 10.0  # mm
U_SCALE = 10.0  # V
OBS_BOUND = 10.0
N_BASE = 10  # columns 0..9 before the preview


@njit(cache=True)
def _clip(x):
    if x > OBS_BOUND:
        return OBS_BOUND
    if x < -OBS_BOUND:
        return -OBS_BOUND
    if x != x:  # NaN cannot reach here from a running stage; keep the row finite regardless
        return 0.0
    return x


@njit_leaf
def bounded_curvature(kappa):
    """kappa R0 / (1 + |kappa| R0), R0 = CURV_SCALE: about unit size, +-1 at a cusp."""
    return kappa * CURV_SCALE / (1.0 + abs(kappa) * CURV_SCALE)


@njit_leaf
def _reference_features(g, F, t):
    """(feedrate mm/s, bounded curvature, unit normal x, unit normal y) of the reference at time t."""
    theta, theta_dot, _ = feed(F, t)
    _, _, dx, dy, ddx, ddy = contour_eval(g, theta)
    speed_sq = dx * dx + dy * dy
    if speed_sq > 1e-24:
        speed = np.sqrt(speed_sq)
        kappa = (dx * ddy - dy * ddx) / (speed_sq * speed)
        nx = -dy / speed
        ny = dx / speed
    else:  # a cusp: the tangent's limit is along r''; curvature unbounded
        acc = np.sqrt(ddx * ddx + ddy * ddy) + 1e-300
        kappa = 1e300
        nx = -ddy / acc
        ny = ddx / acc
    return np.sqrt(speed_sq) * abs(theta_dot), bounded_curvature(kappa), nx, ny


@njit_leaf
def cee_along_normal(s_row, nx, ny):
    """(|eps| signed by the side of the unit normal (nx, ny) mm, the CEE's rate along it mm/s) of a
    stage's state row: the observations' first two entries before scaling (v1 and v2)."""
    ex = s_row[S_EPS]
    ey = s_row[S_EPS + 1]
    proj = ex * nx + ey * ny
    mag = np.sqrt(ex * ex + ey * ey)
    return (mag if proj >= 0.0 else -mag), s_row[S_EPSD] * nx + s_row[S_EPSD + 1] * ny


@njit(cache=True)
def observe(G, F, S, A, preview_dt, n_preview, last_action, tuned_gain_index, out):
    """Fill the first N_BASE + 2 n_preview + 5 + 2 + n_tuned columns of out; any after them
    (the program preview, fixed per episode) are left as they are.

    The gains block holds log(g / paper) / log(span) = the clipped action of each tuned gain
    (tuned_gain_index: its position among the 5) and 0 for the others."""
    n_tuned = last_action.shape[1]
    for b in range(G.shape[0]):
        t = S[b, S_M] * TAU_S
        feedrate, curv, nx, ny = _reference_features(G[b], F[b], t)
        cee, rate = cee_along_normal(S[b], nx, ny)
        out[b, 0] = _clip(cee / CONTOUR_SCALE)
        out[b, 1] = _clip(rate / RATE_SCALE)
        out[b, 2] = _clip(S[b, S_PERR] / TRACK_SCALE)
        out[b, 3] = _clip(S[b, S_PERR + 1] / TRACK_SCALE)
        out[b, 4] = _clip(S[b, S_SIGMA] / SIGMA_SCALE)
        out[b, 5] = _clip(S[b, S_SIGMA + 1] / SIGMA_SCALE)
        count = A[b, A_WIN_COUNT]
        out[b, 6] = _clip(A[b, A_WIN_ESTAR_SUM] / max(count, 1.0) / CONTOUR_SCALE)
        out[b, 7] = _clip(A[b, A_WIN_ESTAR_MAX] / CONTOUR_SCALE)
        out[b, 8] = _clip(feedrate / FEED_SCALE)
        out[b, 9] = _clip(curv)
        for k in range(n_preview):
            f_k, c_k, _, _ = _reference_features(G[b], F[b], t + (k + 1) * preview_dt)
            out[b, N_BASE + 2 * k] = _clip(f_k / FEED_SCALE)
            out[b, N_BASE + 2 * k + 1] = _clip(c_k)
        g0 = N_BASE + 2 * n_preview
        for k in range(5):
            out[b, g0 + k] = 0.0
        for j in range(n_tuned):
            out[b, g0 + tuned_gain_index[j]] = last_action[b, j]
        out[b, g0 + 5] = _clip(S[b, S_U] / U_SCALE)
        out[b, g0 + 6] = _clip(S[b, S_U + 1] / U_SCALE)
        for j in range(n_tuned):
            out[b, g0 + 7 + j] = last_action[b, j]
