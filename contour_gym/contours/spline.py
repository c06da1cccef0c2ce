"""Cubic splines through points: periodic (closed) or natural (open), chord-length knots."""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np

from ..kernels.geometry import G_CLOSED, G_P0, KIND_SPLINE, TWO_PI
from .base import Contour, _subdivide, _COARSE_INTERVALS


#: the most points a spline takes (its fit is O(m); the distance search holds m segments)
MAX_SPLINE_POINTS = 100_000
#: the shortest chord allowed, as a share of the polygon's length (shorter ones make knots degenerate)
MIN_CHORD_SHARE = 1e-9


def _spline_points(points, closed):
    """Validate spline points -> float64 (m, 2) array (exact duplicate closing point dropped)."""
    if not isinstance(closed, (bool, np.bool_)):
        raise ValueError(f"spline: closed must be a bool, got {closed!r}")
    try:
        p = np.array(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"spline: points must be an (m, 2) array of numbers (mm), got {points!r}") from None
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"spline: points must have shape (m, 2), got shape {p.shape}")
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"spline: points must be finite, got {p[i].tolist()} at row {i}")
    if closed and len(p) > 1 and np.array_equal(p[0], p[-1]):
        p = p[:-1]  # documented: an exact duplicate closing point is dropped
    if len(p) < 4:
        raise ValueError(f"spline: points needs at least 4 distinct points (m >= 4), got m = {len(p)}")
    nxt = np.roll(p, -1, axis=0) if closed else p[1:]
    rep = np.all(nxt == p[: len(nxt)], axis=1)
    if rep.any():
        i = int(np.argmax(rep))
        j = (i + 1) % len(p)
        raise ValueError(
            f"spline: points must not repeat consecutively, got {p[i].tolist()} at rows {i} and {j}")
    if len(p) > MAX_SPLINE_POINTS:
        raise ValueError(f"spline: points has m = {len(p)} rows; at most {MAX_SPLINE_POINTS} are allowed")
    # a chord far shorter than the curve makes the knots (and the fit) degenerate
    chords = np.hypot(*(nxt - p[: len(nxt)]).T)
    short = chords < MIN_CHORD_SHARE * chords.sum()
    if short.any():
        i = int(np.argmax(short))
        j = (i + 1) % len(p)
        raise ValueError(f"spline: the points at rows {i} and {j} ({p[i].tolist()}, {p[j].tolist()}) are "
                         f"{chords[i]:.3g} mm apart, less than {MIN_CHORD_SHARE:g} of the polygon's length "
                         f"{chords.sum():.6g} mm: drop one or space them out")
    p.setflags(write=False)
    return p



def _fit_spline(p, closed):
    """Packed row of the cubic spline through ``p`` (closed: periodic C2; open: natural)."""
    seg_end = np.roll(p, -1, axis=0) if closed else p[1:]
    chords = np.hypot(*(seg_end - p[: len(seg_end)]).T)
    S = len(chords)
    knots = np.empty(S + 1)
    knots[0] = 0.0
    knots[1:] = TWO_PI * np.cumsum(chords) / chords.sum()
    knots[-1] = TWO_PI
    h = np.diff(knots)
    slope = (seg_end - p[:S]) / h[:, None]          # (S, 2) chord slopes
    n = len(p)
    # second derivatives M at the points: h_{j-1} M_{j-1} + 2(h_{j-1}+h_j) M_j + h_j M_{j+1}
    #                                      = 6 (slope_j - slope_{j-1})
    # a (cyclic) tridiagonal, strictly diagonally dominant system: O(m), no pivoting needed
    rhs = np.zeros((n, 2))
    if closed:
        hp = np.roll(h, 1)  # h_{j-1}
        rhs[:] = 6.0 * (slope - np.roll(slope, 1, axis=0))
        M = cyclic_tridiagonal_solve(hp, 2.0 * (hp + h), h.copy(), rhs)
    else:
        # rows 1..n-2 as above; rows 0 and n-1 are the natural ends, M = 0
        lower = np.concatenate([[0.0], h[:-1], [0.0]])
        upper = np.concatenate([[0.0], h[1:], [0.0]])
        diag = np.concatenate([[1.0], 2.0 * (h[:-1] + h[1:]), [1.0]])
        rhs[1:-1] = 6.0 * (slope[1:] - slope[:-1])
        M = tridiagonal_solve(lower, diag, upper, rhs)
    M0 = M[:S]
    M1 = M[(np.arange(S) + 1) % n]
    hh = h[:, None]
    c0 = p[:S]
    c1 = slope - hh * (2.0 * M0 + M1) / 6.0
    c2 = 0.5 * M0
    c3 = (M1 - M0) / (6.0 * hh)
    coef = np.stack([c0[:, 0], c1[:, 0], c2[:, 0], c3[:, 0],
                     c0[:, 1], c1[:, 1], c2[:, 1], c3[:, 1]], axis=1)
    head = [KIND_SPLINE, 1.0 if closed else 0.0, TWO_PI, float(S)]
    return np.concatenate([head, knots, coef.ravel()])


