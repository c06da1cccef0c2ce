"""G-code interpreter: a program's text -> cutting passes of straight and circular moves.

Units are mm, s and rad throughout; the output is the programmed XY tool-centre path, each
move with its Z at both ends (mm), whether it cuts, and how it ends (exact stop, dwell,
blend tolerance). It reads what CAM programs and controllers write, following LinuxCNC's
interpreter (rs274ngc) word by word, and grbl's where LinuxCNC has no rule. No geometry
happens here (exact curves, distance, corner blending and feed planning belong to the
modules that consume these moves): this module only interprets. Tokenising is
gcode_words.py, arc centres and their tolerance gcode_arcs.py, reading the source
gcode_source.py.

Public API::

    read_program(source | path= | text=) -> str         the program text
    program_source(source | path= | text=) -> (text, file)   the text and the file it came from (or None)
    cutting_moves(source | path= | text=, stock_top_z=0) -> list      every cutting move (Line / Arc)
    move_passes(source | path= | text=, stock_top_z=0) -> list[Pass]  the moves split into passes
    passes_of_text(text, file=None, stock_top_z=0) -> list[Pass]      the same, of text already read
    read_passes(text, file=None, stock_top_z=0) -> (passes, notes)    passes and notes in one read
    program_notes(source | path= | text=, stock_top_z=0) -> list[str] what was ignored or assumed

``stock_top_z`` (mm, program coordinates, finite, in [-1000, 1000]; default 0, the CAM
convention that Z0 is the top of the stock) decides which moves cut (see Z and engagement).

Paths are paths, text is text: give exactly one of
* ``path=`` a file (``str`` or ``os.PathLike``), always read as a file, whatever its name holds
  (a newline included); a missing file or a folder is a ``ValueError`` naming it;
* ``text=`` the program text (``str``, or ``bytes`` decoded as UTF-8), never taken for a path;
* ``source`` (positional, the older form, kept for existing callers): an ``os.PathLike`` is a
  path and ``bytes`` are text; a ``str`` that names an existing file is that file, else a
  ``str`` containing a newline is text, else a one-line ``str`` is a one-line program unless
  it looks like a path (it ends in a G-code file suffix such as ``.nc``, or holds ``/`` or
  ``\\`` and no comment, which G-code words cannot hold), which is refused as ambiguous: a
  missing file, or text to pass as ``text=``.
Files are read as bytes and decoded as UTF-8 (a leading byte-order mark is dropped). Text
that is not UTF-8 raises ``ValueError``. Errors in a file's program name the file:
``G-code file 'part.nc': line N: ...``; errors in text start with ``line N: ...``.

Limits (a servo XY stage; every one a ``ValueError`` naming the line, the word and the range)
---------------------------------------------------------------------------------------------
* Feed: ``F`` must give a path speed in [MIN_FEED_MM_S, MAX_FEED_MM_S] = [0.01, 10,000] mm/s
  (0.6 mm/min to 600 m/min): below 0.01 mm/s a 10 mm move would take over 1000 s, longer
  than any episode may run (envs.toolpaths.MAX_RUN_S); above 10 m/s no stage's axis follows.
* Move length: a cutting move (line or arc) is at most MAX_MOVE_MM = 2000 mm, the travel of
  a large XY servo stage; a longer move is a wrong coordinate or unit (G20 for G21).
* Dwell: ``G4 P`` in [0, 3600] s, and the dwells at one move's end add up to at most 3600 s
  (pieces.MAX_DWELL_S). Blend tolerance: ``G64 P`` in [0, 10] mm (as Toolpath's).

Supported words (letters are case-insensitive; LinuxCNC's rule in brackets)
---------------------------------------------------------------------------
* Spaces and tabs outside comments are removed before a line is read [LinuxCNC strips them]:
  ``Z -110`` is Z-110, ``G 1`` is G1, and ``X1 0`` is X10 (as on LinuxCNC).
* Motion (modal; a line with only coordinates repeats the last motion mode):
  ``G0`` rapid, ``G1`` line, ``G2`` clockwise arc, ``G3`` counter-clockwise arc
  (``G00``..``G03`` too). There is no motion mode until the first G0..G3, so coordinates
  before it are an error. ``G1`` (or ``G0``) alone on a line only sets the mode.
* Planes: ``G17`` XY (the default); ``G18`` XZ and ``G19`` YZ are accepted for G0/G1 moves,
  whose XY projection is a line, but a G2/G3 in them is refused naming the line and the plane.
* Modes: ``G20``/``G21`` inch/mm (inch values x 25.4), ``G90``/``G91`` absolute/incremental
  X Y Z, ``G91.1`` (I J relative to the arc start, which is always the case here), ``G94`` feed
  per minute (the only feed mode).
* ``F`` feed, modal, in program units per minute, stored as mm/s (F600 in G21 = 10 mm/s;
  F10 in G20 = 25.4 * 10 / 60 mm/s). A feed keeps its mm/s value if the units change later.
* ``X Y Z`` end point, ``I J`` arc centre, ``R`` arc radius. ``K`` on a G17 arc (the centre's
  Z offset, nothing in XY) is ignored with a note; K anywhere else is refused.
* ``G4 P<s>`` dwell [LinuxCNC and grbl: P in seconds]: the feed stops at the end of the move
  before it and waits P s; ``G4 P0`` is an exact stop. It does not end the pass. It is
  recorded on that move's ``stop_after`` (two G4 in a row add up); a G4 with no cutting move
  before it in its pass (after a rapid or a Z move) is ignored with a note, the feed being at
  rest there. A G4 runs before the motion of its own line [LinuxCNC's order of execution].
* Path control [LinuxCNC group 13, in force until changed]: ``G61.1`` exact stop gives every
  move ``stop_after = 0`` (the feed stops at every move end); ``G61`` exact path gives every
  move ``tolerance = 0`` (no blend: the path is the programmed one, and the feed stops where
  the direction jumps, but not between tangent or co-linear moves, as LinuxCNC's G61);
  ``G64`` blends with the toolpath's default tolerance (``tolerance = None``); ``G64 P<tol>``
  blends within tol program units (``tolerance`` in mm) and ``G64 P0`` keeps corners sharp;
  its ``Q`` (naive-CAM tolerance) is accepted and ignored with a note.
* ``P`` only with G4 or G64; ``Q`` only with G64 or M67/M68; ``E`` only with M67/M68; ``H`` only
  with G43. G2/G3's P (turns) is refused.
* Spindle: ``M3``/``M4`` on, ``M5`` off (they decide which moves cut); ``S`` is ignored with a
  note.
* ``G53`` (machine coordinates, this line only) [LinuxCNC: with G0 or G1, not in G91]: a
  ``G53`` move in Z only (a tool-change retract such as ``G53 G0 Z0``) is a Z move to that Z
  taken in program coordinates (a note says so); a G53 move in X or Y is refused (it cannot
  be placed without the machine's offsets).
* ``G28``/``G30`` (return to a stored position) [LinuxCNC: a rapid to the intermediate point
  of its X Y Z words, in G90 or G91, then those axes, or all when none is given, to the stored
  position]: the stored position is not known, so it ends the pass, X/Y become unknown (a
  G1/G2/G3 from them is refused until an absolute G0/G1 gives X and Y) and Z becomes +inf
  (above the stock); a note says so. ``G28 G91 Z0`` (the common retract) is a Z move home.
* Accepted and ignored, each with a note: ``G40`` compensation off, ``G43`` (with ``H``) and
  ``G49`` tool length offsets (they move Z only), ``G54``..``G59`` and ``G59.1``..``G59.3``:
  no work offset is applied, every offset is zero and the program's coordinates are used as
  they stand; ``G80`` (no canned cycle can be active; it does not cancel the G0..G3 mode),
  ``G97`` (spindle RPM mode), ``G98``/``G99`` (canned-cycle return level), ``M0``/``M1`` pause
  (the operator's wait is not modelled), ``M6`` tool change, ``T`` (integer >= 0), ``M7``
  ``M8`` ``M9`` coolant, ``M67``/``M68`` analog output (laser power) with their ``E`` (output,
  integer >= 0) and ``Q`` (value) words, both required [LinuxCNC]. ``N`` (block number; must
  come first on its line) is ignored silently: ``line`` fields are source lines.
* ``M2``/``M30`` end the program: lines after it are not read (as on a controller).
* Comments ``( ... )`` (not nested) and ``;`` to the end of the line; blank lines; lines that
  are just ``%`` (tape start/end).

Z and engagement
----------------
* Every move carries ``z_start`` and ``z_end`` (mm). A G0 or G1 that changes only Z (plunge,
  retract, tab up or down) ends the pass, as a rapid does: XY stops for the Z move. A G1 or
  G2/G3 that moves in XY and Z (a ramp, a helix) stays in the pass; its XY path is the move.
* A move cuts (``cutting``) when the spindle is on (M3 or M4 in force, not M5) and either end
  is below the stock top (z < stock_top_z). A program that never turns the spindle on (a laser
  or a plotter) has no cutting move, and a note says so.

Notes
-----
Everything ignored or assumed is listed once per program and kind, in the order first met:
``"M8 (flood coolant) ignored: 3 times, first at line 12"``, plus notes on engagement such as
``"no spindle-on (M3/M4): no move counts as cutting"``.

Conventions
-----------
* The program starts at (0, 0) mm with Z = 0; the first G0/G1 gives the real start.
* Modes set on a line (G20/G21, G90/G91) apply to every word of that line, F and G64 P
  included. Then, in LinuxCNC's order: spindle, G4 dwell, plane, path control, motion, stops.
* ``I J`` are always relative to the arc's start point, as in the common G91.1 default,
  in both G90 and G91 (``G90.1`` absolute centres are rejected). A missing I or J is 0.
* A G1 whose XY and Z ends equal its start produces no move.
* Arcs: the end is kept as programmed; LinuxCNC's tolerance on it (gcode_arcs.py): an I J
  arc's two radii may differ by 0.0283 mm (G21) or 0.0718 mm (G20) and by 0.1 % of the radius,
  both, or by the older 1e-3 mm + 1e-6 x radius; an R arc's half chord may exceed |R| by
  0.00127 mm (or 1e-3 mm + 1e-6 x |R|), taken as a half circle. An I J end within 1e-6 mm of
  the start is a full circle (sweep 2*pi). A full circle cannot be given by R.
* A cutting move (G1/G2/G3 with any X Y Z I J R) before any F raises ``ValueError``.
* Passes: a G0 that moves, a Z-only G1, or any break of contiguity starts a new pass.
  Passes with no XY motion are dropped.

Errors
------
Every problem raises ``ValueError("line N: ...")`` naming the 1-based source line and the
offending word and why: G2/G3 in G18/G19, G41/G42, canned cycles (G73 G74 G76 G81..G89),
G90.1, G93/G95, G92 (offsets), G10, G53 in X/Y, a move from an unknown X/Y after G28/G30, any other G or M code
(M98/M99 subroutines among them), O-word subroutines ("O-word subroutines are not
supported"), ``#`` parameters ("# parameters are not supported"), ``[ ]`` expressions,
unsupported letters (A B C D L U V W ...), malformed numbers (``X1.2.3``, ``X--5``: "malformed
number"; ``X`` alone: "X has no number after it"), F <= 0, two words of one modal group
(e.g. two motion words, M3 and M5), a letter given twice, I/J/K/R outside G2/G3, both R and
I/J on one arc, G2/G3 with no X/Y/I/J/R or with no I/J/R, a zero radius, G4 without P,
P/Q/E/H without their codes, M67/M68 without E and Q, and bad comments.

Why a tokeniser of our own: the maintained PyPI parsers do not fit a strict reader.
``gcodeparser`` 0.3.0 (3-D-printer oriented) silently drops N words, lines with only
coordinates (modal motion), '%' lines and parenthesis comments, and returns ``X1.2.3`` as a
string; ``pygcode`` 0.2.1 (last released 2017, needs ``euclid3``/``six``/``argparse``) reads
``X1.2.3`` as X1.2 and skips the rest. Neither reports the line of a bad word.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field, replace
from typing import Union

from .gcode_arcs import arc_by_ij, arc_by_r
from .gcode_source import PATH_SUFFIXES, program_source, read_program
from .gcode_words import UNSIGNED_INT, Word, fail, line_words
from .pieces import MAX_DWELL_S

__all__ = ["Line", "Arc", "Pass", "Move", "read_program", "program_source", "cutting_moves", "move_passes",
           "passes_of_text", "read_passes", "program_notes",
           "MIN_FEED_MM_S", "MAX_FEED_MM_S", "MAX_MOVE_MM", "PATH_SUFFIXES"]

MM_PER_INCH = 25.4
S_PER_MIN = 60.0
TWO_PI = 2.0 * math.pi
MIN_FEED_MM_S = 0.01        # mm/s (0.6 mm/min): the slowest programmed path speed accepted
MAX_FEED_MM_S = 1e4         # mm/s (600 m/min): the fastest
MAX_MOVE_MM = 2000.0        # mm: the longest cutting move (line or arc), a large stage's travel
MAX_TOLERANCE_MM = 10.0     # mm: the largest G64 P, Toolpath's bound on a blend tolerance
MAX_STOCK_TOP_MM = 1000.0   # mm: |stock_top_z| bound, a large machine's Z travel

Point = tuple[float, float]


# ---------------------------------------------------------------------------------------
# Output types
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Line:
    """A straight cutting move (G1) from ``start`` to ``end`` (mm) at ``feed`` mm/s.

    ``z_start``/``z_end`` (mm) its Z at both ends; ``cutting`` whether it cuts (spindle on and
    below the stock top); ``stop_after`` None (no stop), 0.0 (exact stop) or the dwell (s) at
    its end; ``tolerance`` the blend tolerance (mm) of the join at its end, None for the
    toolpath's default."""

    start: Point
    end: Point
    feed: float  # programmed path speed, mm/s
    line: int    # 1-based source line
    z_start: float = 0.0
    z_end: float = 0.0
    cutting: bool = False
    stop_after: Union[float, None] = None
    tolerance: Union[float, None] = None

    @property
    def length(self) -> float:
        """Length, mm."""
        return math.dist(self.start, self.end)


