"""The pieces of a toolpath: line segments and circular arcs (exact, not splined) and the quintic
blends that round their corners (blend.py), as packed rows the kernel evaluates, and the
programmed pieces' normalisation. The Toolpath contour built of them is toolpath.py. Units mm, rad.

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
from typing import Iterable, List, NamedTuple, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..kernels.geometry import (KIND_TOOLPATH, PIECE_ARC, PIECE_LINE, TWO_PI,
                                contour_eval_many)

#: how far apart (mm) a piece's start may be from the previous piece's end, and an arc's end
#: from its circle (the G-code reader's own tolerance, for radii that CAM output rounds)
JOIN_TOLERANCE = 1e-3


class Piece(NamedTuple):
    """One packed piece on [t0, t1] (rad): its kernel type and 12 coefficients in u = t - t0."""

    kind: int
    coef: tuple
    t0: float
    t1: float


def line_piece(p0: Sequence[float], p1: Sequence[float], t0: float, t1: float) -> Piece:
    v = (np.asarray(p1, float) - np.asarray(p0, float)) / (t1 - t0)
    return Piece(PIECE_LINE, (float(p0[0]), float(p0[1]), float(v[0]), float(v[1])) + (0.0,) * 8, t0, t1)


def arc_piece(centre: Sequence[float], radius: float, phi0: float, sweep: float, t0: float, t1: float) -> Piece:
    w = sweep / (t1 - t0)
    return Piece(PIECE_ARC, (float(centre[0]), float(centre[1]), float(radius), float(phi0), float(w)) + (0.0,) * 7,
                 t0, t1)


def pack(pieces: Sequence[Piece]) -> np.ndarray:
    """The kernel row of an open toolpath (layout in kernels/geometry.py)."""
    breaks = [pieces[0].t0] + [p.t1 for p in pieces]
    breaks[0], breaks[-1] = 0.0, TWO_PI
    coef = [[float(p.kind), *p.coef] for p in pieces]
    return np.concatenate([[KIND_TOOLPATH, 0.0, TWO_PI, float(len(pieces))], breaks, np.ravel(coef)])


def piece_eval(piece: Piece, theta: ArrayLike) -> np.ndarray:
    """(k, 6) rows x, y, x', y', x'', y'' of one piece at theta (rad), through the kernel."""
    t = np.ascontiguousarray(np.atleast_1d(np.asarray(theta, dtype=np.float64)))
    row = np.concatenate([[KIND_TOOLPATH, 0.0, TWO_PI, 1.0, piece.t0, piece.t1, float(piece.kind)], piece.coef])
    out = np.empty((t.size, 6))
    contour_eval_many(row, t, out)
    return out


def piece_bounds(piece: Piece) -> tuple[float, float, float]:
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


def normalise_pieces(pieces: Iterable[dict]) -> tuple:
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
        _join_options(spec, piece, i)
        out.append(piece)
        end = stop
    if not out:
        raise ValueError("toolpath: pieces must name at least one line or arc")
    return tuple(out)


MAX_DWELL_S = 3600.0  # s: the longest dwell (G4 P) a piece may end with


def _join_options(spec: dict, piece: dict, index: int) -> None:
    """Copy the optional keys of how a piece ends and whether it cuts, checked:

    * ``stop_after`` (s, in [0, MAX_DWELL_S]): the feed stops at the piece's end and dwells this
      long (0: an exact stop without a dwell, G61 or ``G4 P0``);
    * ``tolerance`` (mm, in [0, 10]): the blend tolerance of the join after the piece, overriding
      the toolpath's (``G64 P``); 0 keeps that corner sharp;
    * ``cutting`` (bool): whether the tool cuts material along the piece (engagement)."""
    if spec.get("stop_after") is not None:
        dwell = spec["stop_after"]
        if not isinstance(dwell, (int, float)) or isinstance(dwell, bool) or not (0.0 <= dwell <= MAX_DWELL_S):
            raise ValueError(f"toolpath: pieces[{index}] stop_after = {dwell!r} must be a number in "
                             f"[0, {MAX_DWELL_S:g}] s (the dwell at its end)")
        piece["stop_after"] = float(dwell)
    if spec.get("tolerance") is not None:
        tol = spec["tolerance"]
        if not isinstance(tol, (int, float)) or isinstance(tol, bool) or not (0.0 <= tol <= 10.0):
            raise ValueError(f"toolpath: pieces[{index}] tolerance = {tol!r} must be a number in [0, 10] mm "
                             "(the blend tolerance of the join after it)")
        piece["tolerance"] = float(tol)
    if "cutting" in spec:
        if not isinstance(spec["cutting"], bool):
            raise ValueError(f"toolpath: pieces[{index}] cutting = {spec['cutting']!r} must be true or false")
        piece["cutting"] = spec["cutting"]


def arc_angles(spec: dict) -> tuple:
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


def piece_length(spec: dict) -> float:
    if spec["type"] == "line":
        return math.dist(spec["start"], spec["end"])
    radius, _, sweep = arc_angles(spec)
    return radius * abs(sweep)


def programmed_pieces(specs: Sequence[dict]) -> List[Piece]:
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
