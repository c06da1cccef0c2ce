"""The exact global distance from points to a packed contour: a jitted branch and bound
over parameter intervals with upper bounds of the first three derivatives (closest_kernel)."""
import math

import numpy as np
from numba import njit

from ..kernels.geometry import contour_eval

DIST_TOL = 1e-11  # mm: branch-and-bound stops when it cannot improve by more


@njit(cache=True)
def segment_distance2(px, py, ax, ay, bx, by):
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
    evaluated curve point may lower the incumbent (U, tbest).

    [a, b] lies within one analytic piece, but b may be a break where r' jumps (a toolpath's
    sharp corner) and the curve evaluates the next piece: J'(b) is taken from just inside."""
    x, y, dx, dy, ddx, ddy = contour_eval(g, a)
    fa = (x - px) * dx + (y - py) * dy
    if fa >= 0.0:
        return U, tbest  # minimum at a, already an incumbent candidate
    x, y, dx, dy, ddx, ddy = contour_eval(g, max(a, b - 1e-15 * max(1.0, abs(b))))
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
        if thr <= 0.0 or segment_distance2(px, py, ax, ay, bx, by) >= thr * thr:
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
def closest_kernel(g, ta, V, K2, K3, pts, tol, out_t, out_d):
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
            if thr <= 0.0 or segment_distance2(px, py, rx[i], ry[i], rx[i + 1], ry[i + 1]) >= thr * thr:
                continue
            ra[0] = rx[i]
            ra[1] = ry[i]
            rb[0] = rx[i + 1]
            rb[1] = ry[i + 1]
            U, tbest = _refine(g, px, py, ta[i], ta[i + 1], ra, rb, V[i], K2[i], K3[i],
                               U, tbest, tol, stack)
        out_t[k] = tbest
        out_d[k] = U