@dataclass(frozen=True)
class Arc:
    """A circular cutting move in the XY plane (G2 clockwise, G3 counter-clockwise).

    ``centre`` is absolute (mm). A full circle has ``start == end``. ``radius`` (mm) is the
    distance from the centre to the start; ``sweep`` (rad) is signed, + for counter-clockwise,
    with magnitude in (0, 2*pi]. The other fields are Line's (a helix has z_end != z_start).
    """

    start: Point
    end: Point
    centre: Point
    ccw: bool    # True for G3
    feed: float  # programmed path speed, mm/s
    line: int    # 1-based source line
    z_start: float = 0.0
    z_end: float = 0.0
    cutting: bool = False
    stop_after: Union[float, None] = None
    tolerance: Union[float, None] = None

    @property
    def radius(self) -> float:
        """Radius, mm (centre to start)."""
        return math.dist(self.centre, self.start)

    @property
    def sweep(self) -> float:
        """Signed swept angle, rad: in (0, 2*pi] for G3, in [-2*pi, 0) for G2."""
        if self.start == self.end:
            return TWO_PI if self.ccw else -TWO_PI
        a0 = math.atan2(self.start[1] - self.centre[1], self.start[0] - self.centre[0])
        a1 = math.atan2(self.end[1] - self.centre[1], self.end[0] - self.centre[0])
        turn = (a1 - a0) % TWO_PI if self.ccw else (a0 - a1) % TWO_PI
        if turn == 0.0:  # distinct end points that round to one angle: nearly a full turn
            turn = TWO_PI
        return turn if self.ccw else -turn

    @property
    def length(self) -> float:
        """Arc length, mm."""
        return self.radius * abs(self.sweep)


