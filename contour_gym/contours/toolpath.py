"""The Toolpath contour: a path of programmed line and arc pieces (pieces.py), its corners blended
within a tolerance (blend.py). It is run once from its start to its end: an open contour. Units mm.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, List

import numpy as np
from numpy.typing import ArrayLike

from ..kernels.geometry import PIECE_QUINTIC, TWO_PI
from .base import Contour, _COARSE_INTERVALS, _subdivide
from .blend import blend_corners
from .pieces import normalise_pieces, pack, piece_bounds, piece_eval, piece_length, programmed_pieces


# ----------------------------------------------------------------------------- the contour
@dataclass(frozen=True, eq=True)
class Toolpath(Contour):
    """A path of line and arc pieces (see the module docstring), its corners blended within
    ``blend_tolerance`` mm of the programmed path (0: sharp corners, where a feed must stop).

    ``programmed`` is the sharp path, also a Toolpath: the drawing's path, against which the
    contour error of a blended run is measured."""

    pieces: tuple
    blend_tolerance: float = 0.01
    name: ClassVar[str] = "toolpath"
    closed: ClassVar[bool] = False

    def __post_init__(self):
        tol = self.blend_tolerance
        if not isinstance(tol, (int, float)) or isinstance(tol, bool) or not (0.0 <= tol <= 10.0):
            raise ValueError(f"toolpath: blend_tolerance = {tol!r} must be a number in [0, 10] mm")
        object.__setattr__(self, "blend_tolerance", float(tol))
        specs = normalise_pieces(self.pieces)
        object.__setattr__(self, "pieces", _frozen(specs))
        sharp = programmed_pieces(specs)
        packed, joins = blend_corners(sharp, float(tol), specs)
        blended = any(j.kind == "blend" for j in joins)
        # a blended path carries its programmed path, against which the loop measures the
        # contour error (kernels/geometry.py: metric_offset); the flag 0.0 says none follows
        tail = [1.0, pack(sharp)] if blended else [0.0]
        object.__setattr__(self, "_row", np.concatenate([pack(packed if blended else sharp)]
                                                        + [np.atleast_1d(x) for x in tail]))
        object.__setattr__(self, "_packed_pieces", tuple(packed if blended else sharp))
        object.__setattr__(self, "_joins", tuple(joins))

    @property
    def params(self) -> dict:
        return {"pieces": [_thawed(p) for p in self.pieces], "blend_tolerance": self.blend_tolerance}

    @property
    def joins(self) -> tuple:
        """How the path passes each join of its programmed pieces (blend.JoinReport: the turn,
        blended, sharp, an exact stop at a reversal, a requested stop, and the blend's deviation)."""
        return self._joins

    def stops(self) -> List[tuple]:
        """(sigma mm, dwell s) of every join where the feed comes to rest, in order."""
        V = self.programmed_length / TWO_PI
        return [(V * j.theta, j.dwell) for j in self._joins if j.stops]

    @cached_property
    def programmed(self) -> "Toolpath":
        """The sharp path as programmed (blend tolerance 0), with the same theta."""
        if not any(j.kind == "blend" for j in self._joins):
            return self
        # every join sharp, a program's own tolerances (G64 P) included
        return Toolpath([{**_thawed(p), "tolerance": 0.0} for p in self.pieces], 0.0)

    @property
    def packed_pieces(self) -> tuple:
        """The packed pieces (lines, arcs and blends) the reference follows."""
        return self._packed_pieces

    @property
    def programmed_length(self) -> float:
        """The programmed path's length (mm): 2 pi |r'| on its lines and arcs."""
        return float(sum(piece_length(_thawed(p)) for p in self.pieces))

    def feeds(self) -> List[float]:
        """The programmed path speed of each piece (mm/s), None where none was given."""
        return [dict(p).get("feed") for p in self.pieces]

    def engaged_intervals(self) -> List[tuple]:
        """The stretches (sigma_a, sigma_b) of programmed arc length (mm, from the start) along
        which the tool cuts (pieces with ``cutting`` true), adjacent ones merged; [] for none."""
        out: List[list] = []
        sigma = 0.0
        for p in self.pieces:
            spec = _thawed(p)
            length = piece_length(spec)
            if spec.get("cutting", False):
                if out and out[-1][1] == sigma:
                    out[-1][1] = sigma + length
                else:
                    out.append([sigma, sigma + length])
            sigma += length
        return [tuple(iv) for iv in out]

    def _breaks(self):
        return np.array([0.0] + [p.t1 for p in self._packed_pieces[:-1]] + [TWO_PI])

    def max_speed_per_rad(self) -> float:
        top = 0.0
        for p in self._packed_pieces:
            if p.kind == PIECE_QUINTIC:
                e = piece_eval(p, np.linspace(p.t0, p.t1, 257))
                top = max(top, float(np.hypot(e[:, 2], e[:, 3]).max()))
            else:
                top = max(top, piece_bounds(p)[0])
        return top

    @cached_property
    def _search_grid(self):
        breaks = self._breaks()
        ta = _subdivide(breaks, TWO_PI / _COARSE_INTERVALS)
        bounds = np.array([piece_bounds(p) for p in self._packed_pieces])
        piece = np.clip(np.searchsorted(breaks, 0.5 * (ta[:-1] + ta[1:])) - 1, 0, len(self._packed_pieces) - 1)
        b = bounds[piece] * (1 + 1e-9)  # headroom for rounding in the bounds
        return ta, b[:, 0].copy(), b[:, 1].copy(), b[:, 2].copy()


def _frozen(specs) -> tuple:
    """Piece dicts as hashable tuples of items (the dataclass is frozen and hashable)."""
    return tuple(tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in s.items()) for s in specs)


def _thawed(piece) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in piece}


def polyline(points: ArrayLike, blend_tolerance: float = 0.01) -> Toolpath:
    """The toolpath through ``points`` ((m, 2) mm, m >= 2) by straight lines."""
    try:
        p = np.array(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"polyline: points must be an (m, 2) array of numbers (mm), got {points!r}") from None
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise ValueError(f"polyline: points must have shape (m, 2) with m >= 2, got shape {p.shape}")
    pieces = [{"type": "line", "start": a.tolist(), "end": b.tolist()} for a, b in zip(p[:-1], p[1:])]
    return Toolpath(pieces, blend_tolerance)
