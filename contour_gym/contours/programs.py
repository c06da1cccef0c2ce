"""G-code programs as toolpath contours: each cutting pass of a program (gcode.py) becomes a
Toolpath (pieces.py) whose corners are blended within ``blend_tolerance`` mm (blend.py).

The program is given one way (gcode.py's module docstring): ``path=`` a file, ``text=`` the
program text, or the positional ``source`` (the older form: a path or the text, told apart by
gcode.program_source's rule). ``from_gcode_text(text)`` and ``from_gcode_file(path)`` name the
two explicitly.

Each piece carries what the reader found (gcode.py): ``stop_after`` (s: 0 an exact stop, > 0 a
dwell; omitted when the move does not stop), ``tolerance`` (mm, the ``G64 P`` blend tolerance
of the join after it; omitted for the toolpath's default) and ``cutting`` (bool).
``stock_top_z`` (mm, program coordinates; default 0, CAM's Z0 at the stock top) decides which
moves cut. ``gcode_passes_and_notes`` also gives the reader's notes (what it ignored or assumed).

An I J arc whose two radii differ by more than pieces.JOIN_TOLERANCE (1e-3 mm + 1e-6 x radius),
which LinuxCNC's tolerance accepts (up to 0.0283 mm in G21, 0.0718 mm in G20, and 0.1 % of the
radius), becomes the circle through its start and its programmed end whose centre is nearest
the programmed one (on the chord's perpendicular bisector), and a note says so: its ends stay
exact, so the joins stay exact. Arcs within JOIN_TOLERANCE keep their programmed centre."""
import math
import os
from typing import List, Tuple, Union

from .gcode import Arc, program_source, read_passes
from .pieces import JOIN_TOLERANCE
from .toolpath import Toolpath

DEFAULT_BLEND_TOLERANCE = 0.01  # mm: 10 um, a common contouring tolerance of CNC look-ahead

Source = Union[str, bytes, os.PathLike, None]


def _centre_on_bisector(move: Arc) -> tuple:
    """The point of the perpendicular bisector of the arc's chord nearest its centre (mm)."""
    (sx, sy), (ex, ey), (cx, cy) = move.start, move.end, move.centre
    chord = math.dist(move.start, move.end)
    ux, uy = (ex - sx) / chord, (ey - sy) / chord
    along = (cx - (sx + ex) / 2.0) * ux + (cy - (sy + ey) / 2.0) * uy  # the centre's offset along the chord
    return (cx - along * ux, cy - along * uy)


def _piece(move, moved: Union[list, None] = None) -> dict:
    """The piece dict of a move (pieces.py keys); a re-centred arc is listed in ``moved``
    as (line, end error mm, centre shift mm)."""
    piece = {"type": "line", "start": list(move.start), "end": list(move.end), "feed": move.feed}
    if isinstance(move, Arc):
        centre = move.centre
        off = abs(math.dist(centre, move.end) - move.radius)
        if off > JOIN_TOLERANCE + 1e-6 * move.radius:  # LinuxCNC accepts it, the pieces' snap does not
            centre = _centre_on_bisector(move)
            if moved is not None:
                moved.append((move.line, off, math.dist(centre, move.centre)))
        piece.update(type="arc", centre=list(centre), ccw=move.ccw)
    if move.stop_after is not None:
        piece["stop_after"] = move.stop_after
    if move.tolerance is not None:
        piece["tolerance"] = move.tolerance
    piece["cutting"] = move.cutting
    return piece


def gcode_passes_and_notes(source: Source = None, blend_tolerance: float = DEFAULT_BLEND_TOLERANCE, *,
                           path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None,
                           stock_top_z: float = 0.0) -> Tuple[List[Toolpath], List[str]]:
    """(gcode_passes' toolpaths, the notes of the reading: what was ignored or assumed) in one read."""
    text, file = program_source(source, path=path, text=text)
    passes, notes = read_passes(text, file, stock_top_z)
    if not passes:
        where = f"G-code file {file!r}" if file is not None else "the G-code program"
        raise ValueError(f"{where} has no cutting move (G1, G2 or G3 in X or Y)")
    moved: list = []
    paths = [Toolpath([_piece(m, moved) for m in p.moves], blend_tolerance) for p in passes]
    if moved:
        notes = notes + [f"arc ends more than {JOIN_TOLERANCE:g} mm off their circle (within LinuxCNC's tolerance) "
                         f"re-centred on the chord's bisector, both ends on the circle: {len(moved)} "
                         f"time{'s' if len(moved) != 1 else ''}, first at line {moved[0][0]}; largest end error "
                         f"{max(m[1] for m in moved):.3g} mm, largest centre shift {max(m[2] for m in moved):.3g} mm"]
    return paths, notes


def gcode_passes(source: Source = None, blend_tolerance: float = DEFAULT_BLEND_TOLERANCE, *,
                 path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None,
                 stock_top_z: float = 0.0) -> List[Toolpath]:
    """Every cutting pass of a G-code program (``path=`` a file, ``text=`` its text, or the
    positional ``source``) as a Toolpath (mm; each piece keeps its programmed feed, mm/s).
    Rapid moves (G0) and Z-only moves separate passes."""
    return gcode_passes_and_notes(source, blend_tolerance, path=path, text=text, stock_top_z=stock_top_z)[0]


def from_gcode(source: Source = None, pass_index: int = 0, blend_tolerance: float = DEFAULT_BLEND_TOLERANCE, *,
               path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None,
               stock_top_z: float = 0.0) -> Toolpath:
    """One cutting pass of a G-code program as a Toolpath: the blended path the reference
    follows; its ``programmed`` attribute is the sharp path the drawing asks for."""
    passes = gcode_passes(source, blend_tolerance, path=path, text=text, stock_top_z=stock_top_z)
    if isinstance(pass_index, bool) or not isinstance(pass_index, int) or not 0 <= pass_index < len(passes):
        raise ValueError(f"pass_index = {pass_index!r} must be an integer in [0, {len(passes) - 1}]: the program "
                         f"has {len(passes)} cutting pass{'es' if len(passes) != 1 else ''}")
    return passes[pass_index]


def from_gcode_file(path: Union[str, os.PathLike], pass_index: int = 0,
                    blend_tolerance: float = DEFAULT_BLEND_TOLERANCE, *, stock_top_z: float = 0.0) -> Toolpath:
    """``from_gcode(path=path, ...)``: the file, whatever its name holds."""
    return from_gcode(path=path, pass_index=pass_index, blend_tolerance=blend_tolerance, stock_top_z=stock_top_z)


def from_gcode_text(text: Union[str, bytes], pass_index: int = 0,
                    blend_tolerance: float = DEFAULT_BLEND_TOLERANCE, *, stock_top_z: float = 0.0) -> Toolpath:
    """``from_gcode(text=text, ...)``: the program text, never taken for a path."""
    return from_gcode(text=text, pass_index=pass_index, blend_tolerance=blend_tolerance, stock_top_z=stock_top_z)


__all__ = ["DEFAULT_BLEND_TOLERANCE", "gcode_passes", "gcode_passes_and_notes", "from_gcode", "from_gcode_file",
           "from_gcode_text"]
