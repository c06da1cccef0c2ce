"""Public contour API: reference curves for the two-axis stage (units mm, rad).

Every contour is an immutable object that packs into the float64 row evaluated by
:func:`contour_gym.kernels.geometry.contour_eval`; ``point``, ``derivative`` and
``second_derivative`` call that kernel, so Python and jitted code agree by construction.

Families (``make(name, **params)`` or the module-level functions of the same name)::

    circle(radius)              (R cos t, R sin t)
    astroid(a)                  (a cos^3 t, a sin^3 t), packed as hypocycloid(a/4, 4)
    lemniscate(a)               Bernoulli: (a cos t, a sin t cos t) / (1 + sin^2 t)
    hypocycloid(r, n)           n >= 3 cusps, rolling radius r
    spline(points, closed=True) cubic spline through (m, 2) points, chord-length
                                knots scaled to 0..2*pi; closed = periodic (C2 at the
                                seam), open = natural (r'' = 0 at both ends)

A closed spline may not repeat its first point at the end; an exact duplicate closing
point is accepted and dropped.

``distance(points)`` / ``closest(points)`` return the exact (global) shortest distance
to the whole curve; see :func:`_closest_kernel` for the branch-and-bound that
guarantees it.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
from numba import njit

from .kernels.geometry import (
    G_CLOSED,
    G_KIND,
    G_P0,
    G_PERIOD,
    KIND_CIRCLE,
    KIND_HYPOCYCLOID,
    KIND_LEMNISCATE,
    KIND_SPLINE,
    TWO_PI,
    contour_eval,
    contour_eval_many,
)

__all__ = [
    "Contour", "Circle", "Astroid", "Lemniscate", "Hypocycloid", "Spline",
    "make", "from_packed", "circle", "astroid", "lemniscate", "hypocycloid", "spline",
    "KNOWN_CONTOURS",
]

_DIST_TOL = 1e-11      # mm: branch-and-bound stops when it cannot improve by more
_COARSE_INTERVALS = 256  # first-level parameter intervals per pass (efficiency only)


# ----------------------------------------------------------------------------- validation
def _positive(family, field, value):
    """Return ``value`` as float if it is a finite real number > 0 (mm), else ValueError."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if ok:
        value = float(value)
        ok = math.isfinite(value) and value > 0.0
    if not ok:
        raise ValueError(f"{family}: {field} must be a finite number > 0 (mm), got {value!r}")
    return value


