"""When the tool cuts, in time: a toolpath's engaged stretches of arc length through its feed plan.

Toolpath.engaged_intervals() gives [(sigma_a, sigma_b)] mm of programmed arc length where the
tool cuts; the feed profile's sigma(t) (contours/feed.py, FeedProfile.state) is continuous and
non-decreasing, so each end maps to the first time sigma reaches it: t = min{t : sigma(t) >=
sigma_end}, found by bisection on [0, duration] (60 halvings: to the last bit of a run's
length). An interval reaching the path's end ends when the feed comes to rest there (a tool
at rest makes no chip, so no feed force). Windows are [t_on, t_off) s, as the kernel applies
them (a sample at t is engaged for t_on <= t < t_off). Two windows whose gap is shorter than
a sample (TAU_S) are merged (the gap holds at most one sample), and a window between two
samples that holds none is dropped (it would act on no sample). More windows than the
kernel's plant row holds (MAX_CUT_WINDOWS) is refused, never merged silently: the load would
act in the air.
"""
import math
from typing import Any, List, Sequence, Tuple

import numpy as np

from ..kernels.layout import MAX_CUT_WINDOWS, TAU_S

_BISECTIONS = 60


def first_times(profile: Any, sigma: Sequence[float]) -> np.ndarray:
    """For each arc length in ``sigma`` (mm), the first time (s) the profile's sigma(t) reaches
    it (0 for sigma <= sigma(0), the duration for sigma at or past the profile's end)."""
    target = np.asarray(sigma, dtype=np.float64).ravel()
    lo = np.zeros_like(target)
    hi = np.full_like(target, float(profile.duration))
    for _ in range(_BISECTIONS):  # invariant: sigma(lo) < target <= sigma(hi), or lo = 0 reaches it
        mid = 0.5 * (lo + hi)
        reached = profile.state(mid)[:, 0] >= target
        hi = np.where(reached, mid, hi)
        lo = np.where(reached, lo, mid)
    if not len(target):
        return target
    s0, s_end = profile.state(np.array([0.0, float(profile.duration)]))[:, 0]
    # the path's end: the feed comes to rest there, where sigma is flat to within float resolution
    # (microseconds before the end already read as L), so the end is the plan's duration itself
    return np.where(target <= s0, 0.0, np.where(target >= s_end, float(profile.duration), hi))


def engagement_windows(intervals: Sequence[Tuple[float, float]], profile: Any) -> List[Tuple[float, float]]:
    """The time windows [(t_on, t_off)] s of engaged arc-length intervals (mm) through a feed
    profile (anything with ``state(t)`` rows of sigma first, and ``duration`` s); see the module
    docstring for the merging and the refusal."""
    intervals = [(float(a), float(b)) for a, b in intervals]
    if not intervals:
        return []
    for i, (a, b) in enumerate(intervals):
        if not (math.isfinite(a) and math.isfinite(b) and 0.0 <= a <= b):
            raise ValueError(f"engaged interval {i} = ({a!r}, {b!r}) mm must have 0 <= sigma_a <= sigma_b")
    times = first_times(profile, [x for iv in intervals for x in iv]).reshape(-1, 2)
    merged: List[List[float]] = []
    for t_on, t_off in sorted(times.tolist()):
        if t_off <= t_on:
            continue
        if merged and t_on - merged[-1][1] < TAU_S:
            merged[-1][1] = max(merged[-1][1], t_off)
        else:
            merged.append([t_on, t_off])
    # a window acts on the samples m TAU_S in [t_on, t_off): none if both ends lie between the same two
    windows = [(a, b) for a, b in merged if math.ceil(b / TAU_S) > math.ceil(a / TAU_S)]
    if len(windows) > MAX_CUT_WINDOWS:
        raise ValueError(f"the toolpath enters the cut {len(windows)} times on its feed plan (gaps of a sample or "
                         f"more); the kernel holds at most {MAX_CUT_WINDOWS} engagement windows per run: split the "
                         f"program into passes with fewer cuts")
    return windows


def engaged_share(windows: Sequence[Tuple[float, float]], duration: float) -> float:
    """The share (-) of a run of ``duration`` s the windows (s) cover."""
    if duration <= 0.0:
        return 0.0
    return float(sum(min(b, duration) - min(a, duration) for a, b in windows) / duration)


def toolpath_windows(path: Any, profile: Any) -> List[Tuple[float, float]]:
    """A Toolpath's engagement windows (s) on its feed profile."""
    return engagement_windows(path.engaged_intervals(), profile)
