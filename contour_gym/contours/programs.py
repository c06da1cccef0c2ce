"""G-code programs as toolpath contours: each cutting pass of a program (gcode.py) becomes a
Toolpath (pieces.py) whose corners are blended within ``blend_tolerance`` mm (blend.py).

The program is given one way (gcode.py's module docstring): ``path=`` a file, ``text=`` the
program text, or the positional ``source`` (the older form: a path or the text, told apart by
gcode.program_source's rule). ``from_gcode_text(text)`` and ``from_gcode_file(path)`` name the
two explicitly."""
import os
from typing import List, Union

from .gcode import Arc, passes_of_text, program_source
from .toolpath import Toolpath

DEFAULT_BLEND_TOLERANCE = 0.01  # mm: 10 um, a common contouring tolerance of CNC look-ahead

Source = Union[str, bytes, os.PathLike, None]


def _piece(move) -> dict:
    piece = {"type": "line", "start": list(move.start), "end": list(move.end), "feed": move.feed}
    if isinstance(move, Arc):
        piece.update(type="arc", centre=list(move.centre), ccw=move.ccw)
    return piece


def gcode_passes(source: Source = None, blend_tolerance: float = DEFAULT_BLEND_TOLERANCE, *,
                 path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None) -> List[Toolpath]:
    """Every cutting pass of a G-code program (``path=`` a file, ``text=`` its text, or the
    positional ``source``) as a Toolpath (mm; each piece keeps its programmed feed, mm/s).
    Rapid moves (G0) separate passes."""
    text, file = program_source(source, path=path, text=text)
    passes = passes_of_text(text, file)
    if not passes:
        where = f"G-code file {file!r}" if file is not None else "the G-code program"
        raise ValueError(f"{where} has no cutting move (G1, G2 or G3 in X or Y)")
    return [Toolpath([_piece(m) for m in p.moves], blend_tolerance) for p in passes]


def from_gcode(source: Source = None, pass_index: int = 0, blend_tolerance: float = DEFAULT_BLEND_TOLERANCE, *,
               path: Union[str, os.PathLike, None] = None, text: Union[str, bytes, None] = None) -> Toolpath:
    """One cutting pass of a G-code program as a Toolpath: the blended path the reference
    follows; its ``programmed`` attribute is the sharp path the drawing asks for."""
    passes = gcode_passes(source, blend_tolerance, path=path, text=text)
    if isinstance(pass_index, bool) or not isinstance(pass_index, int) or not 0 <= pass_index < len(passes):
        raise ValueError(f"pass_index = {pass_index!r} must be an integer in [0, {len(passes) - 1}]: the program "
                         f"has {len(passes)} cutting pass{'es' if len(passes) != 1 else ''}")
    return passes[pass_index]


def from_gcode_file(path: Union[str, os.PathLike], pass_index: int = 0,
                    blend_tolerance: float = DEFAULT_BLEND_TOLERANCE) -> Toolpath:
    """``from_gcode(path=path, ...)``: the file, whatever its name holds."""
    return from_gcode(path=path, pass_index=pass_index, blend_tolerance=blend_tolerance)


def from_gcode_text(text: Union[str, bytes], pass_index: int = 0,
                    blend_tolerance: float = DEFAULT_BLEND_TOLERANCE) -> Toolpath:
    """``from_gcode(text=text, ...)``: the program text, never taken for a path."""
    return from_gcode(text=text, pass_index=pass_index, blend_tolerance=blend_tolerance)


__all__ = ["DEFAULT_BLEND_TOLERANCE", "gcode_passes", "from_gcode", "from_gcode_file", "from_gcode_text"]