Move = Union[Line, Arc]


@dataclass(frozen=True)
class Pass:
    """Contiguous cutting moves (each ``start`` equals the previous ``end``)."""

    moves: tuple
    first_line: int
    last_line: int


# ---------------------------------------------------------------------------------------
# G and M codes
# ---------------------------------------------------------------------------------------
_WORK_OFFSETS = ("G54", "G55", "G56", "G57", "G58", "G59", "G59.1", "G59.2", "G59.3")
_G_GROUP = {  # supported code -> modal group (two codes of one group on a line: error)
    "G0": "motion", "G1": "motion", "G2": "motion", "G3": "motion",
    "G4": "non-modal", "G53": "non-modal", "G28": "non-modal", "G30": "non-modal",
    "G17": "plane", "G18": "plane", "G19": "plane", "G20": "units", "G21": "units",
    "G90": "distance", "G91": "distance", "G91.1": "arc distance", "G94": "feed mode",
    "G40": "cutter compensation", "G43": "tool length offset", "G49": "tool length offset",
    "G61": "path control", "G61.1": "path control", "G64": "path control",
    "G80": "canned cycle", "G97": "spindle mode", "G98": "return mode", "G99": "return mode",
    **{code: "work offset" for code in _WORK_OFFSETS},
}
_G_REJECTED = {
    "G41": "(cutter compensation, left) is not supported; program the tool-centre path",
    "G42": "(cutter compensation, right) is not supported; program the tool-centre path",
    "G90.1": "(absolute arc centres) is not supported; I J are relative to the arc start",
    "G93": "(inverse-time feed) is not supported; only G94 (feed per minute)",
    "G95": "(feed per revolution) is not supported; only G94 (feed per minute)",
    "G92": "(coordinate system offset) is not supported: no offset is applied",
    "G10": "(setting offsets or tool tables) is not supported",
    **{f"G{n}": "(canned cycle) is not supported" for n in (73, 74, 76, *range(81, 90))},
}
_M_GROUP = {"M0": "stopping", "M1": "stopping", "M2": "stopping", "M30": "stopping",
            "M3": "spindle", "M4": "spindle", "M5": "spindle", "M6": "tool change",
            "M7": "coolant mist", "M8": "coolant flood", "M9": "coolant off",
            "M67": "analog output", "M68": "analog output"}