def _cusps(value):
    """Return ``value`` as int if it is an integer >= 3 (integral floats accepted)."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if ok:
        try:
            ok = float(value) == int(value) and int(value) >= 3
        except (OverflowError, ValueError):
            ok = False
    if not ok:
        raise ValueError(f"hypocycloid: n must be an integer >= 3 (number of cusps), got {value!r}")
    return int(value)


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
    p.setflags(write=False)
    return p


# ----------------------------------------------------------------------------- spline fit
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
    A = np.zeros((n, n))
    rhs = np.zeros((n, 2))
    if closed:
        for j in range(n):
            hp, hj = h[j - 1], h[j]
            A[j, (j - 1) % n] += hp
            A[j, j] += 2.0 * (hp + hj)
            A[j, (j + 1) % n] += hj
            rhs[j] = 6.0 * (slope[j] - slope[j - 1])
    else:
        A[0, 0] = A[-1, -1] = 1.0                    # natural ends: M = 0
        for j in range(1, n - 1):
            A[j, j - 1] = h[j - 1]
            A[j, j] = 2.0 * (h[j - 1] + h[j])
            A[j, j + 1] = h[j]
            rhs[j] = 6.0 * (slope[j] - slope[j - 1])
    M = np.linalg.solve(A, rhs)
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


def _spline_parts(row):
    """(closed, knots (S+1,), coef (S, 8)) of a packed spline row."""
    S = int(row[G_P0])
    k0 = G_P0 + 1
    knots = row[k0:k0 + S + 1]
    coef = row[k0 + S + 1:k0 + S + 1 + 8 * S].reshape(S, 8)
    return row[G_CLOSED] > 0.5, knots, coef


# ----------------------------------------------------------------------------- base class
class Contour:
    """Base of all contour families: parameter theta (rad), positions in mm.

    Subclasses set ``name`` and build ``self._row`` (the packed kernel row)."""

    name: ClassVar[str] = ""
    closed: bool = True
    period: ClassVar[float] = TWO_PI

    # -- packing / description
    def packed(self) -> np.ndarray:
        """The float64 row for ``contour_eval`` (layout in kernels/geometry.py); a copy."""
        return self._row.copy()

    @property
    def params(self) -> dict:
        """The user parameters (mm), JSON-friendly."""
        raise NotImplementedError

    def describe(self) -> dict:
        """{'name': ..., 'params': ...}, JSON-friendly."""
        return {"name": self.name, "params": self.params}

    # -- evaluation through the kernel
    def _eval(self, theta):
        t = np.asarray(theta, dtype=np.float64)
        flat = np.ascontiguousarray(t.reshape(-1))
        out = np.empty((flat.size, 6))
        contour_eval_many(self._row, flat, out)
        return out.reshape(t.shape + (6,))

    def point(self, theta):
        """r(theta) in mm: scalar -> (2,), shape (k,) -> (k, 2)."""
        return self._eval(theta)[..., 0:2]

    def derivative(self, theta):
        """r'(theta) in mm/rad, shaped like :meth:`point`."""
        return self._eval(theta)[..., 2:4]

    def second_derivative(self, theta):
        """r''(theta) in mm/rad^2, shaped like :meth:`point`."""
        return self._eval(theta)[..., 4:6]

    def curvature(self, theta):
        """Signed curvature (x'y'' - y'x'')/|r'|^3 in 1/mm; +inf where r' = 0 (a cusp)."""
        e = self._eval(theta)
        num = e[..., 2] * e[..., 5] - e[..., 3] * e[..., 4]
        den = np.hypot(e[..., 2], e[..., 3]) ** 3
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(den > 0.0, num / den, np.inf)
        return k[()] if np.ndim(k) == 0 else k

    # -- integral quantities
    def _breaks(self) -> np.ndarray:
        """Parameter break points (rad) between which the curve is analytic."""
        return np.linspace(0.0, TWO_PI, 17)

    def length(self) -> float:
        """Arc length of one pass (mm): adaptive Gauss-Legendre between analytic breaks."""
        return _arc_length(self, self._breaks())

    def speed_scale(self) -> float:
        """Mean |r'| over one pass (mm/rad): length / period, the contour's size in the Newton CEE's units."""
        return self.length() / self.period

    def max_speed_per_rad(self) -> float:
        """max |r'(theta)| over one pass (mm/rad)."""
        raise NotImplementedError

    # -- bounds for the distance search (all are upper bounds over an interval)
    def _bounds(self):
        """(V, K2, K3): upper bounds of |r'|, |r''|, |r'''| over the pass."""
        raise NotImplementedError

    @cached_property
    def _search_grid(self):
        """First-level intervals for distance(): endpoints ta (rad) and per-interval bounds."""
        br = self._breaks()
        ta = _subdivide(br, TWO_PI / _COARSE_INTERVALS)
        V, K2, K3 = self._bounds()
        nI = len(ta) - 1
        return (ta, np.full(nI, V), np.full(nI, K2), np.full(nI, K3))

    # -- distance
    def closest(self, points):
        """(theta, distance) of the globally nearest curve point to each point (rad, mm).

        ``points``: (n, 2) or (2,) mm.  theta lies in [0, 2*pi) for a closed curve and in
        [0, 2*pi] for an open one (whose end points count)."""
        p, single = _as_points(points)
        t, d = self._closest(p)
        return (t[0], d[0]) if single else (t, d)

    def distance(self, points):
        """Exact shortest distance (mm) from each (n, 2) point to the whole curve."""
        return self.closest(points)[1]

    def _closest(self, p):
        ta, V, K2, K3 = self._search_grid
        t = np.empty(len(p))
        d = np.empty(len(p))
        _closest_kernel(self._row, ta, V, K2, K3, p, _DIST_TOL, t, d)
        if self.closed:
            t = np.where(t >= TWO_PI, t - TWO_PI, t)
        return t, d


def _as_points(points):
    p = np.asarray(points, dtype=np.float64)
    single = p.ndim == 1
    if single:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2) or (2,), got shape {np.shape(points)}")
    if not np.isfinite(p).all():
        raise ValueError("points must be finite (mm)")
    return np.ascontiguousarray(p), single


