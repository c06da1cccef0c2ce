"""G-code programs as toolpath contours: each cutting pass of a program (gcode.py) becomes a
Toolpath (pieces.py) whose corners are blended within ``blend_tolerance`` mm (blend.py)."""
import os
from typing import List, Union

from .gcode import Arc, move_passes
from .toolpath import Toolpath

DEFAULT_BLEND_TOLERANCE = 0.01  # mm: 10 um, a common contouring tolerance of CNC look-ahead


def _piece(move) -> dict:
    piece = {"type": "line", "start": list(move.start), "end": list(move.end), "feed": move.feed}
    if isinstance(move, Arc):
        piece.update(type="arc", centre=list(move.centre), ccw=move.ccw)
    return piece


def gcode_passes(source: Union[str, bytes, os.PathLike],
                 blend_tolerance: float = DEFAULT_BLEND_TOLERANCE) -> List[Toolpath]:
    """Every cutting pass of a G-code program (a path or the text) as a Toolpath (mm; each
    piece keeps its programmed feed, mm/s). Rapid moves (G0) separate passes."""
    passes = move_passes(source)
    if not passes:
        raise ValueError("the G-code program has no cutting move (G1, G2 or G3 in X or Y)")
    return [Toolpath([_piece(m) for m in p.moves], blend_tolerance) for p in passes]


def from_gcode(source: Union[str, bytes, os.PathLike], pass_index: int = 0,
               blend_tolerance: float = DEFAULT_BLEND_TOLERANCE) -> Toolpath:
    """One cutting pass of a G-code program as a Toolpath: the blended path the reference
    follows; its ``programmed`` attribute is the sharp path the drawing asks for."""
    passes = gcode_passes(source, blend_tolerance)
    if isinstance(pass_index, bool) or not isinstance(pass_index, int) or not 0 <= pass_index < len(passes):
        raise ValueError(f"pass_index = {pass_index!r} must be an integer in [0, {len(passes) - 1}]: the program "
                         f"has {len(passes)} cutting pass{'es' if len(passes) != 1 else ''}")
    return passes[pass_index]
