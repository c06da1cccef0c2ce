"""The contour base class: a packed kernel row evaluated by the jitted geometry, its arc
length, and the exact global distance (distance.py) over bounds each family supplies."""
from __future__ import annotations

import math
from functools import cached_property
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..kernels.geometry import TWO_PI, contour_eval_many
from .distance import DIST_TOL, closest_kernel

_COARSE_INTERVALS = 256  # first-level parameter intervals per pass (efficiency only)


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

    def point(self, theta: ArrayLike) -> np.ndarray:
        """r(theta) in mm: scalar -> (2,), shape (k,) -> (k, 2)."""
        return self._eval(theta)[..., 0:2]

    def derivative(self, theta: ArrayLike) -> np.ndarray:
        """r'(theta) in mm/rad, shaped like :meth:`point`."""
        return self._eval(theta)[..., 2:4]

    def second_derivative(self, theta: ArrayLike) -> np.ndarray:
        """r''(theta) in mm/rad^2, shaped like :meth:`point`."""
        return self._eval(theta)[..., 4:6]

    def curvature(self, theta: ArrayLike) -> float | np.ndarray:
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
    def closest(self, points: ArrayLike) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
        """(theta, distance) of the globally nearest curve point to each point (rad, mm).

        ``points``: (n, 2) or (2,) mm.  theta lies in [0, 2*pi) for a closed curve and in
        [0, 2*pi] for an open one (whose end points count)."""
        p, single = _as_points(points)
        t, d = self._closest(p)
        return (t[0], d[0]) if single else (t, d)

    def distance(self, points: ArrayLike) -> float | np.ndarray:
        """Exact shortest distance (mm) from each (n, 2) point to the whole curve."""
        return self.closest(points)[1]

    def _closest(self, p):
        ta, V, K2, K3 = self._search_grid
        t = np.empty(len(p))
        d = np.empty(len(p))
        closest_kernel(self._row, ta, V, K2, K3, p, DIST_TOL, t, d)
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