def _subdivide(breaks, hmax):
    """Split each [breaks[i], breaks[i+1]] into equal pieces no longer than hmax."""
    out = [breaks[:1]]
    for a, b in zip(breaks[:-1], breaks[1:]):
        q = max(1, int(math.ceil((b - a) / hmax - 1e-9)))
        pts = a + (b - a) * np.arange(1, q + 1) / q
        pts[-1] = b
        out.append(pts)
    return np.concatenate(out)


_GL_X, _GL_W = np.polynomial.legendre.leggauss(12)


def _arc_length(c, breaks, rtol=1e-14):
    """Integrate |r'| over [breaks[0], breaks[-1]] by adaptive 12-point Gauss-Legendre."""

    def gl(a, b):
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        t = mid[:, None] + half[:, None] * _GL_X[None, :]
        v = c.derivative(t.ravel()).reshape(t.shape + (2,))
        return half * (np.hypot(v[..., 0], v[..., 1]) @ _GL_W)

    a, b = np.asarray(breaks[:-1], float), np.asarray(breaks[1:], float)
    whole = gl(a, b)
    total = 0.0
    for _ in range(40):
        m = 0.5 * (a + b)
        left, right = gl(a, m), gl(m, b)
        err = np.abs(left + right - whole)
        scale = abs(total) + np.sum(np.abs(whole))
        done = err <= rtol * scale + 1e-300
        total += float(np.sum((left + right)[done]))
        keep = ~done
        if not keep.any():
            return total
        a = np.concatenate([a[keep], m[keep]])
        b = np.concatenate([m[keep], b[keep]])
        whole = np.concatenate([left[keep], right[keep]])
    return total + float(np.sum(whole))


# ----------------------------------------------------------------------------- families
@dataclass(frozen=True)
class Circle(Contour):
    """Circle of radius ``radius`` (mm) about the origin, counter-clockwise from (R, 0)."""

    radius: float
    name: ClassVar[str] = "circle"

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive("circle", "radius", self.radius))
        object.__setattr__(self, "_row", np.array([KIND_CIRCLE, 1.0, TWO_PI, self.radius]))

    @property
    def params(self):
        return {"radius": self.radius}

    def max_speed_per_rad(self):
        return self.radius

    def _bounds(self):
        R = self.radius
        return R, R, R

    def _closest(self, p):
        """Closed form: distance ||p| - R|, theta = atan2 (0 at the centre, distance R)."""
        rho = np.hypot(p[:, 0], p[:, 1])
        t = np.mod(np.arctan2(p[:, 1], p[:, 0]), TWO_PI)
        t = np.where(t >= TWO_PI, 0.0, t)
        return t, np.abs(rho - self.radius)


@dataclass(frozen=True)
class Hypocycloid(Contour):
    """Hypocycloid with ``n`` cusps and rolling radius ``r`` (mm); cusps at t = 2 pi k / n,
    outer radius r n."""

    r: float
    n: int
    name: ClassVar[str] = "hypocycloid"

    def __post_init__(self):
        object.__setattr__(self, "r", _positive(self.name, "r", self.r))
        object.__setattr__(self, "n", _cusps(self.n))
        object.__setattr__(self, "_row", np.array(
            [KIND_HYPOCYCLOID, 1.0, TWO_PI, self.r, float(self.n)]))

    @property
    def params(self):
        return {"r": self.r, "n": self.n}

    def _breaks(self):
        return np.linspace(0.0, TWO_PI, self.n + 1)  # cusps: |r'| = 2 r (n-1) |sin(n t/2)|

    def max_speed_per_rad(self):
        return 2.0 * self.r * (self.n - 1)

    def _bounds(self):
        r, m = self.r, self.n - 1.0
        return 2.0 * r * m, r * m * (1.0 + m), r * m * (1.0 + m * m)


@dataclass(frozen=True)
class Astroid(Hypocycloid):
    """Astroid (a cos^3 t, a sin^3 t), a in mm; packed as hypocycloid(r = a/4, n = 4)."""

    a: float = None
    r: float = None
    n: int = 4
    name: ClassVar[str] = "astroid"

    def __init__(self, a):
        object.__setattr__(self, "a", _positive("astroid", "a", a))
        object.__setattr__(self, "r", self.a / 4.0)
        object.__setattr__(self, "n", 4)
        object.__setattr__(self, "_row", np.array([KIND_HYPOCYCLOID, 1.0, TWO_PI, self.r, 4.0]))

    def __repr__(self):
        return f"Astroid(a={self.a!r})"

    @property
    def params(self):
        return {"a": self.a}


