"""The metrics read off a run's full-rate trace: path deviation and the command's largest spectral line.

The kernel's accumulators (metrics.py) cost nothing per sample but see one sample at a time;
two of a machinist's figures need the whole run:

    path_deviation_max / _mean  the two-sided distance (mm) between the traced path (the true
                                table position) and the programmed path (path_deviation.py),
                                over the samples the accumulators count (after the start ramp)
    oscillation_v / _hz         the largest line (V peak, Hz) between 50 Hz and 2 kHz of the
                                command over the constant-feed part (spectrum.py); _axis 0 = x
                                oscillation_axis

The constant-feed part of a rate feed (sim.config.FeedConfig) is everything after its start
ramp; of a planned feed (contours.feed.FeedProfile, from rest to rest) it runs from the first
stretch at constant speed to the end of the last one, so the start from rest and the stop at the
end are left out (the feed may still change in between, at corners: slowly, under 50 Hz).

Both need a log of every sample (log_every = 1). A spectrum needs MIN_SAMPLES of the window;
a shorter window, or a run that diverged before it, reads NaN.
"""
import math
from typing import Any, Dict, Tuple

import numpy as np

from ..contours import Contour
from ..kernels import layout as K
from .path_deviation import path_deviation
from .spectrum import MIN_SAMPLES, oscillation

TRACE_KEYS = ("path_deviation_max", "path_deviation_mean", "oscillation_v", "oscillation_hz", "oscillation_axis")


def constant_feed_window(feed: Any) -> Tuple[float, float]:
    """(start, end) in s of a feed's constant-feed part: after a rate feed's ramp (to the end of the
    run, inf), or a planned feed's first to last stretch at constant speed ((nan, nan) if it has none)."""
    segments = getattr(feed, "segments", None)
    if segments is None:
        return float(feed.ramp_time), math.inf
    seg = np.asarray(segments, dtype=float)
    cruise = np.flatnonzero((seg[:, 2] > 0.0) & (seg[:, 3] == 0.0) & (seg[:, 4] == 0.0))
    if cruise.size == 0:
        return math.nan, math.nan
    first, last = int(cruise[0]), int(cruise[-1])
    end = float(seg[last + 1, 0]) if last + 1 < len(seg) else math.inf
    return float(seg[first, 0]), end


def _full_rate(log: np.ndarray) -> np.ndarray:
    """The logged rows of a stage (the rows the kernel wrote), checked to be one per sample."""
    log = np.asarray(log, dtype=float)
    if log.ndim != 2 or log.shape[1] != K.NL:
        raise ValueError(f"log must have shape (rows, {K.NL}) (kernels/layout.py LOG_*), got {log.shape}")
    rows = log[np.isfinite(log[:, K.LOG_T])]
    if rows.shape[0] > 1 and np.abs(np.diff(rows[:, K.LOG_T]) - K.TAU_S).max() > 1e-9:
        raise ValueError("log must hold every sample (log_every = 1): its rows are not 0.1 ms apart")
    return rows


def _unwrapped_foot(contour: Contour, xy: np.ndarray, theta_ref: float) -> float:
    """The foot parameter of xy on the contour, moved by whole periods to lie nearest theta_ref."""
    theta = float(contour.closest(xy)[0])
    if contour.closed:
        theta += contour.period * round((theta_ref - theta) / contour.period)
    return theta


def trace_metrics(log: np.ndarray, contour: Contour, feed: Any) -> Dict[str, float]:
    """TRACE_KEYS of one stage's run from its log of every sample (LOG_* rows, mm, V), the
    programmed ``contour`` (the path the contour error is measured against: a blended toolpath's
    programmed path) and the run's ``feed`` (FeedConfig or FeedProfile); mm, V, Hz."""
    rows = _full_rate(log)
    out = {k: math.nan for k in TRACE_KEYS}
    if rows.shape[0] == 0:
        return out
    t = rows[:, K.LOG_T]
    counted = rows[t >= float(feed.ramp_time)]  # the accumulators' samples (kernels/loop.py: t >= ramp)
    if counted.shape[0] > 0:
        xy = counted[:, [K.LOG_XT, K.LOG_YT]]
        lo = _unwrapped_foot(contour, xy[0], counted[0, K.LOG_THETA_REF])
        hi = _unwrapped_foot(contour, xy[-1], counted[-1, K.LOG_THETA_REF])
        # the programmed part the trace covers: a whole pass, or from the first sample's foot point
        # to the last's (a stage that never got going covers a point of it)
        whole = contour.closed and hi - lo >= contour.period
        span = None if whole else (lo, max(hi, lo + 1e-9))
        dev = path_deviation(contour, xy, span, traced_distance=counted[:, K.LOG_ESTAR_TRUE])
        out["path_deviation_max"] = dev["path_deviation_max"]
        out["path_deviation_mean"] = dev["path_deviation_mean"]
    out.update(steady_oscillation(rows, feed))
    return out


def steady_oscillation(log: np.ndarray, feed: Any) -> Dict[str, float]:
    """The command's largest line (oscillation_v, _hz, _axis: V peak, Hz) over the feed's
    constant-feed part of a log of every sample; NaN when that part is shorter than a spectrum."""
    rows = _full_rate(log)
    out = {k: math.nan for k in ("oscillation_v", "oscillation_hz", "oscillation_axis")}
    start, end = constant_feed_window(feed)
    if math.isfinite(start):
        t = rows[:, K.LOG_T]
        steady = rows[(t >= start) & (t < end)]
        if steady.shape[0] >= MIN_SAMPLES:
            out.update(oscillation(steady[:, [K.LOG_U1, K.LOG_U2]], K.TAU_S))
    return out