_M_REJECTED = {"M98": "(subroutine call) is not supported: give the program with its subroutines expanded",
               "M99": "(subroutine return) is not supported: give the program with its subroutines expanded"}
_M_END = {"M2", "M30"}
_OFFSET_DETAIL = "no work offset is applied (all offsets zero): the program's coordinates are used as they stand"
_IGNORED = {  # code or letter -> (the note's subject, a detail after its count)
    "G40": ("G40 (cutter compensation off) ignored", ""),
    "G43": ("G43 (tool length offset) with its H ignored", "it moves Z only"),
    "G49": ("G49 (tool length offset off) ignored", ""), "G80": ("G80 (canned cycle off) ignored", ""),
    "G97": ("G97 (spindle RPM mode) ignored", ""),
    "G98": ("G98 (canned-cycle return level) ignored", ""), "G99": ("G99 (canned-cycle return level) ignored", ""),
    "M0": ("M0 (program pause) ignored", "the operator's wait is not modelled"),
    "M1": ("M1 (optional pause) ignored", "the operator's wait is not modelled"),
    "M6": ("M6 (tool change) ignored", ""), "M7": ("M7 (mist coolant) ignored", ""),
    "M8": ("M8 (flood coolant) ignored", ""), "M9": ("M9 (coolant off) ignored", ""),
    "M67": ("M67 (analog output, synchronised: laser power) with its E and Q ignored", ""),
    "M68": ("M68 (analog output, immediate) with its E and Q ignored", ""),
    "S": ("S (spindle speed) ignored", ""), "T": ("T (tool select) ignored", ""),
    **{code: (f"{code} (work offset) ignored", _OFFSET_DETAIL) for code in _WORK_OFFSETS},
}
_LETTERS = set("GMNFSTXYZIJKRHPQE")
_AXES = set("XYZIJKR")
_PLANE_NAME = {"G18": "XZ", "G19": "YZ"}


