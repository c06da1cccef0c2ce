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
    polyline(points, blend_tolerance=0.01)
                                straight lines through (m, 2) points, corners blended
    toolpath(pieces, blend_tolerance=0.01)
                                lines and arcs (pieces.py), corners blended (blend.py)

G-code: ``from_gcode(source, pass_index=0, blend_tolerance=0.01)`` gives one cutting pass
of a program as a toolpath, ``gcode_passes(source)`` all of them. The program is ``path=`` a
file or ``text=`` its text (``from_gcode_file``, ``from_gcode_text``), or the positional
``source``, a path or the text by the rule of ``gcode.program_source``.

A closed spline may not repeat its first point at the end; an exact duplicate closing
point is accepted and dropped.

``distance(points)`` / ``closest(points)`` return the exact (global) shortest distance
to the whole curve; see :func:`_closest_kernel` for the branch-and-bound that
guarantees it.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..kernels.geometry import G_KIND, G_P0, G_PERIOD, KIND_CIRCLE, KIND_HYPOCYCLOID, KIND_LEMNISCATE, KIND_SPLINE, TWO_PI
from .base import Contour
from .curves import Astroid, Circle, Hypocycloid, Lemniscate
from .toolpath import Toolpath, polyline
from .programs import from_gcode, from_gcode_file, from_gcode_text, gcode_passes
from .spline import Spline

__all__ = [
    "Contour", "Circle", "Astroid", "Lemniscate", "Hypocycloid", "Spline", "Toolpath",
    "make", "from_packed", "circle", "astroid", "lemniscate", "hypocycloid", "spline", "polyline", "toolpath",
    "from_gcode", "from_gcode_file", "from_gcode_text", "gcode_passes", "KNOWN_CONTOURS",
]


KNOWN_CONTOURS = {
    "circle": Circle,
    "astroid": Astroid,
    "lemniscate": Lemniscate,
    "hypocycloid": Hypocycloid,
    "spline": Spline,
    "polyline": polyline,
    "toolpath": Toolpath,
}
_PARAMS = {
    "circle": ("radius",),
    "astroid": ("a",),
    "lemniscate": ("a",),
    "hypocycloid": ("r", "n"),
    "spline": ("points", "closed"),
    "polyline": ("points", "blend_tolerance"),
    "toolpath": ("pieces", "blend_tolerance"),
}
_REQUIRED = {"circle": 1, "astroid": 1, "lemniscate": 1, "hypocycloid": 2, "spline": 1, "polyline": 1, "toolpath": 1}


def make(name: str, **params: Any) -> Contour:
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


def spline(points: ArrayLike, closed: bool = True) -> Spline:
    """Cubic spline through the (m, 2) ``points`` (mm); see :class:`Spline`."""
    return Spline(points, closed)


def toolpath(pieces: Sequence[dict], blend_tolerance: float = 0.01) -> Toolpath:
    """Lines and arcs (piece dicts, mm; see contours.pieces), corners blended within
    ``blend_tolerance`` mm (0: sharp)."""
    return Toolpath(pieces, blend_tolerance)


def from_packed(row: ArrayLike) -> Contour:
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
