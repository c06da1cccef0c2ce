"""Jitted observation of MDP v2 (envs/mdp.py): one flat float32 row per stage, every entry scaled
from its measured distribution on the training draws (benchmarks/calibration/observation_scales.py
writes the scales; the task passes them in as ``scales``, columns SC_*), clipped to +-OBS_BOUND.

Columns (envs/task.observation_names_v2 names them):
  0  signed CEE / SC_CEE (mm)                     1  its rate along the normal / SC_RATE (mm/s)
  2, 3  axis tracking errors r - p / SC_TRACK (mm)  4, 5  sliding variables / SC_SIGMA (mm/s)
  6, 7  window mean and max of eps* / SC_WIN_MEAN, SC_WIN_MAX (mm)
  8  feedrate / SC_FEED (mm/s)    9  bounded curvature (-, +-1 at a cusp)    10 engaged (0 or 1)
  11 time to go: the run's remaining time / SC_TTG (s)
  then per preview point k = 1..n_preview at t + k preview_dt: feedrate, curvature, engaged
  then the tuned gains in force in action units (log(g / centre) / log(span), n_gains entries)
  then the 2 commands / SC_U (V), then ``extra`` (the last action where it differs from the gains).
"""
from numba import njit

from .layout import A_WIN_COUNT, A_WIN_ESTAR_MAX, A_WIN_ESTAR_SUM, S_M, S_M_END, S_PERR, S_SIGMA, S_U, TAU_S
from .observe import OBS_BOUND, _clip, _reference_features, cee_along_normal

SC_CEE = 0
SC_RATE = 1
SC_TRACK = 2
SC_SIGMA = 3
SC_WIN_MEAN = 4
SC_WIN_MAX = 5
SC_FEED = 6
SC_TTG = 7
SC_U = 8
N_SCALES = 9
#: the scales' names, in SC_* order (the calibration's JSON keys)
SCALE_NAMES = ("cee", "cee_rate", "tracking", "sigma", "window_mean", "window_max", "feedrate", "time_to_go",
               "command")
N_BASE_V2 = 12  # columns before the preview
PREVIEW_FIELDS = 3  # feedrate, curvature, engaged per preview point


@njit(cache=True)
def engaged_at(windows, n_windows, t):
    """1.0 if t lies in one of the first n_windows windows [t_on, t_off) (s), else 0.0."""
    for w in range(n_windows):
        if windows[w, 0] <= t < windows[w, 1]:
            return 1.0
    return 0.0


@njit(cache=True)
def observe_v2(G, F, S, A, scales, preview_dt, n_preview, windows, n_windows, gains_act, extra, out):
    """Fill the columns above of ``out`` (B rows); columns after them are left as they are.

    ``windows`` (B, W, 2) and ``n_windows`` (B,): each stage's engagement windows (s);
    ``gains_act`` (B, n_gains): where the tuned gains are, in action units; ``extra`` (B, m)."""
    n_gains = gains_act.shape[1]
    m = extra.shape[1]
    for b in range(G.shape[0]):
        t = S[b, S_M] * TAU_S
        feedrate, curv, nx, ny = _reference_features(G[b], F[b], t)
        cee, rate = cee_along_normal(S[b], nx, ny)
        out[b, 0] = _clip(cee / scales[SC_CEE])
        out[b, 1] = _clip(rate / scales[SC_RATE])
        out[b, 2] = _clip(S[b, S_PERR] / scales[SC_TRACK])
        out[b, 3] = _clip(S[b, S_PERR + 1] / scales[SC_TRACK])
        out[b, 4] = _clip(S[b, S_SIGMA] / scales[SC_SIGMA])
        out[b, 5] = _clip(S[b, S_SIGMA + 1] / scales[SC_SIGMA])
        count = A[b, A_WIN_COUNT]
        out[b, 6] = _clip(A[b, A_WIN_ESTAR_SUM] / max(count, 1.0) / scales[SC_WIN_MEAN])
        out[b, 7] = _clip(A[b, A_WIN_ESTAR_MAX] / scales[SC_WIN_MAX])
        out[b, 8] = _clip(feedrate / scales[SC_FEED])
        out[b, 9] = _clip(curv)
        out[b, 10] = engaged_at(windows[b], n_windows[b], t)
        left = (S[b, S_M_END] - S[b, S_M]) * TAU_S
        out[b, 11] = _clip(max(left, 0.0) / scales[SC_TTG])
        for k in range(n_preview):
            tk = t + (k + 1) * preview_dt
            f_k, c_k, _, _ = _reference_features(G[b], F[b], tk)
            j = N_BASE_V2 + PREVIEW_FIELDS * k
            out[b, j] = _clip(f_k / scales[SC_FEED])
            out[b, j + 1] = _clip(c_k)
            out[b, j + 2] = engaged_at(windows[b], n_windows[b], tk)
        g0 = N_BASE_V2 + PREVIEW_FIELDS * n_preview
        for j in range(n_gains):
            out[b, g0 + j] = gains_act[b, j]
        out[b, g0 + n_gains] = _clip(S[b, S_U] / scales[SC_U])
        out[b, g0 + n_gains + 1] = _clip(S[b, S_U + 1] / scales[SC_U])
        for j in range(m):
            out[b, g0 + n_gains + 2 + j] = extra[b, j]


__all__ = ["N_BASE_V2", "N_SCALES", "OBS_BOUND", "PREVIEW_FIELDS", "SCALE_NAMES", "engaged_at", "observe_v2"]