def _check_codes(words: list[Word], line: int) -> tuple[dict[str, Word], dict[str, Word]]:
    """Validate G and M words; return (G words by modal group, M words by group)."""
    g_groups: dict[str, Word] = {}
    m_groups: dict[str, Word] = {}
    for w in words:
        if w.letter == "M":
            if w.code in _M_REJECTED:
                raise fail(line, f"{w.text} {_M_REJECTED[w.code]}")
            table, groups, kind = _M_GROUP, m_groups, "M"
        elif w.letter == "G":
            if w.code in _G_REJECTED:
                raise fail(line, f"{w.text} {_G_REJECTED[w.code]}")
            table, groups, kind = _G_GROUP, g_groups, "G"
        else:
            continue
        group = table.get(w.code)
        if group is None:
            raise fail(line, f"{w.text} is not a supported {kind} code")
        if group in groups:
            raise fail(line, f"two {group} words {groups[group].text} and {w.text} on one line")
        groups[group] = w
    return g_groups, m_groups


def _owner(w: Word, line: int, allowed: dict[str, str], present: set[str]) -> str:
    """The one code on the line that a P/Q/E/H word belongs to (error if none or two)."""
    owners = [code for code in allowed if code in present]
    if not owners:
        raise fail(line, f"{w.text} is only accepted with {' or '.join(f'{c} ({why})' for c, why in allowed.items())}")
    if len(owners) > 1:
        raise fail(line, f"{w.text} is ambiguous with both {owners[0]} and {owners[1]} on one line")
    return owners[0]


_OWNERS = {"P": {"G4": "dwell", "G64": "blend tolerance"},
           "Q": {"G64": "naive-CAM tolerance", "M67": "analog output", "M68": "analog output"},
           "E": {"M67": "analog output", "M68": "analog output"},
           "H": {"G43": "tool length offset"}}


def _check_letters(words: list[Word], line: int, codes: set[str]) -> dict[str, Word]:
    """Validate the value words (not G/M); return them by letter."""
    values: dict[str, Word] = {}
    for i, w in enumerate(words):
        if w.letter in "GM":
            continue
        if w.letter not in _LETTERS:
            raise fail(line, f"word {w.text} is not supported")
        if w.letter in values:
            raise fail(line, f"{w.text} given twice on one line ({values[w.letter].text} first)")
        values[w.letter] = w
        if w.letter == "N" and (i != 0 or not UNSIGNED_INT.fullmatch(w.text[1:])):
            raise fail(line, f"{w.text}: N must be the first word, an unsigned integer")
        if w.letter in "TE" and not UNSIGNED_INT.fullmatch(w.text[1:]):
            raise fail(line, f"{w.text}: {w.letter} must be an unsigned integer")
        if w.letter == "S" and w.value < 0:
            raise fail(line, f"{w.text}: S must be >= 0")
        if w.letter == "F" and w.value <= 0:
            raise fail(line, f"{w.text}: F must be > 0")
        if w.letter in _OWNERS:
            _owner(w, line, _OWNERS[w.letter], codes)
    for code in ("M67", "M68"):
        if code in codes and not {"E", "Q"} <= values.keys():
            raise fail(line, f"{code} needs E (the output number) and Q (the value)")
    return values


# ---------------------------------------------------------------------------------------
# Interpretation
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Break:
    """A G0 that moved, or a Z-only G1: it ends the pass."""

    line: int


class _Notes:
    """What the reader ignored or assumed: one note per kind, with its count and first line."""

    def __init__(self) -> None:
        self._seen: dict[str, list] = {}

    def add(self, subject: str, line: int, detail: str = "") -> None:
        entry = self._seen.setdefault(subject, [0, line, detail])
        entry[0] += 1

    def lines(self) -> list[str]:
        return [f"{subject}: {count} time{'s' if count != 1 else ''}, first at line {first}"
                + (f"; {detail}" if detail else "") for subject, (count, first, detail) in self._seen.items()]


@dataclass
class _State:
    stock_top_z: float = 0.0   # mm
    xy: Point = (0.0, 0.0)     # mm; the program starts at the origin
    z: float = 0.0             # mm
    inch: bool = False         # G20
    incremental: bool = False  # G91
    plane: str = "G17"
    motion: Union[str, None] = None  # "G0".."G3"; none until the first motion word
    feed: Union[float, None] = None  # mm/s
    spindle_on: bool = False   # M3/M4 in force
    spindle_ever: bool = False
    exact_stop: bool = False   # G61.1 in force
    tolerance: Union[float, None] = None  # mm, G64 P; None: the toolpath's default
    home_line: int = 0         # the last G28/G30 (after which X/Y may be unknown)
    events: list = field(default_factory=list)
    notes: _Notes = field(default_factory=_Notes)

    @property
    def scale(self) -> float:
        """mm per program unit."""
        return MM_PER_INCH if self.inch else 1.0


