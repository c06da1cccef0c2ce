"""Toolpaths: contours made of pieces, line segments and circular arcs (exact, not splined),
with the quintic blends that round their corners (blend.py). Units mm, rad.

A toolpath is given by its programmed pieces, JSON-friendly dicts::

    {"type": "line", "start": [x, y], "end": [x, y]}
    {"type": "arc", "start": [x, y], "end": [x, y], "centre": [x, y], "ccw": true}

(an arc whose end is its start is a full circle), each optionally with "feed" (the
programmed path speed, mm/s, as G-code's F gives it). Each piece starts where the one before
ends. The parameter theta runs over [0, 2 pi] in proportion to the programmed arc length,
so |r'| = L / (2 pi) on every line and arc (L the programmed length, mm). A blend replaces
the stretch of the programmed path within its cut-back length of a corner, over the same
theta interval, so the blended and the programmed path share theta outside the blends.
A toolpath is run once from its start to its end: it is an open contour.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, List, NamedTuple, Sequence

import numpy as np

from ..kernels.geometry import (KIND_TOOLPATH, PIECE_ARC, PIECE_LINE, PIECE_QUINTIC, TWO_PI,
                                contour_eval_many)
from .base import Contour, _COARSE_INTERVALS, _subdivide

#: how far apart (mm) a piece's start may be from the previous piece's end, and an arc's end
#: from its circle (the G-code reader's own tolerance, for radii that CAM output rounds)
JOIN_TOLERANCE = 1e-3


class Piece(NamedTuple):
    """One packed piece on [t0, t1] (rad): its kernel type and 12 coefficients in u = t - t0."""

    kind: int
    coef: tuple
    t0: float
    t1: float


def line_piece(p0, p1, t0: float, t1: float) -> Piece:
    v = (np.asarray(p1, float) - np.asarray(p0, float)) / (t1 - t0)
    return Piece(PIECE_LINE, (float(p0[0]), float(p0[1]), float(v[0]), float(v[1])) + (0.0,) * 8, t0, t1)


def arc_piece(centre, radius: float, phi0: float, sweep: float, t0: float, t1: float) -> Piece:
    w = sweep / (t1 - t0)
    return Piece(PIECE_ARC, (float(centre[0]), float(centre[1]), float(radius), float(phi0), float(w)) + (0.0,) * 7,
                 t0, t1)


def pack(pieces: Sequence[Piece]) -> np.ndarray:
    """The kernel row of an open toolpath (layout in kernels/geometry.py)."""
    breaks = [pieces[0].t0] + [p.t1 for p in pieces]
    breaks[0], breaks[-1] = 0.0, TWO_PI
    coef = [[float(p.kind), *p.coef] for p in pieces]
    return np.concatenate([[KIND_TOOLPATH, 0.0, TWO_PI, float(len(pieces))], breaks, np.ravel(coef)])


def piece_eval(piece: Piece, theta) -> np.ndarray:
    """(k, 6) rows x, y, x', y', x'', y'' of one piece at theta (rad), through the kernel."""
    t = np.ascontiguousarray(np.atleast_1d(np.asarray(theta, dtype=np.float64)))
    row = np.concatenate([[KIND_TOOLPATH, 0.0, TWO_PI, 1.0, piece.t0, piece.t1, float(piece.kind)], piece.coef])
    out = np.empty((t.size, 6))
    contour_eval_many(row, t, out)
    return out


def piece_bounds(piece: Piece):
    """Upper bounds of |r'|, |r''|, |r'''| over the piece (mm/rad^k)."""
    c = piece.coef
    if piece.kind == PIECE_LINE:
        return math.hypot(c[2], c[3]), 0.0, 0.0
    if piece.kind == PIECE_ARC:
        R, w = c[2], abs(c[4])
        return R * w, R * w * w, R * w ** 3
    h = piece.t1 - piece.t0
    a, b = np.abs(c[:6]), np.abs(c[6:])
    out = []
    for order in (1, 2, 3):  # |d^k/du^k sum c_j u^j| <= sum_j j!/(j-k)! |c_j| h^(j-k) on [0, h]
        f = np.array([math.perm(j, order) * h ** (j - order) if j >= order else 0.0 for j in range(6)])
        out.append(math.hypot(float(a @ f), float(b @ f)))
    return tuple(out)


# ----------------------------------------------------------------------------- programmed pieces
def _point(spec, field, index):
    try:
        x, y = (float(v) for v in spec[field])
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"toolpath: pieces[{index}] needs {field!r} as [x, y] (mm), got {spec.get(field)!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"toolpath: pieces[{index}] {field} = {[x, y]!r} must be finite (mm)")
    return (x, y)


def normalise_pieces(pieces) -> tuple:
    """Validated, JSON-friendly piece dicts, each starting at the previous one's end (snapped
    there when within JOIN_TOLERANCE); arcs with their sweep made explicit."""
    if isinstance(pieces, (str, bytes, dict)) or not hasattr(pieces, "__iter__"):
        raise ValueError(f"toolpath: pieces must be a list of piece dicts, got {pieces!r}")
    out = []
    end = None
    for i, spec in enumerate(pieces):
        if not isinstance(spec, dict) or spec.get("type") not in ("line", "arc"):
            raise ValueError(f"toolpath: pieces[{i}] = {spec!r} must be a dict with type 'line' or 'arc'")
        start = _point(spec, "start", i)
        if end is not None:
            gap = math.dist(start, end)
            if gap > JOIN_TOLERANCE:
                raise ValueError(f"toolpath: pieces[{i}] starts at {list(start)}, {gap:.3g} mm from the end "
                                 f"{list(end)} of pieces[{i - 1}]; allowed gap {JOIN_TOLERANCE} mm")
            start = end
        stop = _point(spec, "end", i)
        piece = {"type": spec["type"], "start": list(start), "end": list(stop)}
        if spec["type"] == "arc":
            centre = _point(spec, "centre", i)
            ccw = spec.get("ccw")
            if not isinstance(ccw, bool):
                raise ValueError(f"toolpath: pieces[{i}] ccw = {ccw!r} must be true or false")
            r0, r1 = math.dist(start, centre), math.dist(stop, centre)
            if r0 <= 1e-9:
                raise ValueError(f"toolpath: pieces[{i}] is an arc of radius {r0!r} mm; it must be > 0")
            if abs(r1 - r0) > JOIN_TOLERANCE + 1e-6 * r0:
                raise ValueError(f"toolpath: pieces[{i}] ends {abs(r1 - r0):.3g} mm off its circle (radius {r0:.6g} "
                                 f"mm from the start); allowed {JOIN_TOLERANCE} mm")
            piece.update(centre=list(centre), ccw=ccw)
            # the arc keeps its circle: it ends on it, at the programmed end's angle
            a1 = math.atan2(stop[1] - centre[1], stop[0] - centre[0])
            stop = (centre[0] + r0 * math.cos(a1), centre[1] + r0 * math.sin(a1))
            piece["end"] = list(stop)
        elif math.dist(start, stop) <= 1e-9:
            raise ValueError(f"toolpath: pieces[{i}] is a line of length 0 (from {list(start)} to itself)")
        if "feed" in spec:
            feed = spec["feed"]
            if not isinstance(feed, (int, float)) or isinstance(feed, bool) or not (0.0 < feed < 1e6):
                raise ValueError(f"toolpath: pieces[{i}] feed = {feed!r} must be a number in (0, 1e6) mm/s")
            piece["feed"] = float(feed)
        out.append(piece)
        end = stop
    if not out:
        raise ValueError("toolpath: pieces must name at least one line or arc")
    return tuple(out)


def arc_angles(spec) -> tuple:
    """(radius, start angle, signed sweep) of an arc piece dict (mm, rad); a full circle when
    its end is its start."""
    (sx, sy), (ex, ey), (cx, cy) = spec["start"], spec["end"], spec["centre"]
    radius = math.hypot(sx - cx, sy - cy)
    a0 = math.atan2(sy - cy, sx - cx)
    a1 = math.atan2(ey - cy, ex - cx)
    if math.hypot(ex - sx, ey - sy) <= 1e-9:
        turn = TWO_PI
    else:
        turn = (a1 - a0) % TWO_PI if spec["ccw"] else (a0 - a1) % TWO_PI
        turn = turn or TWO_PI
    return radius, a0, turn if spec["ccw"] else -turn


def piece_length(spec) -> float:
    if spec["type"] == "line":
        return math.dist(spec["start"], spec["end"])
    radius, _, sweep = arc_angles(spec)
    return radius * abs(sweep)


def programmed_pieces(specs) -> List[Piece]:
    """The packed pieces of the programmed (sharp) path, theta in proportion to arc length."""
    lengths = np.array([piece_length(s) for s in specs])
    breaks = np.concatenate([[0.0], TWO_PI * np.cumsum(lengths) / lengths.sum()])
    breaks[-1] = TWO_PI
    out = []
    for spec, t0, t1 in zip(specs, breaks[:-1], breaks[1:]):
        if spec["type"] == "line":
            out.append(line_piece(spec["start"], spec["end"], t0, t1))
        else:
            radius, a0, sweep = arc_angles(spec)
            out.append(arc_piece(spec["centre"], radius, a0, sweep, t0, t1))
    return out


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
        from .blend import blend_corners

        tol = self.blend_tolerance
        if not isinstance(tol, (int, float)) or isinstance(tol, bool) or not (0.0 <= tol <= 10.0):
            raise ValueError(f"toolpath: blend_tolerance = {tol!r} must be a number in [0, 10] mm")
        object.__setattr__(self, "blend_tolerance", float(tol))
        specs = normalise_pieces(self.pieces)
        object.__setattr__(self, "pieces", _frozen(specs))
        sharp = programmed_pieces(specs)
        packed = blend_corners(sharp, float(tol)) if tol > 0.0 else sharp
        # a blended path carries its programmed path, against which the loop measures the
        # contour error (kernels/geometry.py: metric_offset); the flag 0.0 says none follows
        tail = [1.0, pack(sharp)] if packed is not sharp else [0.0]
        object.__setattr__(self, "_row", np.concatenate([pack(packed)] + [np.atleast_1d(x) for x in tail]))
        object.__setattr__(self, "_packed_pieces", tuple(packed))

    @property
    def params(self):
        return {"pieces": [_thawed(p) for p in self.pieces], "blend_tolerance": self.blend_tolerance}

    @cached_property
    def programmed(self) -> "Toolpath":
        """The sharp path as programmed (blend tolerance 0), with the same theta."""
        return self if self.blend_tolerance == 0.0 else Toolpath([_thawed(p) for p in self.pieces], 0.0)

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

    def _breaks(self):
        return np.array([0.0] + [p.t1 for p in self._packed_pieces[:-1]] + [TWO_PI])

    def max_speed_per_rad(self):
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


def polyline(points, blend_tolerance: float = 0.01) -> Toolpath:
    """The toolpath through ``points`` ((m, 2) mm, m >= 2) by straight lines."""
    try:
        p = np.array(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"polyline: points must be an (m, 2) array of numbers (mm), got {points!r}") from None
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise ValueError(f"polyline: points must have shape (m, 2) with m >= 2, got shape {p.shape}")
    pieces = [{"type": "line", "start": a.tolist(), "end": b.tolist()} for a, b in zip(p[:-1], p[1:])]
    return Toolpath(pieces, blend_tolerance)