def tridiagonal_solve(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve the tridiagonal system (lower[j] x[j-1] + diag[j] x[j] + upper[j] x[j+1] =
    rhs[j]; lower[0] and upper[-1] unused) by the Thomas algorithm, for (n, k) rhs."""
    n = len(diag)
    c = np.zeros(n)
    d = np.array(rhs, dtype=np.float64)
    b = float(diag[0])
    c[0] = upper[0] / b if n > 1 else 0.0
    d[0] = d[0] / b
    for j in range(1, n):
        b = diag[j] - lower[j] * c[j - 1]
        if j < n - 1:
            c[j] = upper[j] / b
        d[j] = (d[j] - lower[j] * d[j - 1]) / b
    for j in range(n - 2, -1, -1):
        d[j] -= c[j] * d[j + 1]
    return d


def cyclic_tridiagonal_solve(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """The periodic tridiagonal system (lower[0] couples x[0] to x[n-1], upper[n-1] couples
    x[n-1] to x[0]) by Sherman-Morrison on the tridiagonal one."""
    n = len(diag)
    gamma = -diag[0]
    dd = np.array(diag, dtype=np.float64)
    dd[0] -= gamma
    dd[-1] -= lower[0] * upper[-1] / gamma
    x = tridiagonal_solve(lower, dd, upper, rhs)
    u = np.zeros((n, 1))
    u[0, 0] = gamma
    u[-1, 0] = upper[-1]
    z = tridiagonal_solve(lower, dd, upper, u)
    # v = (1, 0, ..., 0, lower[0] / gamma)
    vx = x[0] + lower[0] / gamma * x[-1]
    vz = z[0, 0] + lower[0] / gamma * z[-1, 0]
    return x - np.outer(z[:, 0], vx / (1.0 + vz))


def _spline_parts(row):
    """(closed, knots (S+1,), coef (S, 8)) of a packed spline row."""
    S = int(row[G_P0])
    k0 = G_P0 + 1
    knots = row[k0:k0 + S + 1]
    coef = row[k0 + S + 1:k0 + S + 1 + 8 * S].reshape(S, 8)
    return row[G_CLOSED] > 0.5, knots, coef



@dataclass(frozen=True, eq=True)
class Spline(Contour):
    """Cubic spline through ``points`` (mm, stored as a tuple of (x, y)) with chord-length
    knots scaled to 0..2*pi.  closed=True: periodic, C2 everywhere including the seam;
    closed=False: natural (r'' = 0 at both ends)."""

    points: tuple
    closed: bool = True
    name: ClassVar[str] = "spline"

    def __post_init__(self):
        p = _spline_points(self.points, self.closed)
        object.__setattr__(self, "closed", bool(self.closed))
        object.__setattr__(self, "points", tuple((float(x), float(y)) for x, y in p))
        if "_row" not in self.__dict__:
            object.__setattr__(self, "_row", _fit_spline(p, self.closed))

    @classmethod
    def _from_row(cls, row):
        closed, knots, coef = _spline_parts(row)
        pts = coef[:, [0, 4]]
        if not closed:  # the last point is the end of the last segment
            u = knots[-1] - knots[-2]
            c = coef[-1]
            end = [c[0] + u * (c[1] + u * (c[2] + u * c[3])), c[4] + u * (c[5] + u * (c[6] + u * c[7]))]
            pts = np.vstack([pts, end])
        obj = cls.__new__(cls)
        object.__setattr__(obj, "_row", np.array(row, dtype=np.float64))
        obj.__init__(pts, closed)
        return obj

    @property
    def points_array(self) -> np.ndarray:
        """The points as a (m, 2) float64 array (mm)."""
        return np.array(self.points)

    @property
    def knots(self) -> np.ndarray:
        """Knot parameters (rad), 0 .. 2*pi; point j sits at knots[j]."""
        return _spline_parts(self._row)[1].copy()

    @property
    def params(self) -> dict:
        return {"points": [list(p) for p in self.points], "closed": self.closed}

    def _breaks(self):
        return self.knots

    def _segment_bounds(self):
        """Per segment: max |r'| (the quartic |r'|^2 maximised over its critical
        points), max |r''| (exact: r'' is linear in u) and |r'''| (constant)."""
        _, knots, c = _spline_parts(self._row)
        h = np.diff(knots)
        d2a = np.hypot(2 * c[:, 2], 2 * c[:, 6])
        d2b = np.hypot(2 * c[:, 2] + 6 * c[:, 3] * h, 2 * c[:, 6] + 6 * c[:, 7] * h)
        k3 = 6.0 * np.hypot(c[:, 3], c[:, 7])
        v = np.empty(len(h))
        for j in range(len(h)):
            dx = np.array([3 * c[j, 3], 2 * c[j, 2], c[j, 1]])
            dy = np.array([3 * c[j, 7], 2 * c[j, 6], c[j, 5]])
            s2 = np.polyadd(np.polymul(dx, dx), np.polymul(dy, dy))
            ds2 = np.polyder(s2)
            # real parts of all roots inside the segment: a superset of the critical
            # points, each a real curve parameter, so the max is never overstated
            roots = np.roots(ds2).real if np.any(ds2) else np.empty(0)
            cand = np.concatenate([[0.0, h[j]], roots[(roots > 0.0) & (roots < h[j])]])
            v[j] = math.sqrt(max(np.polyval(s2, cand).max(), 0.0))
        return knots, v, np.maximum(d2a, d2b), k3

    def max_speed_per_rad(self) -> float:
        return float(self._segment_bounds()[1].max())

    @cached_property
    def _search_grid(self):
        knots, _, k2, k3 = self._segment_bounds()
        c = _spline_parts(self._row)[2]
        h = np.diff(knots)
        # rigorous speed bound: r' is quadratic, so |r'| <= max at the ends + h^2/8 |r'''|
        va = np.hypot(c[:, 1], c[:, 5])
        vb = np.hypot(c[:, 1] + h * (2 * c[:, 2] + 3 * h * c[:, 3]),
                      c[:, 5] + h * (2 * c[:, 6] + 3 * h * c[:, 7]))
        v = np.maximum(va, vb) + h * h / 8.0 * k3
        ta = _subdivide(knots, TWO_PI / _COARSE_INTERVALS)
        seg = np.clip(np.searchsorted(knots, 0.5 * (ta[:-1] + ta[1:])) - 1, 0, len(h) - 1)
        # 1e-9 relative headroom covers rounding in the bounds
        return ta, v[seg] * (1 + 1e-9), k2[seg] * (1 + 1e-9), k3[seg] * (1 + 1e-9)