def _target(state: _State, values: dict[str, Word]) -> tuple[Point, float]:
    """End point (x, y) mm and z mm of a move, from X Y Z in the current modes."""
    def axis(letter: str, current: float) -> float:
        if letter not in values:
            return current
        v = values[letter].value * state.scale
        return current + v if state.incremental else v
    return (axis("X", state.xy[0]), axis("Y", state.xy[1])), axis("Z", state.z)


def _cut_feed(state: _State, motion: str, line: int) -> float:
    if state.feed is None:
        raise fail(line, f"{motion} with no feed rate: give F (units per minute) first")
    return state.feed


def _ends(state: _State, z_end: float) -> dict:
    """The fields a new move takes from the state: Z, engagement and how it ends."""
    below = state.z < state.stock_top_z or z_end < state.stock_top_z
    return {"z_start": state.z, "z_end": z_end, "cutting": state.spindle_on and below,
            "stop_after": 0.0 if state.exact_stop else None, "tolerance": state.tolerance}


def _move(state: _State, motion: str, values: dict[str, Word], line: int) -> None:
    """Execute one motion block (its modes already applied)."""
    start = state.xy
    end, z = _target(state, values)
    if motion != "G0" and any(map(math.isnan, start + end)):
        raise fail(line, f"{motion} from or to an unknown X/Y (the G28/G30 at line {state.home_line} went to a "
                         "stored position): give an absolute G0 X.. Y.. first")
    if motion in ("G2", "G3"):
        if state.plane != "G17":
            raise fail(line, f"{motion} in the {state.plane} ({_PLANE_NAME[state.plane]}) plane is not supported: "
                             "only G17 (XY) arcs")
        if "K" in values:
            state.notes.add("K on a G17 arc ignored", line, "K is the centre's Z offset, nothing in XY")
        end = _arc(state, motion, values, start, end, z, line)
    elif motion == "G1":
        feed = _cut_feed(state, motion, line)
        if end != start:
            state.events.append(_checked_length(Line(start, end, feed, line, **_ends(state, z)), motion))
        elif z != state.z:  # a plunge or retract: XY stops for it
            state.events.append(_Break(line))
    elif end != start or z != state.z:  # G0: a new pass begins
        state.events.append(_Break(line))
    state.xy, state.z = end, z


def _arc(state: _State, motion: str, values: dict[str, Word], start: Point, end: Point, z: float,
         line: int) -> Point:
    """Append the arc; return its end (an I J full circle's end is snapped to its start)."""
    has_ij, has_r = "I" in values or "J" in values, "R" in values
    if not (has_ij or has_r):
        if not ({"X", "Y"} & values.keys()):
            raise fail(line, f"{motion} with no X/Y/I/J/R: no end point and no arc data")
        raise fail(line, f"{motion} needs I/J or R to give the arc centre")
    if has_ij and has_r:
        raise fail(line, f"{motion} with both R and I/J; give one")
    ccw = motion == "G3"
    feed = _cut_feed(state, motion, line)
    if has_r:
        centre = arc_by_r(start, end, values["R"], values["R"].value * state.scale, ccw, line)
    else:
        i = values["I"].value * state.scale if "I" in values else 0.0
        j = values["J"].value * state.scale if "J" in values else 0.0
        centre, end = arc_by_ij(start, end, i, j, state.inch, motion, line)
    state.events.append(_checked_length(Arc(start, end, centre, ccw, feed, line, **_ends(state, z)), motion))
    return end


def _checked_length(move, motion: str):
    """The move, if it is at most MAX_MOVE_MM long."""
    if not move.length <= MAX_MOVE_MM:
        raise fail(move.line, f"{motion} moves {move.length:.6g} mm; a cutting move must be at most "
                              f"{MAX_MOVE_MM:g} mm (the travel of a large servo stage): check its coordinates "
                              "and the units (G20 inch, G21 mm)")
    return move


def _dwell(state: _State, values: dict[str, Word], line: int) -> None:
    """G4 P<s>: a stop of P s at the end of the move before it, in its pass."""
    if "P" not in values:
        raise fail(line, "G4 needs P, the dwell in seconds (G4 P0.5)")
    seconds = values["P"].value
    if not 0.0 <= seconds <= MAX_DWELL_S:
        raise fail(line, f"G4 {values['P'].text}: a dwell must be in [0, {MAX_DWELL_S:g}] s")
    last = state.events[-1] if state.events else None
    if not isinstance(last, (Line, Arc)):
        state.notes.add("G4 dwell with no cutting move before it in its pass ignored", line,
                        "the feed is at rest there (after a rapid, a Z move or before the first move)")
        return
    total = (last.stop_after or 0.0) + seconds
    if total > MAX_DWELL_S:
        raise fail(line, f"G4 {values['P'].text}: the dwells after line {last.line} add up to {total:g} s; at most "
                         f"{MAX_DWELL_S:g} s")
    state.events[-1] = replace(last, stop_after=total)