@dataclass(frozen=True)
class Lemniscate(Contour):
    """Lemniscate of Bernoulli with half-width ``a`` (mm); crosses itself at the origin
    (t = pi/2, 3 pi/2).  |r'| = a / sqrt(1 + sin^2 t)."""

    a: float
    name: ClassVar[str] = "lemniscate"

    def __post_init__(self):
        object.__setattr__(self, "a", _positive("lemniscate", "a", self.a))
        object.__setattr__(self, "_row", np.array([KIND_LEMNISCATE, 1.0, TWO_PI, self.a]))

    @property
    def params(self):
        return {"a": self.a}

    def max_speed_per_rad(self):
        return self.a

    def _bounds(self):
        # |r''| and |r'''| maxima from a 2^16 grid with a 10 % margin (the grid undershoots
        # the max of these smooth functions by far less than 1e-6 relative); r''' by
        # differencing r'' on the grid (mean-value theorem, plus the same margin).
        t = np.linspace(0.0, TWO_PI, 65537)
        e = self._eval(t)
        k2 = np.hypot(e[:, 4], e[:, 5]).max()
        k3 = (np.hypot(np.diff(e[:, 4]), np.diff(e[:, 5])) / np.diff(t)).max()
        return self.a, 1.1 * k2, 1.1 * k3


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
    def params(self):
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

    def max_speed_per_rad(self):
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


# ----------------------------------------------------------------------------- distance
@njit(cache=True)
def _seg_dist2(px, py, ax, ay, bx, by):
    """Squared distance (mm^2) from p to the segment [a, b]."""
    ex = bx - ax
    ey = by - ay
    ee = ex * ex + ey * ey
    s = 0.0
    if ee > 0.0:
        s = ((px - ax) * ex + (py - ay) * ey) / ee
        s = min(1.0, max(0.0, s))
    return (ax + s * ex - px) ** 2 + (ay + s * ey - py) ** 2


@njit(cache=True)
def _newton(g, px, py, a, b, U, tbest):
    """Minimise J = |r - p|^2 / 2 on [a, b] where J is known convex: safeguarded Newton on
    J' = (r - p).r' inside the sign bracket (bisection when a step leaves it). Every
    evaluated curve point may lower the incumbent (U, tbest)."""
    x, y, dx, dy, ddx, ddy = contour_eval(g, a)
    fa = (x - px) * dx + (y - py) * dy
    if fa >= 0.0:
        return U, tbest  # minimum at a, already an incumbent candidate
    x, y, dx, dy, ddx, ddy = contour_eval(g, b)
    fb = (x - px) * dx + (y - py) * dy
    if fb <= 0.0:
        return U, tbest
    lo = a
    hi = b
    t = lo - fa * (hi - lo) / (fb - fa)  # secant start
    for _ in range(80):
        x, y, dx, dy, ddx, ddy = contour_eval(g, t)
        d = math.sqrt((x - px) ** 2 + (y - py) ** 2)
        if d < U:
            U = d
            tbest = t
        f = (x - px) * dx + (y - py) * dy
        if f == 0.0:
            break
        if f < 0.0:
            lo = t
        else:
            hi = t
        fp = dx * dx + dy * dy + (x - px) * ddx + (y - py) * ddy
        tn = 0.5 * (lo + hi)
        if fp > 0.0:
            step = t - f / fp
            if lo < step < hi:
                tn = step
        if abs(tn - t) <= 4e-16 * max(1.0, abs(t)) or hi - lo <= 4e-16 * max(1.0, abs(t)):
            break
        t = tn
    return U, tbest


