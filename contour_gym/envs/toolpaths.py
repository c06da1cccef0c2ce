"""The shipped G-code programs (contour_gym/shipped/toolpaths/*.nc) as episode scenarios.

Training programs (Toolpath-v0's draw when no program is given): a rectangular pocket
outline with sharp corners, a rounded rectangle (clockwise G2 arcs by I J and by R), a five-pointed
star (ten sharp corners), the lettering "CG" (two passes: arcs, a bar and a stroke) and a
hexagon in inches with incremental moves. Held out for evaluation only (the
"toolpath-test" suite): a gear profile (8 teeth of lines and arcs) and a keyhole slot
(two passes: half-circle ends by R, then a clockwise circle). Every pass of a program is
a case; each runs on its jerk-limited feed profile (contours.feed) at the programmed F.
"""
import os
from functools import lru_cache
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

from .. import contours
from ..contours.feed import plan_feed
from ..contours.gcode import program_source
from ..contours.programs import DEFAULT_BLEND_TOLERANCE
from ..validation import check_range

PROGRAM_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "shipped", "toolpaths")
TRAINING_PROGRAMS = ("pocket", "rounded_rectangle", "star", "lettering", "inch_incremental")
HELDOUT_PROGRAMS = ("gear", "slot")


def program_path(name: str) -> str:
    """The file of a shipped program (mm), by name."""
    known = TRAINING_PROGRAMS + HELDOUT_PROGRAMS
    if name not in known:
        raise ValueError(f"toolpath program {name!r} is not one of {', '.join(known)}")
    return os.path.join(PROGRAM_DIR, f"{name}.nc")


#: the longest run (s) a scenario may ask for, a fixed contour's feed or a program's planned
#: pass alike: 36,000 decisions of 10 ms, 3.6 M samples of the loop (100 us), which bounds the
#: memory of a run (its feasibility check, its batch, its log) as it does for the fixed contours
MAX_RUN_S = 360.0


def check_toolpath_args(blend_tolerance: float, feedrate_override: float) -> Tuple[float, float]:
    """blend_tolerance in [0, 10] mm and feedrate_override in (0, 10], validated (the override's
    bound for a given program is contours.feed.check_override's)."""
    return (check_range("blend_tolerance", blend_tolerance, 0.0, 10.0),
            check_range("feedrate_override", feedrate_override, 0.0, 10.0, low_open=True))


def check_run_length(feed: Any, program: str, pass_name: str, feedrate_override: float) -> None:
    """Refuse a planned pass longer than MAX_RUN_S, before any array of its length exists."""
    if feed.duration > MAX_RUN_S:
        raise ValueError(f"{program}: {pass_name} plans a run of {feed.duration:.4g} s ({feed.length:.4g} mm at up "
                         f"to {feed.peak_feed:.4g} mm/s, feedrate_override = {feedrate_override:g}); a run must be "
                         f"at most {MAX_RUN_S:g} s (36,000 decisions of 10 ms, as for the fixed contours): raise the "
                         f"program's F or feedrate_override, or split the pass")


@lru_cache(maxsize=64)
def _passes(text: str, file: Optional[str], blend_tolerance: float, feedrate_override: float) -> Tuple:
    """(path, feed) of every pass of a program's text (cached by the text, so an edited file is read anew)."""
    program = f"G-code file {file!r}" if file is not None else "the G-code program (text)"
    try:
        paths = contours.gcode_passes(text=text, blend_tolerance=blend_tolerance)
    except ValueError as exc:
        raise ValueError(f"G-code file {file!r}: {exc}" if file is not None else str(exc)) from None
    out = []
    for i, path in enumerate(paths):
        name = f"pass {i}" if len(paths) > 1 else "its pass"
        try:
            feed = plan_feed(path, feedrate_override=feedrate_override)
        except ValueError as exc:
            raise ValueError(f"{program}: {name}: {exc}") from None
        check_run_length(feed, program, name, feedrate_override)
        out.append((path, feed))
    return tuple(out)


def program_cases(source: Any, label: str, blend_tolerance: float = DEFAULT_BLEND_TOLERANCE,
                  feedrate_override: float = 1.0, pass_index: Optional[int] = None, *,
                  text: Optional[str] = None) -> List[Tuple[str, Any, Any]]:
    """(name, toolpath, feed profile) of every pass of a program, or of pass ``pass_index``
    only. The program is ``source`` (a path, or the text by contours.gcode.program_source's
    rule), or ``text=`` (source None). Every pass's planned run is at most MAX_RUN_S."""
    blend_tolerance, feedrate_override = check_toolpath_args(blend_tolerance, feedrate_override)
    program_text, file = program_source(source, text=text)
    passes = _passes(program_text, file, blend_tolerance, feedrate_override)
    if pass_index is not None:
        if isinstance(pass_index, bool) or not isinstance(pass_index, (int, np.integer)) or \
                not 0 <= pass_index < len(passes):
            raise ValueError(f"pass_index = {pass_index!r} must be an integer in [0, {len(passes) - 1}]: the "
                             f"program has {len(passes)} cutting pass{'es' if len(passes) != 1 else ''}")
        return [(f"{label} pass {pass_index}", *passes[pass_index])]
    return [(f"{label} pass {i}" if len(passes) > 1 else label, path, feed) for i, (path, feed) in enumerate(passes)]


def shipped_cases(names: Sequence[str], blend_tolerance: float = DEFAULT_BLEND_TOLERANCE,
                  feedrate_override: float = 1.0) -> List[Tuple[str, Any, Any]]:
    out = []
    for name in names:
        out += program_cases(program_path(name), name, blend_tolerance, feedrate_override)
    return out


def training_toolpath_cases(blend_tolerance: float = DEFAULT_BLEND_TOLERANCE,
                            feedrate_override: float = 1.0) -> List[Tuple[str, Any, Any]]:
    """Every pass of the training programs."""
    return shipped_cases(TRAINING_PROGRAMS, blend_tolerance, feedrate_override)


def heldout_toolpath_cases(blend_tolerance: float = DEFAULT_BLEND_TOLERANCE,
                           feedrate_override: float = 1.0) -> List[Tuple[str, Any, Any]]:
    """Every pass of the held-out programs: the "toolpath-test" evaluation suite."""
    return shipped_cases(HELDOUT_PROGRAMS, blend_tolerance, feedrate_override)