def _path_control(state: _State, code: str, values: dict[str, Word], line: int) -> None:
    """G61 exact path (sharp corners), G61.1 exact stop at every move end, G64 [P tol] blending."""
    state.exact_stop = code == "G61.1"
    state.tolerance = 0.0 if code == "G61" else None  # G61: exact path, no blend
    if code == "G64":
        if "P" in values:
            tol = values["P"].value * state.scale
            if not 0.0 <= tol <= MAX_TOLERANCE_MM:
                raise fail(line, f"G64 {values['P'].text}: the blend tolerance {tol:.6g} mm must be in "
                                 f"[0, {MAX_TOLERANCE_MM:g}] mm")
            state.tolerance = tol
        if "Q" in values:
            state.notes.add("Q of G64 (naive-CAM tolerance) ignored", line)


def _g53(state: _State, values: dict[str, Word], line: int) -> None:
    """G53: a Z-only move in machine coordinates, taken in program coordinates (no offsets)."""
    if state.motion not in ("G0", "G1"):
        raise fail(line, f"G53 needs G0 or G1 (a move in machine coordinates), not {state.motion or 'no motion mode'}")
    if state.incremental:
        raise fail(line, "G53 in G91: a move in machine coordinates cannot be incremental (as on LinuxCNC)")
    for letter in "XY":
        if letter in values:
            raise fail(line, f"G53 {values[letter].text}: a move in machine coordinates cannot be placed without the "
                             "machine's offsets; only a Z-only G53 move (a retract such as G53 G0 Z0) is accepted")
    if "Z" in values:
        z = values["Z"].value * state.scale
        if state.motion == "G1":
            _cut_feed(state, "G1", line)
        state.notes.add("G53 (machine coordinates) Z move taken in program coordinates", line,
                        "the machine's offsets are not known")
        if z != state.z:
            state.events.append(_Break(line))
        state.z = z


def _home(state: _State, code: str, values: dict[str, Word], line: int) -> None:
    """G28 / G30 [LinuxCNC]: a rapid to the intermediate point its axis words give (all axes
    when none is given), then those axes go to the stored home position, which is not known:
    X/Y become unknown (NaN) until an absolute G0/G1 gives them, Z becomes +inf (above all)."""
    if _AXES - set("XYZ") & values.keys():
        raise fail(line, f"{code} takes X Y Z only (the intermediate point), not I J K R")
    axes = set("XYZ") & values.keys() or set("XYZ")
    (x, y), z = _target(state, values)
    state.xy = (math.nan if "X" in axes else x, math.nan if "Y" in axes else y)
    state.z = math.inf if "Z" in axes else z
    state.home_line = line
    state.events.append(_Break(line))
    state.notes.add(f"{code} (return to a stored position) taken as a rapid to an unknown position", line,
                    "X/Y are unknown until an absolute G0/G1 X Y gives them, Z is above the stock")


def _interpret_line(state: _State, words: list[Word], line: int) -> bool:
    """Apply one source line; return False at the end of the program (M2/M30)."""
    groups, m_groups = _check_codes(words, line)
    codes = {w.code for w in words if w.code}
    values = _check_letters(words, line, codes)
    # Modes first: they govern every word of their line.
    if "units" in groups:
        state.inch = groups["units"].code == "G20"
    if "distance" in groups:
        state.incremental = groups["distance"].code == "G91"
    if "F" in values:
        _set_feed(state, values["F"], line)
    for letter in "ST":
        if letter in values:
            state.notes.add(_IGNORED[letter][0], line, _IGNORED[letter][1])
    for w in words:
        if w.code in _IGNORED:
            state.notes.add(_IGNORED[w.code][0], line, _IGNORED[w.code][1])
    if "spindle" in m_groups:
        state.spindle_on = m_groups["spindle"].code in ("M3", "M4")
        state.spindle_ever = state.spindle_ever or state.spindle_on
    non_modal = groups.get("non-modal")
    if non_modal is not None and non_modal.code == "G4":
        _dwell(state, values, line)
    if "plane" in groups:
        state.plane = groups["plane"].code
    if "path control" in groups:
        _path_control(state, groups["path control"].code, values, line)
    explicit = "motion" in groups
    if explicit:
        state.motion = groups["motion"].code
    axes = _AXES & values.keys()
    homing = non_modal is not None and non_modal.code in ("G28", "G30")
    if axes and not homing:
        if state.motion is None:
            first = next(w.text for w in words if w.letter in _AXES)
            raise fail(line, f"{first} with no motion mode: give G0/G1/G2/G3 first")
        if state.motion in ("G0", "G1") and axes - set("XYZ"):
            first = next(w.text for w in words if w.letter in "IJKR")
            raise fail(line, f"{first} is only valid with G2/G3, not {state.motion}")
    if non_modal is not None and non_modal.code == "G53":
        _g53(state, values, line)
    elif homing:
        if explicit:
            raise fail(line, f"{non_modal.code} and {groups['motion'].text} on one line: both would use the axis "
                             "words (as LinuxCNC refuses)")
        _home(state, non_modal.code, values, line)
    elif axes or (explicit and state.motion in ("G2", "G3")):
        _move(state, state.motion, values, line)
    return not any(w.code in _M_END for w in words)


