"""The analytic families: circle, hypocycloid (and the astroid), lemniscate (mm, rad)."""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..kernels.geometry import KIND_CIRCLE, KIND_HYPOCYCLOID, KIND_LEMNISCATE, TWO_PI
from .base import Contour


def _positive(family, field, value):
    """Return ``value`` as float if it is a finite real number > 0 (mm), else ValueError."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if ok:
        value = float(value)
        ok = math.isfinite(value) and value > 0.0
    if not ok:
        raise ValueError(f"{family}: {field} must be a finite number > 0 (mm), got {value!r}")
    return value


#: the most cusps a hypocycloid may have: its distance search and bounding leaves grow with n
MAX_CUSPS = 1000


def _cusps(value):
    """Return ``value`` as int if it is an integer >= 3 (integral floats accepted)."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if ok:
        try:
            ok = float(value) == int(value) and 3 <= int(value) <= MAX_CUSPS
        except (OverflowError, ValueError):
            ok = False
    if not ok:
        raise ValueError(f"hypocycloid: n must be an integer in [3, {MAX_CUSPS}] (number of cusps), got {value!r}")
    return int(value)


@dataclass(frozen=True)
class Circle(Contour):
    """Circle of radius ``radius`` (mm) about the origin, counter-clockwise from (R, 0)."""

    radius: float
    name: ClassVar[str] = "circle"

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive("circle", "radius", self.radius))
        object.__setattr__(self, "_row", np.array([KIND_CIRCLE, 1.0, TWO_PI, self.radius]))

    @property
    def params(self) -> dict:
        return {"radius": self.radius}

    def max_speed_per_rad(self) -> float:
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
    def params(self) -> dict:
        return {"r": self.r, "n": self.n}

    def _breaks(self):
        return np.linspace(0.0, TWO_PI, self.n + 1)  # cusps: |r'| = 2 r (n-1) |sin(n t/2)|

    def max_speed_per_rad(self) -> float:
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
    def params(self) -> dict:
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
    def params(self) -> dict:
        return {"a": self.a}

    def max_speed_per_rad(self) -> float:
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
