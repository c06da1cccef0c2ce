"""Jitted contour geometry: r(theta), r'(theta), r''(theta) in mm for a packed contour row.

A contour is packed into one float64 row ``g`` so that a batch of stages with
different contours is a plain 2-D array (one row per stage):

    g[0] kind         KIND_CIRCLE, KIND_HYPOCYCLOID, KIND_LEMNISCATE, KIND_SPLINE
    g[1] closed       1.0 for a closed curve (periodic in theta), 0.0 for an open one
    g[2] period       parameter length of one pass, always 2*pi here (rad)
    g[3:]             kind-specific parameters:
        circle        g[3] radius R (mm): (R cos t, R sin t)
        hypocycloid   g[3] rolling radius r (mm), g[4] cusps n:
                      (r((n-1)cos t + cos((n-1)t)), r((n-1)sin t - sin((n-1)t)));
                      n = 4 is the astroid with A = 4 r
        lemniscate    g[3] A (mm): (A cos t, A sin t cos t) / (1 + sin^2 t)
        spline        g[3] number of segments S, g[4:5+S] knots (rad, g[4] = 0,
                      g[4+S] = period), then 8 coefficients per segment:
                      x = c0 + c1 u + c2 u^2 + c3 u^3, y = c4 + ... with u = t - knot_j
        toolpath      g[3] number of pieces P, g[4:5+P] breaks (rad, g[4] = 0, g[4+P] =
                      period), then PIECE_STRIDE numbers per piece: its type, then
                      line      x0, y0, vx, vy: (x0 + vx u, y0 + vy u)
                      arc       cx, cy, R, phi0, w: c + R (cos(phi0 + w u), sin(phi0 + w u))
                      quintic   a0..a5, b0..b5: x = sum a_k u^k, y = sum b_k u^k
                      with u = t - break_j; an open toolpath extrapolates its end pieces;
                      then a flag: 1.0 if the row of the programmed (sharp) path follows,
                      against which the contour error is measured (metric_offset), else 0.0

Nothing here imports gymnasium or allocates; every function is cache=True.
"""
import numpy as np
from numba import njit

from .jit import njit_leaf

KIND_CIRCLE = 0
KIND_HYPOCYCLOID = 1
KIND_LEMNISCATE = 2
KIND_SPLINE = 3
KIND_TOOLPATH = 4

PIECE_LINE = 0
PIECE_ARC = 1
PIECE_QUINTIC = 2
PIECE_STRIDE = 13  # the type and 12 coefficients

G_KIND = 0
G_CLOSED = 1
G_PERIOD = 2
G_P0 = 3  # first kind-specific parameter

TWO_PI = 2.0 * np.pi


@njit_leaf
def wrap_parameter(g, theta):
    """Map theta into [0, period) for a closed curve; leave an open curve's theta alone."""
    if g[G_CLOSED] > 0.5:
        period = g[G_PERIOD]
        theta = theta - period * np.floor(theta / period)
        if theta >= period:  # floor rounding at the top end
            theta -= period
        elif theta < 0.0:  # and just below a multiple of the period
            theta += period
    return theta


@njit_leaf
def _locate(g, theta, stride):
    """(u, c) for a row of a segment count, its breaks, then ``stride`` numbers per segment (a
    spline, a toolpath): theta's offset from the start of its segment j, found by binary search
    for break_j <= theta < break_{j+1}, and where segment j's numbers start. An open curve
    extrapolates its first and last segments beyond the ends."""
    count = int(g[G_P0])
    breaks0 = G_P0 + 1
    t = wrap_parameter(g, theta)
    lo = 0
    hi = count - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if g[breaks0 + mid] <= t:
            lo = mid
        else:
            hi = mid - 1
    return t - g[breaks0 + lo], breaks0 + count + 1 + stride * lo


@njit_leaf
def _spline_eval(g, theta):
    u, c = _locate(g, theta, 8)
    x = g[c] + u * (g[c + 1] + u * (g[c + 2] + u * g[c + 3]))
    dx = g[c + 1] + u * (2.0 * g[c + 2] + 3.0 * u * g[c + 3])
    ddx = 2.0 * g[c + 2] + 6.0 * u * g[c + 3]
    y = g[c + 4] + u * (g[c + 5] + u * (g[c + 6] + u * g[c + 7]))
    dy = g[c + 5] + u * (2.0 * g[c + 6] + 3.0 * u * g[c + 7])
    ddy = 2.0 * g[c + 6] + 6.0 * u * g[c + 7]
    return x, y, dx, dy, ddx, ddy