def _set_feed(state: _State, word: Word, line: int) -> None:
    feed = word.value * state.scale / S_PER_MIN
    if not MIN_FEED_MM_S <= feed <= MAX_FEED_MM_S:
        per_min = 1.0 / state.scale * S_PER_MIN
        unit = "in/min" if state.inch else "mm/min"
        raise fail(line, f"{word.text} is a path speed of {feed:.4g} mm/s; F must give "
                         f"[{MIN_FEED_MM_S:g}, {MAX_FEED_MM_S:g}] mm/s (F{MIN_FEED_MM_S * per_min:.4g} "
                         f"to F{MAX_FEED_MM_S * per_min:.6g} in {unit}): "
                         + ("raise F" if feed < MIN_FEED_MM_S else "lower F"))
    state.feed = feed


def _check_stock_top(stock_top_z) -> float:
    if isinstance(stock_top_z, bool) or not isinstance(stock_top_z, (int, float)) \
            or not -MAX_STOCK_TOP_MM <= stock_top_z <= MAX_STOCK_TOP_MM:
        raise ValueError(f"stock_top_z = {stock_top_z!r} must be a finite number in [{-MAX_STOCK_TOP_MM:g}, "
                         f"{MAX_STOCK_TOP_MM:g}] mm (the top of the stock in program coordinates; CAM puts Z0 there)")
    return float(stock_top_z)


def _read(text: str, file: Union[str, None], stock_top_z: float) -> _State:
    """The interpreter's state after the whole program (its events and notes); a file's
    errors name the file."""
    state = _State(stock_top_z=_check_stock_top(stock_top_z))
    try:
        for number, raw in enumerate(re.split(r"\r\n|\r|\n", text), start=1):
            words = line_words(raw, number)
            if words and not _interpret_line(state, words, number):
                break
    except ValueError as exc:
        if file is None:
            raise
        raise ValueError(f"G-code file {file!r}: {exc}") from None
    return state


def _all_notes(state: _State) -> list[str]:
    notes = state.notes.lines()
    moves = [e for e in state.events if not isinstance(e, _Break)]
    if moves and not state.spindle_ever:
        notes.append("no spindle-on (M3/M4): no move counts as cutting")
    elif moves and not any(m.cutting for m in moves):
        notes.append(f"the spindle is on (M3/M4) but no move goes below the stock top (z < {state.stock_top_z:g} mm): "
                     "no move counts as cutting")
    return notes


def _passes(events: list) -> list[Pass]:
    passes: list[Pass] = []
    current: list = []

    def close() -> None:
        if current:  # a pass with no XY motion is dropped
            passes.append(Pass(tuple(current), current[0].line, current[-1].line))
            current.clear()

    for e in events:
        if isinstance(e, _Break) or (current and e.start != current[-1].end):
            close()
        if not isinstance(e, _Break):
            current.append(e)
    close()
    return passes


def cutting_moves(source: Union[str, bytes, os.PathLike, None] = None, *,
                  path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None,
                  stock_top_z: float = 0.0) -> list:
    """Every cutting move (``Line`` / ``Arc``) of the program, in order; mm, mm/s."""
    state = _read(*program_source(source, path=path, text=text), stock_top_z)
    return [e for e in state.events if not isinstance(e, _Break)]


def move_passes(source: Union[str, bytes, os.PathLike, None] = None, *,
                path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None,
                stock_top_z: float = 0.0) -> list[Pass]:
    """Cutting moves split into passes: a G0 that moves, a Z-only G1, or any break of
    contiguity starts a new pass."""
    return passes_of_text(*program_source(source, path=path, text=text), stock_top_z=stock_top_z)


def passes_of_text(text: str, file: Union[str, None] = None, *, stock_top_z: float = 0.0) -> list[Pass]:
    """move_passes of a program's text already read (``file``, if given, named in errors)."""
    return read_passes(text, file, stock_top_z)[0]


def read_passes(text: str, file: Union[str, None] = None,
                stock_top_z: float = 0.0) -> tuple[list[Pass], list[str]]:
    """(passes, notes) of a program's text in one read: passes_of_text's passes and
    program_notes' notes."""
    state = _read(text, file, stock_top_z)
    return _passes(state.events), _all_notes(state)


def program_notes(source: Union[str, bytes, os.PathLike, None] = None, *,
                  path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None,
                  stock_top_z: float = 0.0) -> list[str]:
    """What the reader ignored or assumed in the program, one note per kind in the order first
    met (``"M8 (flood coolant) ignored: 3 times, first at line 12"``), then notes on engagement."""
    return _all_notes(_read(*program_source(source, path=path, text=text), stock_top_z))
