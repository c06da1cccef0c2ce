"""G-code interpreter: a program's text -> cutting passes of straight and circular moves.

Units are mm, s and rad throughout; the output is the programmed XY tool-centre path.
No geometry happens here (exact curves, distance, corner blending and feed planning belong
to the module that consumes these moves): this module only tokenises and interprets.

Public API::

    read_program(source | path= | text=) -> str         the program text
    program_source(source | path= | text=) -> (text, file)   the text and the file it came from (or None)
    cutting_moves(source | path= | text=)  -> list      every cutting move (Line / Arc), in program order
    move_passes(source | path= | text=) -> list[Pass]   the cutting moves split into contiguous passes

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

Supported words (letters are case-insensitive; a letter is followed directly by its number)
-------------------------------------------------------------------------------------------
* Motion (modal; a line with only coordinates repeats the last motion mode):
  ``G0`` rapid, ``G1`` line, ``G2`` clockwise arc, ``G3`` counter-clockwise arc
  (``G00``..``G03`` too). There is no motion mode until the first G0..G3, so coordinates
  before it are an error. ``G1`` (or ``G0``) alone on a line only sets the mode.
* Modes: ``G17`` XY plane (the default and the only plane), ``G20``/``G21`` inch/mm
  (inch values x 25.4), ``G90``/``G91`` absolute/incremental X Y Z, ``G91.1`` (I J relative
  to the arc start, which is always the case here), ``G94`` feed per minute (the only feed
  mode).
* Accepted and ignored: ``G40`` compensation off, ``G54`` (no offset is applied), ``G80``
  (no canned cycle can be active, so it is a no-op; it does not cancel the G0..G3 mode),
  ``G43`` with its ``H`` word and ``G49`` (tool length offsets move Z only, and Z is not part
  of the 2-D path), ``M0 M1 M3 M4 M5 M6 M8 M9``, ``S`` (>= 0), ``T`` (integer >= 0), ``N``
  (block number; must come first on its line; ignored: ``line`` fields are source lines).
* ``M2``/``M30`` end the program: lines after it are not read (as on a controller).
* ``F`` feed, modal, in program units per minute, stored as mm/s (F600 in G21 = 10 mm/s;
  F10 in G20 = 25.4 * 10 / 60 mm/s). A feed keeps its mm/s value if the units change later.
* ``X Y Z`` end point, ``I J`` arc centre, ``R`` arc radius.
* Comments ``( ... )`` (not nested) and ``;`` to the end of the line; blank lines; lines that
  are just ``%`` (tape start/end).

Conventions
-----------
* The program starts at (0, 0) mm with Z = 0; the first G0/G1 gives the real start.
* Modes set on a line (G20/G21, G90/G91) apply to every word of that line, F included.
* ``I J`` are always relative to the arc's start point, as in the common G91.1 default,
  in both G90 and G91 (``G90.1`` absolute centres are rejected). A missing I or J is 0.
* Z is accepted but the path is 2-D: a move that changes only Z (a plunge or retract)
  produces no move, and the Z of a G1 or of a helical G2/G3 is ignored. Likewise a G1 whose
  XY end equals its start produces no move.
* Arcs by I J: the centre's distances to start and to end must agree within
  1e-3 mm + 1e-6 x radius (else ``ValueError``); the end is kept as programmed. An end within
  1e-6 mm of the start is snapped to the start and the arc is a full circle (sweep 2*pi).
* Arcs by R: R > 0 takes the shorter arc (sweep <= pi), R < 0 the longer. An R shorter than
  half the chord is an error, except within the same 1e-3 mm + 1e-6 x |R| tolerance, where it
  is taken as a half circle (CAM output rounds R and end points separately). A full circle
  cannot be given by R.
* A cutting move (G1/G2/G3 with any X Y Z I J R) before any F raises ``ValueError``.
* Passes: a G0 that changes X or Y, or any break of contiguity, starts a new pass; a G0 that
  moves only Z does not. Passes with no XY motion are dropped.

Errors
------
Every problem raises ``ValueError("line N: ...")`` naming the 1-based source line and the
offending word: G18/G19, G41/G42, canned cycles (G73 G74 G76 G81..G89), G90.1, G93/G95,
G55..G59, any other G or M code, unsupported letters (A B C D E K L O P Q U V W ...),
malformed numbers (``X1.2.3``, ``X--5``, ``X``), F <= 0, two words of one modal group
(e.g. two motion words), a letter given twice, I/J/R outside G2/G3, both R and I/J on one
arc, G2/G3 with no X/Y/I/J/R or with no I/J/R, a zero radius, and bad comments.

Why a tokeniser of our own: the maintained PyPI parsers do not fit a strict reader.
``gcodeparser`` 0.3.0 (3-D-printer oriented) silently drops N words, lines with only
coordinates (modal motion), '%' lines and parenthesis comments, and returns ``X1.2.3`` as a
string; ``pygcode`` 0.2.1 (last released 2017, needs ``euclid3``/``six``/``argparse``) reads
``X1.2.3`` as X1.2 and skips the rest. Neither reports the line of a bad word. The
tokeniser below is about 60 lines and rejects all of these.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from typing import Union

__all__ = ["Line", "Arc", "Pass", "Move", "read_program", "program_source", "cutting_moves", "move_passes",
           "passes_of_text",
           "MIN_FEED_MM_S", "MAX_FEED_MM_S", "MAX_MOVE_MM"]

MM_PER_INCH = 25.4
S_PER_MIN = 60.0
RADIUS_TOL_MM = 1e-3        # absolute part of the arc-radius tolerance
RADIUS_TOL_REL = 1e-6       # relative part (x radius)
FULL_CIRCLE_SNAP_MM = 1e-6  # an arc end this close to its start closes a full circle
TWO_PI = 2.0 * math.pi
MIN_FEED_MM_S = 0.01        # mm/s (0.6 mm/min): the slowest programmed path speed accepted
MAX_FEED_MM_S = 1e4         # mm/s (600 m/min): the fastest
MAX_MOVE_MM = 2000.0        # mm: the longest cutting move (line or arc), a large stage's travel
#: file name endings that G-code text cannot hold, which mark a one-line str as a path
PATH_SUFFIXES = (".nc", ".ngc", ".gcode", ".gc", ".tap", ".cnc", ".txt", ".iso", ".mpf", ".eia")

Point = tuple[float, float]


# ---------------------------------------------------------------------------------------
# Output types
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Line:
    """A straight cutting move (G1) from ``start`` to ``end`` (mm) at ``feed`` mm/s."""

    start: Point
    end: Point
    feed: float  # programmed path speed, mm/s
    line: int    # 1-based source line

    @property
    def length(self) -> float:
        """Length, mm."""
        return math.dist(self.start, self.end)


@dataclass(frozen=True)
class Arc:
    """A circular cutting move in the XY plane (G2 clockwise, G3 counter-clockwise).

    ``centre`` is absolute (mm). A full circle has ``start == end``. ``radius`` (mm) is the
    distance from the centre to the start; ``sweep`` (rad) is signed, + for counter-clockwise,
    with magnitude in (0, 2*pi].
    """

    start: Point
    end: Point
    centre: Point
    ccw: bool    # True for G3
    feed: float  # programmed path speed, mm/s
    line: int    # 1-based source line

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
# Reading the source
# ---------------------------------------------------------------------------------------
def _decode(data: bytes, what: str) -> str:
    try:
        return data.decode("utf-8-sig")  # UTF-8; a leading BOM is not program text
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} is not valid UTF-8: {exc}") from None


def _read_file(path) -> str:
    name = os.fspath(path)
    if isinstance(name, bytes):
        name = os.fsdecode(name)
    if os.path.isdir(name):
        raise ValueError(f"G-code file {name!r} is a folder, not a program")
    if not os.path.isfile(name):
        raise ValueError(f"G-code file {name!r} does not exist")
    try:
        with open(name, "rb") as fh:
            return _decode(fh.read(), f"G-code file {name!r}")
    except OSError as exc:
        raise ValueError(f"G-code file {name!r} cannot be read: {exc.strerror or exc}") from None


def _looks_like_path(source: str) -> bool:
    if source.strip().lower().endswith(PATH_SUFFIXES):
        return True
    # a separator outside a comment: G-code words cannot hold one, a comment ( or ; may
    return ("/" in source or "\\" in source) and "(" not in source and ";" not in source


def program_source(source: Union[str, bytes, os.PathLike, None] = None, *,
                   path: Union[str, os.PathLike, None] = None,
                   text: Union[str, bytes, None] = None) -> tuple[str, Union[str, None]]:
    """(program text, the file it was read from or None for text): see the module docstring
    for ``path=``, ``text=`` and the positional ``source``."""
    given = [name for name, value in (("source", source), ("path", path), ("text", text)) if value is not None]
    if len(given) != 1:
        raise ValueError(f"give the G-code program one way: a path= (a file), text= (the program text) or "
                         f"the positional source; got {', '.join(given) if given else 'none'}")
    if path is not None:
        if not isinstance(path, (str, os.PathLike)):
            raise ValueError(f"G-code path = {path!r} must be a str or os.PathLike naming a file, "
                             f"not {type(path).__name__} (program text goes in text=)")
        return _read_file(path), os.fspath(path)
    if text is not None:
        if isinstance(text, (bytes, bytearray)):
            return _decode(bytes(text), "G-code bytes"), None
        if not isinstance(text, str):
            raise ValueError(f"G-code text = {text!r} must be a str or bytes, not {type(text).__name__}")
        return text, None
    if isinstance(source, (bytes, bytearray)):
        return _decode(bytes(source), "G-code bytes"), None
    if isinstance(source, os.PathLike):
        return _read_file(source), os.fspath(source)
    if not isinstance(source, str):
        raise TypeError(f"G-code source must be a path, str or bytes, not {type(source).__name__}")
    if os.path.isfile(source):  # a file, whatever its name holds (a newline too)
        return _read_file(source), source
    if "\n" in source or "\r" in source:
        return source, None
    if _looks_like_path(source):
        raise ValueError(f"G-code source {source!r} names no file (it is a path, by its '/', '\\' or "
                         f"suffix, and no such file exists); if it is program text, pass text={source!r}")
    return source, None


def read_program(source: Union[str, bytes, os.PathLike, None] = None, *,
                 path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None) -> str:
    """Return the program text: of ``path=`` (a file), of ``text=`` (the text itself), or of the
    positional ``source`` (a path or the text, by the rule of the module docstring)."""
    return program_source(source, path=path, text=text)[0]


# ---------------------------------------------------------------------------------------
# Tokenising
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Word:
    letter: str  # upper case
    text: str    # as written, for messages
    value: float
    code: str = ""  # canonical "G1", "G91.1", "M30" for G and M words


# ASCII only: Python's \d would also take e.g. Arabic-Indic digits, which float() accepts.
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)", re.ASCII)
_G_NUMBER = re.compile(r"(\d+)(?:\.(\d))?", re.ASCII)
_UNSIGNED_INT = re.compile(r"\d+", re.ASCII)
_WORD = re.compile(r"([A-Za-z])([^A-Za-z\s]*)", re.ASCII)  # a letter, all up to the next one
_LETTERS = set("GMNFSTXYZIJRH")


def _fail(line: int, message: str) -> ValueError:
    return ValueError(f"line {line}: {message}")


def _strip_comments(text: str, line: int) -> str:
    """Remove '( ... )' and '; ...' comments; nested or unbalanced parentheses are errors."""
    out: list[str] = []
    depth_open = False
    for ch in text:
        if depth_open:
            if ch == "(":
                raise _fail(line, "nested '(' inside a comment")
            depth_open = ch != ")"
        elif ch == "(":
            depth_open = True
            out.append(" ")  # a comment separates words
        elif ch == ")":
            raise _fail(line, "')' without '('")
        elif ch == ";":
            break
        else:
            out.append(ch)
    if depth_open:
        raise _fail(line, "comment '(' is not closed on its line")
    return "".join(out)


def _code_of(letter: str, raw: str, line: int) -> str:
    """Canonical G/M code: G01 -> G1, G91.1 stays, G1.0 -> G1; M codes are integers."""
    m = (_G_NUMBER if letter == "G" else _UNSIGNED_INT).fullmatch(raw)
    if m is None:
        raise _fail(line, f"malformed number in {letter}{raw}")
    number = str(int(m.group(1) if letter == "G" else m.group(0)))
    if letter == "G" and m.group(2) not in (None, "0"):
        number += "." + m.group(2)
    return letter + number


def _tokenise(code: str, line: int) -> list[_Word]:
    """Words of one source line, comments already removed; strict about anything else."""
    words: list[_Word] = []
    pos = 0
    while pos < len(code):
        if code[pos].isspace():
            pos += 1
            continue
        m = _WORD.match(code, pos)
        if m is None:
            raise _fail(line, f"unexpected {code[pos]!r} (a number needs a letter before it)")
        letter, raw = m.group(1).upper(), m.group(2)
        if letter in "GM":
            words.append(_Word(letter, letter + raw, 0.0, _code_of(letter, raw, line)))
        elif _NUMBER.fullmatch(raw):
            words.append(_Word(letter, letter + raw, float(raw)))
        else:
            raise _fail(line, f"malformed number in {letter}{raw}")
        pos = m.end()
    return words


# ---------------------------------------------------------------------------------------
# G and M codes
# ---------------------------------------------------------------------------------------
_G_GROUP = {  # supported code -> modal group (two codes of one group on a line: error)
    "G0": "motion", "G1": "motion", "G2": "motion", "G3": "motion",
    "G17": "plane", "G20": "units", "G21": "units",
    "G90": "distance", "G91": "distance", "G91.1": "arc distance", "G94": "feed mode",
    "G40": "cutter compensation", "G43": "tool length offset", "G49": "tool length offset",
    "G54": "work offset", "G80": "canned cycle",
}
_G_REJECTED = {
    "G18": "(XZ plane) is not supported; only G17 (XY) arcs",
    "G19": "(YZ plane) is not supported; only G17 (XY) arcs",
    "G41": "(cutter compensation, left) is not supported; program the tool-centre path",
    "G42": "(cutter compensation, right) is not supported; program the tool-centre path",
    "G90.1": "(absolute arc centres) is not supported; I J are relative to the arc start",
    "G93": "(inverse-time feed) is not supported; only G94 (feed per minute)",
    "G95": "(feed per revolution) is not supported; only G94 (feed per minute)",
    **{f"G{n}": "(canned cycle) is not supported" for n in (73, 74, 76, *range(81, 90))},
    **{f"G{n}": "(work offset) is not supported; only G54 (no offset)" for n in range(55, 60)},
}
_M_SUPPORTED = {"M0", "M1", "M2", "M3", "M4", "M5", "M6", "M8", "M9", "M30"}
_M_END = {"M2", "M30"}


def _check_codes(words: list[_Word], line: int) -> dict[str, _Word]:
    """Validate G and M words; return the G words by modal group."""
    groups: dict[str, _Word] = {}
    for w in words:
        if w.letter == "M" and w.code not in _M_SUPPORTED:
            raise _fail(line, f"{w.text} is not a supported M code")
        if w.letter != "G":
            continue
        if w.code in _G_REJECTED:
            raise _fail(line, f"{w.text} {_G_REJECTED[w.code]}")
        group = _G_GROUP.get(w.code)
        if group is None:
            raise _fail(line, f"{w.text} is not a supported G code")
        if group in groups:
            raise _fail(line, f"two {group} words {groups[group].text} and {w.text} on one line")
        groups[group] = w
    return groups


def _check_letters(words: list[_Word], line: int, g_groups: dict[str, _Word]) -> dict[str, _Word]:
    """Validate the value words (not G/M); return them by letter."""
    values: dict[str, _Word] = {}
    for i, w in enumerate(words):
        if w.letter in "GM":
            continue
        if w.letter not in _LETTERS:
            raise _fail(line, f"word {w.text} is not supported")
        if w.letter in values:
            raise _fail(line, f"{w.text} given twice on one line ({values[w.letter].text} first)")
        values[w.letter] = w
        if w.letter == "N" and (i != 0 or not _UNSIGNED_INT.fullmatch(w.text[1:])):
            raise _fail(line, f"{w.text}: N must be the first word, an unsigned integer")
        if w.letter == "T" and not _UNSIGNED_INT.fullmatch(w.text[1:]):
            raise _fail(line, f"{w.text}: T must be an unsigned integer")
        if w.letter == "S" and w.value < 0:
            raise _fail(line, f"{w.text}: S must be >= 0")
        if w.letter == "F" and w.value <= 0:
            raise _fail(line, f"{w.text}: F must be > 0")
        offset = g_groups.get("tool length offset")
        if w.letter == "H" and (offset is None or offset.code != "G43"):
            raise _fail(line, f"{w.text} is only accepted with G43")
    return values


# ---------------------------------------------------------------------------------------
# Interpretation
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Rapid:
    """A G0 that changed X/Y: it breaks the pass."""

    line: int


@dataclass
class _State:
    xy: Point = (0.0, 0.0)  # mm; the program starts at the origin
    z: float = 0.0          # mm
    inch: bool = False      # G20
    incremental: bool = False  # G91
    motion: str | None = None  # "G0".."G3"; none until the first motion word
    feed: float | None = None  # mm/s
    events: list = field(default_factory=list)


def _target(state: _State, values: dict[str, _Word], scale: float) -> tuple[Point, float]:
    """End point (x, y) mm and z mm of a move, from X Y Z in the current modes."""
    def axis(letter: str, current: float) -> float:
        if letter not in values:
            return current
        v = values[letter].value * scale
        return current + v if state.incremental else v
    return (axis("X", state.xy[0]), axis("Y", state.xy[1])), axis("Z", state.z)


def _arc_by_ij(start: Point, end: Point, values: dict[str, _Word], scale: float,
               motion: str, line: int) -> tuple[Point, Point]:
    """(centre, end) for an I J arc; I J are relative to the start (G91.1)."""
    i = values["I"].value * scale if "I" in values else 0.0
    j = values["J"].value * scale if "J" in values else 0.0
    centre = (start[0] + i, start[1] + j)
    r_start, r_end = math.dist(centre, start), math.dist(centre, end)
    if r_start == 0.0:
        raise _fail(line, f"{motion}: arc radius is zero (I0 J0)")
    if abs(r_start - r_end) > RADIUS_TOL_MM + RADIUS_TOL_REL * r_start:
        raise _fail(line, f"{motion}: arc end is not on the circle: centre to start "
                          f"{r_start:.6g} mm, to end {r_end:.6g} mm (check I/J and X/Y)")
    if math.dist(start, end) <= FULL_CIRCLE_SNAP_MM:
        end = start  # rounding must not turn a full circle into a zero-length arc
    return centre, end


def _arc_by_r(start: Point, end: Point, r_word: _Word, scale: float, ccw: bool,
              line: int) -> Point:
    """Centre of an R arc: R > 0 the shorter arc, R < 0 the longer."""
    radius = r_word.value * scale
    chord = math.dist(start, end)
    if radius == 0.0:
        raise _fail(line, f"{r_word.text}: arc radius is zero")
    if chord == 0.0:
        raise _fail(line, f"{r_word.text}: a full circle cannot be given by R; use I/J")
    half = chord / 2.0
    short = half - abs(radius)
    if short > RADIUS_TOL_MM + RADIUS_TOL_REL * abs(radius):
        raise _fail(line, f"{r_word.text}: radius {abs(radius):.6g} mm is smaller than half "
                          f"the chord ({half:.6g} mm)")
    h = math.sqrt(max(radius * radius - half * half, 0.0))  # centre's distance off the chord
    ux, uy = (end[0] - start[0]) / chord, (end[1] - start[1]) / chord
    # The shorter CCW arc has its centre left of start->end; CW or R < 0 flips the side.
    side = (1.0 if ccw else -1.0) * (1.0 if radius > 0 else -1.0)
    mx, my = (start[0] + end[0]) / 2.0, (start[1] + end[1]) / 2.0
    return (mx - side * h * uy, my + side * h * ux)


def _cut_feed(state: _State, motion: str, line: int) -> float:
    if state.feed is None:
        raise _fail(line, f"{motion} with no feed rate: give F (units per minute) first")
    return state.feed


def _move(state: _State, motion: str, values: dict[str, _Word], line: int) -> None:
    """Execute one motion block (its modes already applied)."""
    scale = MM_PER_INCH if state.inch else 1.0
    start = state.xy
    end, z = _target(state, values, scale)
    if motion in ("G2", "G3"):
        end = _arc(state, motion, values, start, end, scale, line)
    elif motion == "G1":
        feed = _cut_feed(state, motion, line)
        if end != start:  # a Z-only plunge/retract is not an XY move
            state.events.append(_checked_length(Line(start, end, feed, line), motion))
    elif end != start:  # G0 in XY: a new pass begins
        state.events.append(_Rapid(line))
    state.xy, state.z = end, z


def _arc(state: _State, motion: str, values: dict[str, _Word], start: Point, end: Point,
         scale: float, line: int) -> Point:
    """Append the arc; return its end (an I J full circle's end is snapped to its start)."""
    has_ij, has_r = "I" in values or "J" in values, "R" in values
    if not (has_ij or has_r):
        if not ({"X", "Y"} & values.keys()):
            raise _fail(line, f"{motion} with no X/Y/I/J/R: no end point and no arc data")
        raise _fail(line, f"{motion} needs I/J or R to give the arc centre")
    if has_ij and has_r:
        raise _fail(line, f"{motion} with both R and I/J; give one")
    ccw = motion == "G3"
    feed = _cut_feed(state, motion, line)
    if has_r:
        centre = _arc_by_r(start, end, values["R"], scale, ccw, line)
    else:
        centre, end = _arc_by_ij(start, end, values, scale, motion, line)
    state.events.append(_checked_length(Arc(start, end, centre, ccw, feed, line), motion))
    return end


def _checked_length(move, motion: str):
    """The move, if it is at most MAX_MOVE_MM long."""
    if not move.length <= MAX_MOVE_MM:
        raise _fail(move.line, f"{motion} moves {move.length:.6g} mm; a cutting move must be at most "
                               f"{MAX_MOVE_MM:g} mm (the travel of a large servo stage): check its coordinates "
                               "and the units (G20 inch, G21 mm)")
    return move


_AXES = set("XYZIJR")


def _interpret_line(state: _State, words: list[_Word], line: int) -> bool:
    """Apply one source line; return False at the end of the program (M2/M30)."""
    groups = _check_codes(words, line)
    values = _check_letters(words, line, groups)
    # Modes first: they govern every word of their line.
    if "units" in groups:
        state.inch = groups["units"].code == "G20"
    if "distance" in groups:
        state.incremental = groups["distance"].code == "G91"
    if "F" in values:
        scale = MM_PER_INCH if state.inch else 1.0
        feed = values["F"].value * scale / S_PER_MIN
        if not MIN_FEED_MM_S <= feed <= MAX_FEED_MM_S:
            per_min = 1.0 / scale * S_PER_MIN
            unit = "in/min" if state.inch else "mm/min"
            raise _fail(line, f"{values['F'].text} is a path speed of {feed:.4g} mm/s; F must give "
                              f"[{MIN_FEED_MM_S:g}, {MAX_FEED_MM_S:g}] mm/s (F{MIN_FEED_MM_S * per_min:.4g} "
                              f"to F{MAX_FEED_MM_S * per_min:.6g} in {unit}): "
                              + ("raise F" if feed < MIN_FEED_MM_S else "lower F"))
        state.feed = feed
    explicit = "motion" in groups
    if explicit:
        state.motion = groups["motion"].code
    axes = _AXES & values.keys()
    if axes:
        if state.motion is None:
            first = next(w.text for w in words if w.letter in _AXES)
            raise _fail(line, f"{first} with no motion mode: give G0/G1/G2/G3 first")
        if state.motion in ("G0", "G1") and axes - set("XYZ"):
            first = next(w.text for w in words if w.letter in "IJR")
            raise _fail(line, f"{first} is only valid with G2/G3, not {state.motion}")
    if axes or (explicit and state.motion in ("G2", "G3")):
        _move(state, state.motion, values, line)
    return not any(w.code in _M_END for w in words)


def _events(source: Union[str, bytes, os.PathLike, None] = None, *, path=None, text=None) -> list:
    """Moves and rapid markers of the whole program, in order."""
    return _events_of(*program_source(source, path=path, text=text))


def _events_of(text: str, file: Union[str, None]) -> list:
    """Moves and rapid markers of a program's text; a file's errors name the file."""
    if file is None:
        return _interpret(text)
    try:
        return _interpret(text)
    except ValueError as exc:
        raise ValueError(f"G-code file {file!r}: {exc}") from None


def _interpret(text: str) -> list:
    state = _State()
    for number, raw in enumerate(re.split(r"\r\n|\r|\n", text), start=1):
        code = _strip_comments(raw, number)
        if code.strip() == "%":  # tape start/end marker
            continue
        words = _tokenise(code, number)
        if words and not _interpret_line(state, words, number):
            break
    return state.events


def cutting_moves(source: Union[str, bytes, os.PathLike, None] = None, *,
                  path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None) -> list:
    """Every cutting move (``Line`` / ``Arc``) of the program, in order; mm, mm/s."""
    return [e for e in _events(source, path=path, text=text) if not isinstance(e, _Rapid)]


def _close(current: list, passes: list[Pass]) -> None:
    if current:  # a pass with no XY motion is dropped
        passes.append(Pass(tuple(current), current[0].line, current[-1].line))
        current.clear()


def move_passes(source: Union[str, bytes, os.PathLike, None] = None, *,
                path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None) -> list[Pass]:
    """Cutting moves split into passes: a G0 that changes X/Y, or any break of contiguity,
    starts a new pass."""
    return passes_of_text(*program_source(source, path=path, text=text))


def passes_of_text(text: str, file: Union[str, None] = None) -> list[Pass]:
    """move_passes of a program's text already read (``file``, if given, named in errors)."""
    passes: list[Pass] = []
    current: list = []
    for e in _events_of(text, file):
        if isinstance(e, _Rapid) or (current and e.start != current[-1].end):
            _close(current, passes)
        if not isinstance(e, _Rapid):
            current.append(e)
    _close(current, passes)
    return passes