@njit_leaf
def _toolpath_eval(g, theta):
    u, c = _locate(g, theta, PIECE_STRIDE)
    kind = int(g[c])
    if kind == PIECE_LINE:
        vx = g[c + 3]
        vy = g[c + 4]
        return g[c + 1] + vx * u, g[c + 2] + vy * u, vx, vy, 0.0, 0.0
    elif kind == PIECE_ARC:
        R = g[c + 3]
        w = g[c + 5]
        phi = g[c + 4] + w * u
        co = np.cos(phi)
        si = np.sin(phi)
        return (g[c + 1] + R * co, g[c + 2] + R * si, -R * w * si, R * w * co,
                -R * w * w * co, -R * w * w * si)
    a = c + 1
    b = c + 7
    x = g[a] + u * (g[a + 1] + u * (g[a + 2] + u * (g[a + 3] + u * (g[a + 4] + u * g[a + 5]))))
    y = g[b] + u * (g[b + 1] + u * (g[b + 2] + u * (g[b + 3] + u * (g[b + 4] + u * g[b + 5]))))
    dx = g[a + 1] + u * (2.0 * g[a + 2] + u * (3.0 * g[a + 3] + u * (4.0 * g[a + 4] + u * 5.0 * g[a + 5])))
    dy = g[b + 1] + u * (2.0 * g[b + 2] + u * (3.0 * g[b + 3] + u * (4.0 * g[b + 4] + u * 5.0 * g[b + 5])))
    ddx = 2.0 * g[a + 2] + u * (6.0 * g[a + 3] + u * (12.0 * g[a + 4] + u * 20.0 * g[a + 5]))
    ddy = 2.0 * g[b + 2] + u * (6.0 * g[b + 3] + u * (12.0 * g[b + 4] + u * 20.0 * g[b + 5]))
    return x, y, dx, dy, ddx, ddy


@njit_leaf
def metric_offset(g):
    """Where in ``g`` the row of the path that the contour error is measured against starts: a
    blended toolpath carries its programmed path after its pieces; 0 (``g`` itself) otherwise."""
    if int(g[G_KIND]) != KIND_TOOLPATH:
        return 0
    npiece = int(g[G_P0])
    flag = G_P0 + 1 + npiece + 1 + PIECE_STRIDE * npiece
    if flag < g.shape[0] and g[flag] == 1.0:
        return flag + 1
    return 0


@njit_leaf
def contour_eval(g, theta):
    """Return (x, y, x', y', x'', y'') of the packed contour ``g`` at ``theta`` (mm, mm/rad, mm/rad^2).

    The circle is evaluated here and every other kind in _contour_eval_other: kept this small,
    the function is inlined where it is called (the Newton iterations, the loop's reference),
    which a circle's sample spends most of its time in; the arithmetic is the same either way."""
    if int(g[G_KIND]) == KIND_CIRCLE:
        R = g[G_P0]
        c = np.cos(theta)
        s = np.sin(theta)
        return R * c, R * s, -R * s, R * c, -R * c, -R * s
    return _contour_eval_other(g, theta)


@njit_leaf
def _contour_eval_other(g, theta):
    """contour_eval of every kind but the circle."""
    kind = int(g[G_KIND])
    if kind == KIND_HYPOCYCLOID:
        r = g[G_P0]
        m = g[G_P0 + 1] - 1.0
        c1 = np.cos(theta)
        s1 = np.sin(theta)
        cm = np.cos(m * theta)
        sm = np.sin(m * theta)
        x = r * (m * c1 + cm)
        y = r * (m * s1 - sm)
        dx = -r * m * (s1 + sm)
        dy = r * m * (c1 - cm)
        ddx = -r * m * (c1 + m * cm)
        ddy = r * m * (-s1 + m * sm)
        return x, y, dx, dy, ddx, ddy
    elif kind == KIND_LEMNISCATE:
        A = g[G_P0]
        s = np.sin(theta)
        c = np.cos(theta)
        den = 1.0 + s * s
        dden = 2.0 * s * c
        ddden = 2.0 * (c * c - s * s)
        # x = A c / den, y = A (s c) / den; quotient rule twice
        nx, dnx, ddnx = c, -s, -c
        s2 = 2.0 * s * c
        c2 = c * c - s * s
        ny, dny, ddny = 0.5 * s2, c2, -2.0 * s2
        inv = 1.0 / den
        fx = nx * inv
        fy = ny * inv
        dfx = (dnx - fx * dden) * inv
        dfy = (dny - fy * dden) * inv
        ddfx = (ddnx - 2.0 * dfx * dden - fx * ddden) * inv
        ddfy = (ddny - 2.0 * dfy * dden - fy * ddden) * inv
        return A * fx, A * fy, A * dfx, A * dfy, A * ddfx, A * ddfy
    elif kind == KIND_SPLINE:
        return _spline_eval(g, theta)
    return _toolpath_eval(g, theta)


@njit(cache=True)
def contour_eval_many(g, thetas, out):
    """Fill out[i, :6] with contour_eval(g, thetas[i]); a vectorised helper for Python callers."""
    for i in range(thetas.shape[0]):
        x, y, dx, dy, ddx, ddy = contour_eval(g, thetas[i])
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = dx
        out[i, 3] = dy
        out[i, 4] = ddx
        out[i, 5] = ddy
