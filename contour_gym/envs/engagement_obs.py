"""Where a scenario's tool cuts, in time: the engagement windows MDP v2's observation reads.

A toolpath draw (its contour a contours.toolpath.Toolpath on a planned feed profile) cuts along
its pieces with ``cutting`` (Toolpath.engaged_intervals), mapped through the feed plan to time
(contours/engagement.first_times); a plant with a cutting load carries its windows already
(PlantConfig.cutting_windows); anything else never engages ([]). Windows are [t_on, t_off) s.
"""
from typing import Any, Dict, List, Tuple

from ..contours.engagement import first_times

_CACHE: Dict[int, Tuple[Any, List[Tuple[float, float]]]] = {}


def engagement_windows_of(scenario: Any) -> List[Tuple[float, float]]:
    """The scenario's engagement windows (s), remembered per contour object (a draw reuses its
    programs' contours; the bisection costs about a millisecond a window)."""
    windows = tuple(getattr(scenario.plant, "cutting_windows", ()) or ())
    if windows:
        return [tuple(map(float, w)) for w in windows]
    contour = scenario.contour
    if not hasattr(contour, "engaged_intervals") or not hasattr(scenario.feed, "state"):
        return []
    key = id(scenario.feed)
    entry = _CACHE.get(key)
    if entry is None or entry[0] is not scenario.feed:
        intervals = contour.engaged_intervals()
        ends = first_times(scenario.feed, [x for iv in intervals for x in iv]) if intervals else []
        out = [(float(ends[2 * i]), float(ends[2 * i + 1])) for i in range(len(intervals))]
        if len(_CACHE) > 256:
            _CACHE.clear()
        entry = _CACHE[key] = (scenario.feed, [w for w in out if w[1] > w[0]])
    return list(entry[1])


__all__ = ["engagement_windows_of"]