@njit(cache=True)
def _refine(g, px, py, a, b, ra, rb, V, K2, K3, U, tbest, tol, stack):
    """Branch and bound on the parameter interval [a, b] (rad) for min |r(t) - p|.

    Bounds (V, K2, K3 >= max |r'|, |r''|, |r'''| on [a, b]):
      * the arc over [u, v] lies within e = (v-u)^2/8 K2 of its chord (linear
        interpolation error), so dist(p, arc) >= dist(p, chord) - e: prune if that
        cannot beat the incumbent U by more than tol;
      * J'' = |r'|^2 + (r-p).r'' changes by at most (v-u)/2 * (3 V K2 + D K3) from its
        mid value (D bounds |r - p|); if J'' > 0 throughout, J is convex and Newton
        finds its unique minimum;
      * otherwise split in two; an interval whose whole arc is shorter than tol is done.
    """
    sp = 0
    stack[0, 0] = a
    stack[0, 1] = b
    stack[0, 2] = ra[0]
    stack[0, 3] = ra[1]
    stack[0, 4] = rb[0]
    stack[0, 5] = rb[1]
    sp = 1
    while sp > 0:
        sp -= 1
        a = stack[sp, 0]
        b = stack[sp, 1]
        ax = stack[sp, 2]
        ay = stack[sp, 3]
        bx = stack[sp, 4]
        by = stack[sp, 5]
        w = b - a
        e = w * w * 0.125 * K2
        thr = U - tol + e  # survive iff chord distance < thr
        if thr <= 0.0 or _seg_dist2(px, py, ax, ay, bx, by) >= thr * thr:
            continue
        m = 0.5 * (a + b)
        x, y, dx, dy, ddx, ddy = contour_eval(g, m)
        dm = math.sqrt((x - px) ** 2 + (y - py) ** 2)
        if dm < U:
            U = dm
            tbest = m
        da = math.sqrt((ax - px) ** 2 + (ay - py) ** 2)
        db = math.sqrt((bx - px) ** 2 + (by - py) ** 2)
        D = max(da, db) + e
        jpp = dx * dx + dy * dy + (x - px) * ddx + (y - py) * ddy
        if jpp - 0.5 * w * (3.0 * V * K2 + D * K3) > 0.0:
            U, tbest = _newton(g, px, py, a, b, U, tbest)
            continue
        if w * V <= tol or not (a < m < b) or sp + 2 > stack.shape[0]:
            continue  # arc shorter than tol: its endpoints already bound it
        # push the far half first so the near half is explored first
        if da <= db:
            first, second = 1, 0
        else:
            first, second = 0, 1
        for half in (first, second):
            if half == 0:
                stack[sp, 0] = a
                stack[sp, 1] = m
                stack[sp, 2] = ax
                stack[sp, 3] = ay
                stack[sp, 4] = x
                stack[sp, 5] = y
            else:
                stack[sp, 0] = m
                stack[sp, 1] = b
                stack[sp, 2] = x
                stack[sp, 3] = y
                stack[sp, 4] = bx
                stack[sp, 5] = by
            sp += 1
    return U, tbest


@njit(cache=True)
def _closest_kernel(g, ta, V, K2, K3, pts, tol, out_t, out_d):
    """Global min over t of |r(t) - p| for each row p of ``pts`` (mm); fills out_t, out_d.

    Why this is the global minimum: the pass is covered by the intervals [ta[i], ta[i+1]];
    the incumbent U is always the distance to an actual curve point, and an interval is
    only discarded when a rigorous lower bound of the distance over it (chord distance
    minus the chord-arc deviation bound) is >= U - tol, or when its minimum is found
    exactly (convex => unique minimum by Newton) or its arc is shorter than tol.  So the
    result is within tol (1e-11 mm) of the true minimum, whatever the point.
    """
    nI = ta.shape[0] - 1
    rx = np.empty(nI + 1)
    ry = np.empty(nI + 1)
    for i in range(nI + 1):
        x, y, dx, dy, ddx, ddy = contour_eval(g, ta[i])
        rx[i] = x
        ry[i] = y
    stack = np.empty((256, 6))
    ra = np.empty(2)
    rb = np.empty(2)
    for k in range(pts.shape[0]):
        px = pts[k, 0]
        py = pts[k, 1]
        U2 = np.inf
        ibest = 0
        for i in range(nI + 1):
            d2 = (rx[i] - px) ** 2 + (ry[i] - py) ** 2
            if d2 < U2:
                U2 = d2
                ibest = i
        U = math.sqrt(U2)
        tbest = ta[ibest]
        # start with the interval beside the best sample (the nearer neighbour's side)
        if ibest == nI:
            i0 = nI - 1
        elif ibest == 0:
            i0 = 0
        else:
            dl = (rx[ibest - 1] - px) ** 2 + (ry[ibest - 1] - py) ** 2
            dr = (rx[ibest + 1] - px) ** 2 + (ry[ibest + 1] - py) ** 2
            i0 = ibest - 1 if dl < dr else ibest
        for j in range(nI + 1):  # the most promising interval first, then all others
            i = i0 if j == 0 else j - 1
            if j > 0 and i == i0:
                continue
            w = ta[i + 1] - ta[i]
            thr = U - tol + w * w * 0.125 * K2[i]  # survive iff chord distance < thr
            if thr <= 0.0 or _seg_dist2(px, py, rx[i], ry[i], rx[i + 1], ry[i + 1]) >= thr * thr:
                continue
            ra[0] = rx[i]
            ra[1] = ry[i]
            rb[0] = rx[i + 1]
            rb[1] = ry[i + 1]
            U, tbest = _refine(g, px, py, ta[i], ta[i + 1], ra, rb, V[i], K2[i], K3[i],
                               U, tbest, tol, stack)
        out_t[k] = tbest
        out_d[k] = U


# ----------------------------------------------------------------------------- factory
KNOWN_CONTOURS = {
    "circle": Circle,
    "astroid": Astroid,
    "lemniscate": Lemniscate,
    "hypocycloid": Hypocycloid,
    "spline": Spline,
}
_PARAMS = {
    "circle": ("radius",),
    "astroid": ("a",),
    "lemniscate": ("a",),
    "hypocycloid": ("r", "n"),
    "spline": ("points", "closed"),
}
_REQUIRED = {"circle": 1, "astroid": 1, "lemniscate": 1, "hypocycloid": 2, "spline": 1}


def make(name: str, **params) -> Contour:
    """Build a contour by family name, e.g. ``make("astroid", a=40.0)`` (mm)."""
    if name not in KNOWN_CONTOURS:
        raise ValueError(f"unknown contour name {name!r}; known names: {sorted(KNOWN_CONTOURS)}")
    allowed = _PARAMS[name]
    extra = sorted(set(params) - set(allowed))
    missing = [f for f in allowed[:_REQUIRED[name]] if f not in params]
    if extra or missing:
        raise ValueError(f"{name}: parameters are {allowed}, got unexpected {extra} / missing {missing}")
    return KNOWN_CONTOURS[name](**params)


def circle(radius: float) -> Circle:
    """Circle of radius ``radius`` mm."""
    return Circle(radius)


def astroid(a: float) -> Astroid:
    """Astroid (a cos^3 t, a sin^3 t), a in mm."""
    return Astroid(a)


def lemniscate(a: float) -> Lemniscate:
    """Lemniscate of Bernoulli of half-width ``a`` mm."""
    return Lemniscate(a)


def hypocycloid(r: float, n: int) -> Hypocycloid:
    """Hypocycloid with rolling radius ``r`` mm and ``n`` >= 3 cusps."""
    return Hypocycloid(r, n)


def spline(points, closed: bool = True) -> Spline:
    """Cubic spline through the (m, 2) ``points`` (mm); see :class:`Spline`."""
    return Spline(points, closed)


def from_packed(row) -> Contour:
    """Rebuild a contour from its packed row (trailing padding ignored).

    ``from_packed(c.packed()).packed()`` equals ``c.packed()`` bit for bit.  The layout
    cannot tell hypocycloid(r, 4) from the astroid: n = 4 rows come back as Astroid(4 r)."""
    g = np.asarray(row, dtype=np.float64).ravel()
    if g.size < G_P0 + 1 or not np.isfinite(g[:G_P0 + 1]).all():
        raise ValueError(f"packed row too short or not finite: {g[:G_P0 + 1].tolist()}")
    kind = g[G_KIND]
    if g[G_PERIOD] != TWO_PI:
        raise ValueError(f"packed row: period must be 2*pi, got {g[G_PERIOD]!r}")
    if kind == KIND_CIRCLE:
        return Circle(g[G_P0])
    if kind == KIND_HYPOCYCLOID:
        if g.size < G_P0 + 2:
            raise ValueError("packed hypocycloid row needs r and n")
        if g[G_P0 + 1] == 4.0 and g[G_P0] * 4.0 / 4.0 == g[G_P0]:
            return Astroid(g[G_P0] * 4.0)
        return Hypocycloid(g[G_P0], g[G_P0 + 1])
    if kind == KIND_LEMNISCATE:
        return Lemniscate(g[G_P0])
    if kind == KIND_SPLINE:
        S = int(g[G_P0]) if g[G_P0] == int(g[G_P0]) else -1
        need = G_P0 + 1 + (S + 1) + 8 * S
        if S < 3 or g.size < need:
            raise ValueError(f"packed spline row: bad segment count {g[G_P0]!r} for length {g.size}")
        return Spline._from_row(g[:need])
    raise ValueError(f"packed row: unknown kind {kind!r}; known kinds 0..3")
