"""Plain-Python twin of the jitted closed loop, written from docs/kernel.md alone.

``advance_twin(n, G, GL, F, P, C, S, A, rng, L, log_every)`` has the semantics of the
spec's ``advance_serial``: it advances every stage of the batch by ``n`` samples in
place (S, A, rng, L). It is a per-sample loop over Python floats and ``math``
functions, meant as an independent check of the jitted kernel, not for speed.

Nothing here imports the jitted modules (loop, plant, estimators, controllers,
geometry): the contour evaluation, the noise generator, the plant step (drive lag,
ripples, stick-slip motor, structural mode) and the estimators are re-derived from
the spec and the packed-row layout. Arithmetic follows the spec's order and grouping
(left to right where it writes a plain sum or product), so that most quantities agree
with the kernel bit for bit. The ``math`` functions are wrapped to return inf/nan
where IEEE arithmetic (and the jitted code) does instead of raising. Comments cite the
spec's sections ("step 4" = "One sample", item 4). Units: mm, s, V, rad.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, MutableSequence, Sequence, Tuple

from . import layout as K

if TYPE_CHECKING:  # for the hints only: the twin itself runs on Python floats and lists
    import numpy as np

TAU_S = K.TAU_S
NBUF = K.MAX_DELAY + 1
CEE_SLOT = 4  # columns per slot of the CEE buffer: eps_raw (2), epsd (2) (step 9)
MASK64 = (1 << 64) - 1
TWO_PI = 2.0 * math.pi

# packed contour row (geometry.py docstring)
G_KIND, G_CLOSED, G_PERIOD, G_P0 = 0, 1, 2, 3
KIND_CIRCLE, KIND_HYPOCYCLOID, KIND_LEMNISCATE, KIND_SPLINE, KIND_TOOLPATH = 0, 1, 2, 3, 4
PIECE_LINE, PIECE_ARC, PIECE_STRIDE = 0, 1, 13


# --------------------------------------------------------------------------- helpers
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


def _quantize(x, lsb):
    """q(x, lsb) = floor(x/lsb + 0.5)*lsb for lsb > 0, identity for lsb == 0 (the DAC, step 4)."""
    if lsb > 0.0:
        v = x / lsb + 0.5
        if not math.isfinite(v):  # math.floor refuses inf/nan; q of a non-finite is itself
            return v * lsb
        return float(math.floor(v)) * lsb
    return x


def _encoder(x, lsb):
    """enc(x, lsb) = floor(x/lsb)*lsb for lsb > 0 (an incremental counter truncates), identity
    for lsb == 0 (step 2)."""
    if lsb > 0.0:
        v = x / lsb
        if not math.isfinite(v):
            return v * lsb
        return float(math.floor(v)) * lsb
    return x


def _div(a, b):
    """a / b with IEEE semantics (inf or nan for b == 0) instead of ZeroDivisionError."""
    try:
        return a / b
    except ZeroDivisionError:
        if a != a or a == 0.0:
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _sin(x):
    return math.sin(x) if math.isfinite(x) else math.nan


def _cos(x):
    return math.cos(x) if math.isfinite(x) else math.nan


def _exp(x):
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _log(x):
    if x > 0.0:
        return math.log(x)
    if x == 0.0:
        return -math.inf
    return math.nan


def _sqrt(x):
    return math.sqrt(x) if x >= 0.0 else math.nan


# --------------------------------------------------------------------------- geometry
def _wrap(g, th):
    if g[G_CLOSED] > 0.5:
        period = g[G_PERIOD]
        q = th / period
        if not math.isfinite(q):
            return math.nan
        th = th - period * math.floor(q)
        if th >= period:
            th -= period
        elif th < 0.0:
            th += period
    return th


def contour_eval(g: Sequence[float], theta: float) -> Tuple[float, float, float, float, float, float]:
    """(x, y, x', y', x'', y'') of packed row ``g`` at ``theta``; derivatives derived by hand."""
    kind = int(g[G_KIND])
    if kind == KIND_CIRCLE:
        # (R cos t, R sin t)
        R = g[G_P0]
        c, s = _cos(theta), _sin(theta)
        return R * c, R * s, -R * s, R * c, -R * c, -R * s
    if kind == KIND_HYPOCYCLOID:
        # (r((n-1)cos t + cos((n-1)t)), r((n-1)sin t - sin((n-1)t))), m = n - 1
        r = g[G_P0]
        m = g[G_P0 + 1] - 1.0
        c, s = _cos(theta), _sin(theta)
        cm, sm = _cos(m * theta), _sin(m * theta)
        x = r * (m * c + cm)
        y = r * (m * s - sm)
        # r m factored out. Near a cusp y' = r m (cos t - cos m t) cancels (relative error
        # ~1e-7 at t ~ 1e-5) and the Newton CEE, whose Hessian sits on its floor there,
        # amplifies any rounding difference, so the twin must round like geometry.py; the
        # expanded form r (m cos t - m cos m t) is equally valid maths but rounds differently.
        rm = r * m
        dx = -rm * (s + sm)
        dy = rm * (c - cm)
        ddx = -rm * (c + m * cm)
        ddy = rm * (-s + m * sm)
        return x, y, dx, dy, ddx, ddy
    if kind == KIND_LEMNISCATE:
        # (A cos t, A sin t cos t) / D, D = 1 + sin^2 t; with cos^2 = 1 - sin^2:
        # x' = -A s (3 - s^2)/D^2,           y' = A (1 - 3 s^2)/D^2
        # x'' = -A c (3 - 12 s^2 + s^4)/D^3, y'' = -2 A s c (5 - 3 s^2)/D^3
        Aa = g[G_P0]
        c, s = _cos(theta), _sin(theta)
        s2 = s * s
        D = 1.0 + s2
        D2 = D * D
        D3 = D2 * D
        x = Aa * c / D
        y = Aa * s * c / D
        dx = -Aa * s * (3.0 - s2) / D2
        dy = Aa * (1.0 - 3.0 * s2) / D2
        ddx = -Aa * c * (3.0 - 12.0 * s2 + s2 * s2) / D3
        ddy = -2.0 * Aa * s * c * (5.0 - 3.0 * s2) / D3
        return x, y, dx, dy, ddx, ddy
    if kind == KIND_TOOLPATH:
        return _toolpath_eval(g, theta)
    # spline: g[3] = S segments, knots g[4 : 5+S], then 8 coefficients per segment
    nseg = int(g[G_P0])
    k0 = G_P0 + 1
    c0 = k0 + nseg + 1
    t = _wrap(g, theta)  # periodic: map into [0, period)
    # segment j with knot_j <= t < knot_{j+1}; the end segments extrapolate
    j = 0
    while j < nseg - 1 and g[k0 + j + 1] <= t:
        j += 1
    u = t - g[k0 + j]
    a = c0 + 8 * j
    x = g[a] + u * (g[a + 1] + u * (g[a + 2] + u * g[a + 3]))
    dx = g[a + 1] + u * (2.0 * g[a + 2] + 3.0 * u * g[a + 3])
    ddx = 2.0 * g[a + 2] + 6.0 * u * g[a + 3]
    y = g[a + 4] + u * (g[a + 5] + u * (g[a + 6] + u * g[a + 7]))
    dy = g[a + 5] + u * (2.0 * g[a + 6] + 3.0 * u * g[a + 7])
    ddy = 2.0 * g[a + 6] + 6.0 * u * g[a + 7]
    return x, y, dx, dy, ddx, ddy


def _toolpath_eval(g, theta):
    """A toolpath: P pieces, breaks g[4 : 5+P], then 13 numbers per piece (its type first);
    lines (x0 + vx u, y0 + vy u), arcs c + R (cos, sin)(phi0 + w u), quintics sum c_k u^k."""
    npiece = int(g[G_P0])
    b0 = G_P0 + 1
    c0 = b0 + npiece + 1
    t = _wrap(g, theta)
    j = 0
    while j < npiece - 1 and g[b0 + j + 1] <= t:
        j += 1
    u = t - g[b0 + j]
    c = c0 + PIECE_STRIDE * j
    kind = int(g[c])
    q = [g[c + 1 + i] for i in range(12)]
    if kind == PIECE_LINE:
        return q[0] + q[2] * u, q[1] + q[3] * u, q[2], q[3], 0.0, 0.0
    if kind == PIECE_ARC:
        R, w = q[2], q[4]
        co, si = _cos(q[3] + w * u), _sin(q[3] + w * u)
        return q[0] + R * co, q[1] + R * si, -R * w * si, R * w * co, -R * w * w * co, -R * w * w * si
    out = []
    for a in (q[:6], q[6:]):  # Horner, as geometry.py rounds
        out.append((a[0] + u * (a[1] + u * (a[2] + u * (a[3] + u * (a[4] + u * a[5])))),
                    a[1] + u * (2.0 * a[2] + u * (3.0 * a[3] + u * (4.0 * a[4] + u * 5.0 * a[5]))),
                    2.0 * a[2] + u * (6.0 * a[3] + u * (12.0 * a[4] + u * 20.0 * a[5]))))
    (x, dx, ddx), (y, dy, ddy) = out
    return x, y, dx, dy, ddx, ddy


def _profile(F, t):
    """A planned feed profile's theta, theta_dot, theta_ddot (docs/kernel.md, step 1)."""
    n = int(F[K.F_NSEG])
    j = 0
    while j < n - 1 and F[K.F_SEG0 + K.SEG_FIELDS * (j + 1)] <= t:
        j += 1
    t0, s0, v0, a0, jerk = (F[K.F_SEG0 + K.SEG_FIELDS * j + i] for i in range(5))
    tau = 0.0 if j == n - 1 else max(t - t0, 0.0)
    k = F[K.F_PER_RAD]
    sigma = s0 + tau * (v0 + tau * (0.5 * a0 + tau * jerk / 6.0))
    return F[K.F_THETA0] + k * sigma, k * (v0 + tau * (a0 + 0.5 * tau * jerk)), k * (a0 + tau * jerk)


# --------------------------------------------------------------------------- ripple
def ripple_wave(p: float, cpm: float) -> float:
    """sin(2 pi p cpm) by the spec's quarter-wave reduction and degree-13 polynomial."""
    x = p * cpm
    if not math.isfinite(x):
        return math.nan
    x = x - math.floor(x + 0.5)
    if x > 0.25:
        x = 0.5 - x
    elif x < -0.25:
        x = -0.5 - x
    z = 2.0 * math.pi * x
    z2 = z * z
    return z * (1.0 + z2 * (-1.0 / 6.0 + z2 * (1.0 / 120.0 + z2 * (-1.0 / 5040.0 + z2 * (
        1.0 / 362880.0 + z2 * (-1.0 / 39916800.0 + z2 * (1.0 / 6227020800.0)))))))


# --------------------------------------------------------------------------- noise
def splitmix64(s: int) -> Tuple[int, int]:
    """One splitmix64 step on the Python-int state ``s``: returns (new state, output)."""
    s = (s + 0x9E3779B97F4A7C15) & MASK64
    z = s
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return s, z ^ (z >> 31)


def normal_pair(s: int) -> Tuple[int, float, float]:
    """Box-Muller pair from two draws (spec "Noise generator"): returns (state, z0, z1)."""
    s, a = splitmix64(s)
    u1 = float((a >> 11) + 1) * 2.0 ** -53
    s, b = splitmix64(s)
    u2 = float(b >> 11) * 2.0 ** -53
    r = _sqrt(-2.0 * _log(u1))
    return s, r * _cos(TWO_PI * u2), r * _sin(TWO_PI * u2)


# --------------------------------------------------------------------------- plant
def _free(p, v, vss, dt, decay, tau):
    # free(p, v, vss, dt, decay)
    return p + vss * dt + tau * (v - vss) * (1.0 - decay), vss + (v - vss) * decay


def _rest(p, u, dt, decay, k, tau, f_pos, f_neg, stick):
    # rest(p, u, dt, decay): break away past the stiction level (friction level times
    # 1 + stick) and then slide against the friction level; else stay stuck
    if u > f_pos * (1.0 + stick):
        return _free(p, 0.0, k * (u - f_pos), dt, decay, tau)
    if u < -f_neg * (1.0 + stick):
        return _free(p, 0.0, k * (u + f_neg), dt, decay, tau)
    return p, 0.0


def zoh(p: float, v: float, u: float, k: float, tau: float, f_pos: float, f_neg: float, stick: float, dt: float,
        decay: float) -> Tuple[float, float]:
    """Zero-order-hold step of one axis with stick-slip friction (spec "Zero-order-hold step")."""
    if v == 0.0:
        return _rest(p, u, dt, decay, k, tau, f_pos, f_neg, stick)
    if v > 0.0:
        vss = k * (u - f_pos)
        if vss >= 0.0:
            return _free(p, v, vss, dt, decay, tau)
    else:
        vss = k * (u + f_neg)
        if vss <= 0.0:
            return _free(p, v, vss, dt, decay, tau)
    # the velocity heads for zero
    t_stop = tau * _log((v - vss) / (-vss))
    if t_stop >= dt:
        return _free(p, v, vss, dt, decay, tau)
    p_stop = p + vss * t_stop + tau * (v - vss) * (1.0 - (-vss) / (v - vss))
    return _rest(p_stop, u, dt - t_stop, _exp(-(dt - t_stop) / tau), k, tau, f_pos, f_neg, stick)


# --------------------------------------------------------------------------- CEEs
def static_cee(kind: int, geo: Sequence[float], px: float, py: float) -> Tuple[float, float]:
    """Tangent / Koren / osculating CEE vector from the reference point's geometry."""
    x, y, dx, dy, ddx, ddy = geo
    sp2 = dx * dx + dy * dy
    if sp2 > 1e-24:
        sq = _sqrt(sp2)
        tx, ty = dx / sq, dy / sq
        kap = (dx * ddy - dy * ddx) / (sp2 * sq)
    else:
        na = _sqrt(ddx * ddx + ddy * ddy)
        if na == 0.0:
            tx, ty = 1.0, 0.0
        else:
            tx, ty = ddx / na, ddy / na
        kap = 0.0
    kap = _clip(kap, -1e9, 1e9)
    nx, ny = -ty, tx
    ex, ey = px - x, py - y
    e_t = ex * tx + ey * ty
    e_n = ex * nx + ey * ny
    if kind == K.CEE_TANGENT or (kind == K.CEE_OSCULATING and kap == 0.0):
        return -e_n * nx, -e_n * ny
    if kind == K.CEE_KOREN:
        f = e_n - 0.5 * kap * (e_t * e_t)
        return -f * nx, -f * ny
    # osculating circle: centre c = r + n/kappa
    cx, cy = x + nx / kap, y + ny / kap
    ox, oy = px - cx, py - cy
    d = _sqrt(ox * ox + oy * oy)
    if d == 0.0:
        return x - px, y - py
    ik = 1.0 / abs(kap)
    return cx + ox * ik / d - px, cy + oy * ik / d - py


def newton_window(W: float, geo_ref: Sequence[float]) -> float:
    """The Newton window in parameter units for this sample (step 3): the ``win`` with
    s1*win + s2*win^2/2 = W, s1 = |r'(theta)|, s2 = |r''(theta)|, W in mm of arc length."""
    if W > 0.0:
        dx, dy, ddx, ddy = geo_ref[2], geo_ref[3], geo_ref[4], geo_ref[5]
        s1 = _sqrt(dx * dx + dy * dy)
        s2 = _sqrt(ddx * ddx + ddy * ddy)
        den = s1 + _sqrt(s1 * s1 + 2.0 * s2 * W)
        if den > 0.0:
            return 2.0 * W / den
        return math.inf  # den == 0 (a nan den, from a non-finite reference, lands here too)
    return 0.0  # W == 0: no window (W < 0 is not in the spec; config forbids it)


def circle_turn(cs: Tuple[float, float], th: float, th_new: float) -> Tuple[float, float]:
    """(cos, sin) of th_new from cs = (cos, sin) of th (spec "CEE", Newton on a circle): turned by
    d = th_new - th, cos d = 1 - d^2 (1/2 - d^2 / 24) and sin d = d (1 - d^2 (1/6 - d^2 / 120)) when
    |d| < 1e-3 (the series' first omitted terms are under 1.4e-21 there), evaluated afresh otherwise."""
    d = th_new - th
    if abs(d) < 1e-3:
        d2 = d * d
        cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0))
        sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0)))
        c, s = cs
        return c * cd - s * sd, s * cd + c * sd
    return _cos(th_new), _sin(th_new)


def newton_cee(g: Sequence[float], C: Sequence[float], px: float, py: float, theta: float, theta_dot: float,
               geo_ref: Sequence[float], th_state: float, filt_state: float,
               win: float) -> Tuple[float, float, float, float, bool]:
    """Newton CEE (spec "CEE", Newton): returns (th, filt, eps_x, eps_y, switched)."""
    N = int(C[K.C_N])
    full = C[K.C_HESS] > 0.5
    beta = C[K.C_BETA]
    hf = C[K.C_HFLOOR]
    smax = C[K.C_STEP_MAX]
    is_open = g[G_CLOSED] < 0.5
    period = g[G_PERIOD]

    def clamp(th):
        if win > 0.0:  # win from step 3
            th = min(max(th, theta - win), theta + win)
        if is_open:
            th = min(max(th, 0.0), period)
        return th

    circle = int(g[G_KIND]) == KIND_CIRCLE
    R = g[G_P0]

    def evaluate(cs):  # a circle's iterate from its (cos, sin), the other kinds' from th
        c, s = cs
        return R * c, R * s, -R * s, R * c, -R * c, -R * s

    def iterate(th0):
        th = clamp(th0)
        cs = (_cos(th), _sin(th)) if circle else None  # spec: a circle's iterates turn (cos, sin)
        best = (math.inf, th, 0.0, 0.0)  # (J, th, ex, ey) of the nearest iterate so far
        th_back = math.nan
        for _ in range(N):
            x, y, dx, dy, ddx, ddy = evaluate(cs) if circle else contour_eval(g, th)
            ex, ey = x - px, y - py  # e = r(th) - p
            if ex * ex + ey * ey < best[0]:
                best = (ex * ex + ey * ey, th, ex, ey)
            grad = ex * dx + ey * dy
            h = dx * dx + dy * dy
            if full:
                h = h + (ex * ddx + ey * ddy)
            h = max(h, hf)
            step = _clip(beta * grad / h, -smax, smax)
            th_new = clamp(th - step)
            if th_new == th or th_new == th_back:  # a float64 fixed point or 2-cycle
                break
            if circle:
                cs = circle_turn(cs, th, th_new)
            th_back = th
            th = th_new
        x, y = (evaluate(cs) if circle else contour_eval(g, th))[:2]
        ex, ey = x - px, y - py
        if ex * ex + ey * ey <= best[0] * (1.0 + 1e-6):  # spec: the last stands unless clearly worse
            return th, ex, ey
        return best[1], best[2], best[3]

    th_warm = th_state + C[K.C_WARM_ADVANCE] * theta_dot * TAU_S  # 1: the reference's advance; 0: Remark 3
    th, ex, ey = iterate(th_warm)
    switched = False
    if C[K.C_DUAL] > 0.5:
        rx, ry = geo_ref[0] - px, geo_ref[1] - py
        e2 = ex * ex + ey * ey
        if rx * rx + ry * ry < e2:
            th2, ex2, ey2 = iterate(theta)
            if ex2 * ex2 + ey2 * ey2 < e2:  # keep the second start: a switch of branch
                th, ex, ey = th2, ex2, ey2
                switched = True
    if C[K.C_FILT_W] > 0.0:
        alpha = 1.0 - _exp(-C[K.C_FILT_W] * TAU_S)
        filt = filt_state + alpha * ((th - th_warm) - filt_state)
        th = clamp(th_warm + filt)
        x, y = contour_eval(g, th)[:2]
        ex, ey = x - px, y - py
    else:
        filt = 0.0
    return th, filt, ex, ey, switched


def cee(kind: int, g: Sequence[float], C: Sequence[float], px: float, py: float, theta: float, theta_dot: float,
        geo_ref: Sequence[float], th_state: float, filt_state: float,
        win: float) -> Tuple[float, float, float, float, bool]:
    """Dispatch on the CEE kind: returns (th, filt, eps_x, eps_y, switched); only the Newton
    kind can switch."""
    if kind == K.CEE_NEWTON:
        return newton_cee(g, C, px, py, theta, theta_dot, geo_ref, th_state, filt_state, win)
    if kind == K.CEE_NONE:
        return theta, 0.0, 0.0, 0.0, False
    ex, ey = static_cee(kind, geo_ref, px, py)
    return theta, 0.0, ex, ey, False


# --------------------------------------------------------------------------- exact error
def _foot(g, px, py, th):
    """Local refinement of the foot point from ``th`` (spec "Exact contour error")."""
    is_open = g[G_CLOSED] < 0.5
    period = g[G_PERIOD]
    x, y, dx, dy, ddx, ddy = contour_eval(g, th)
    ex, ey = x - px, y - py
    J = ex * ex + ey * ey
    for _ in range(100):
        grad = ex * dx + ey * dy
        sp2 = dx * dx + dy * dy
        h = sp2 + (ex * ddx + ey * ddy)
        if h <= 1e-3 * sp2:
            h = sp2
        if h <= 1e-300:
            h = 1e-300
        step = _clip(grad / h, -0.05, 0.05)
        accepted = False
        for _try in range(20):
            th_new = th - step
            if is_open:
                th_new = min(max(th_new, 0.0), period)
            geo = contour_eval(g, th_new)
            nex, ney = geo[0] - px, geo[1] - py
            J_new = nex * nex + ney * ney
            if J_new <= J:
                accepted = True
                break
            step /= 2.0
        if not accepted:
            break
        moved = abs(th_new - th)
        th = th_new
        x, y, dx, dy, ddx, ddy = geo
        ex, ey, J = nex, ney, J_new
        if moved < 1e-12 * (1.0 + abs(th)):
            break
    return th, _sqrt(J)


def exact(g: Sequence[float], leaves: Sequence[float], px: float, py: float, th_prev: float, theta: float,
          th_hint: float) -> Tuple[float, float]:
    """(distance, parameter) of the exact contour error."""
    if int(g[G_KIND]) == KIND_CIRCLE:
        return abs(_sqrt(px * px + py * py) - g[G_P0]), theta
    best_th, best_d = _foot(g, px, py, th_prev)
    for th0 in (theta, th_hint):
        th, d = _foot(g, px, py, th0)
        if d < best_d:  # ties keep the earlier
            best_th, best_d = th, d
    # spec: every leaf whose bounding circle reaches closer than best_d, except the one holding the foot
    home = _wrap(g, best_th)
    geo = contour_eval(g, best_th)
    if geo[2] * geo[2] + geo[3] * geo[3] < 1e-24:
        home = -1.0  # spec: a foot on a cusp does not exempt its leaf
    for i in range(int(leaves[0])):
        ta, tb, cx, cy, rad = leaves[1 + 5 * i:6 + 5 * i]
        if ta <= home <= tb:
            continue
        if (px - cx) ** 2 + (py - cy) ** 2 >= (best_d + rad) ** 2:
            continue
        th, d = _foot(g, px, py, 0.5 * (ta + tb))
        if d < best_d:
            best_th, best_d = th, d
            home = _wrap(g, best_th)
    return best_d, best_th


def _home(g, th):
    geo = contour_eval(g, th)
    if geo[2] * geo[2] + geo[3] * geo[3] < 1e-24:
        return -1.0
    return _wrap(g, th)


def exact_pair(g: Sequence[float], leaves: Sequence[float], p: Sequence[float], q: Sequence[float], th_prev: float,
               theta: float, th_hint: float) -> Tuple[float, float, float, float]:
    """(d_p, th_p, d_q, th_q): spec "exact_pair", the true position q riding along p's search."""
    px, py = p
    qx, qy = q
    if int(g[G_KIND]) == KIND_CIRCLE:
        return (abs(_sqrt(px * px + py * py) - g[G_P0]), theta, abs(_sqrt(qx * qx + qy * qy) - g[G_P0]), theta)
    best_th, best_d = _foot(g, px, py, th_prev)
    for th0 in (theta, th_hint):
        th, d = _foot(g, px, py, th0)
        if d < best_d:
            best_th, best_d = th, d
    q_th, q_d = _foot(g, qx, qy, best_th)
    gap = _sqrt((qx - px) * (qx - px) + (qy - py) * (qy - py))
    home = _home(g, best_th)
    home_q = _home(g, q_th)
    for i in range(int(leaves[0])):
        ta, tb, cx, cy, rad = leaves[1 + 5 * i:6 + 5 * i]
        refined = None
        if not ta <= home <= tb and not (px - cx) ** 2 + (py - cy) ** 2 >= (best_d + rad) ** 2:
            t4, d4 = _foot(g, px, py, 0.5 * (ta + tb))
            refined = (t4, d4)
            if d4 < best_d:
                best_th, best_d = t4, d4
                home = _wrap(g, best_th)
        if ta <= home_q <= tb or (qx - cx) ** 2 + (qy - cy) ** 2 >= (q_d + rad) ** 2:
            continue
        if refined is not None:
            if refined[1] - gap >= q_d:
                continue
            # spec: from p's foot in this leaf unless that foot is on a cusp
            th, d = _foot(g, qx, qy, refined[0] if _home(g, refined[0]) >= 0.0 else 0.5 * (ta + tb))
        else:
            th, d = _foot(g, qx, qy, 0.5 * (ta + tb))
        if d < q_d:
            q_th, q_d = th, d
            home_q = _wrap(g, q_th)
    return best_d, best_th, q_d, q_th


def certified_pair(g: Sequence[float], leaves: Sequence[float], p: Sequence[float], q: Sequence[float],
                   th_prev: float, theta: float, th_hint: float,
                   cert: MutableSequence[float]) -> Tuple[float, float, float, float]:
    """exact_pair through the certificate ``cert`` = [cx, cy, LB, ta, tb] (a view, updated
    in place): spec "certified_pair"."""
    px, py = p
    qx, qy = q
    if int(g[G_KIND]) == KIND_CIRCLE:
        return exact_pair(g, leaves, p, q, th_prev, theta, th_hint)
    cx, cy, lb, ta, tb = (float(v) for v in cert)
    if lb > 0.0:
        t_p, d_p = _foot(g, px, py, th_prev)
        if ta <= _home(g, t_p) <= tb and d_p <= lb - _sqrt((px - cx) ** 2 + (py - cy) ** 2):
            t_q, d_q = _foot(g, qx, qy, t_p)
            if ta <= _home(g, t_q) <= tb and d_q <= lb - _sqrt((qx - cx) ** 2 + (qy - cy) ** 2):
                return d_p, t_p, d_q, t_q
    d_p, t_p, d_q, t_q = exact_pair(g, leaves, p, q, th_prev, theta, th_hint)
    h = _home(g, t_p)
    if h < 0.0:
        cert[2] = -1.0
        return d_p, t_p, d_q, t_q
    lo, hi, bound = math.inf, -math.inf, math.inf
    for i in range(int(leaves[0])):
        a, b, lx, ly, rad = leaves[1 + 5 * i:6 + 5 * i]
        if a <= h <= b:
            lo, hi = min(lo, a), max(hi, b)
        else:
            bound = min(bound, _sqrt((px - lx) ** 2 + (py - ly) ** 2) - rad)
    cert[0], cert[1], cert[2], cert[3], cert[4] = px, py, (bound if lo <= hi else -1.0), lo, hi
    return d_p, t_p, d_q, t_q


# --------------------------------------------------------------------------- the loop
def _metric_offset(g):
    """A blended toolpath's programmed row follows its pieces after a flag 1.0 (geometry.py)."""
    if int(g[G_KIND]) != KIND_TOOLPATH:
        return 0
    npiece = int(g[G_P0])
    flag = G_P0 + 1 + npiece + 1 + PIECE_STRIDE * npiece
    return flag + 1 if flag < len(g) and g[flag] == 1.0 else 0


def _advance_stage(n, g, leaves, F, P, C, S, A, rng, b, L, log_every):
    # the contour error is measured against a blended toolpath's programmed path
    g_metric = g[_metric_offset(g):]
    # "Constants computed once per call and stage"
    alpha_v = 1.0 - _exp(-P[K.P_VEL_W] * TAU_S)
    alpha_eps = 1.0 - _exp(-C[K.C_WEPS] * TAU_S)
    decay = [_exp(_div(-TAU_S, P[K.P_TAU + i])) for i in range(2)]
    delay = int(P[K.P_DELAY])
    cee_delay = int(P[K.P_CEE_DELAY])
    kind = C[K.C_KIND]
    gamma = C[K.C_GAMMA] if kind == K.CTRL_ISMC else 0.0
    wd = P[K.P_DRIVE_W]
    if wd > 0.0:
        e_d = _exp(-wd * TAU_S)
        g_d = (1.0 - e_d) / (wd * TAU_S)
    cee_kind = int(C[K.C_CEE])
    mon_kind = int(C[K.C_MON_CEE])
    W = C[K.C_WINDOW]
    w, T, th0 = F[K.F_OMEGA], F[K.F_RAMP], F[K.F_THETA0]
    umax = P[K.P_UMAX]
    rows = len(L) if log_every > 0 else 0
    n_win = int(P[K.P_LOAD_N])
    n_cut = int(P[K.P_CUT_N])
    fric_change = P[K.P_FRIC_FACTOR] != 1.0 or P[K.P_FRIC_FACTOR + 1] != 1.0
    # a stopping feed: its end point, the path's direction there, the settling band
    stopping = F[K.F_KIND] == K.FEED_RATE_STOP
    if stopping:
        t0s, Ts = F[K.F_STOP_START], F[K.F_STOP_TIME]
        t_rest = t0s + Ts
        th_end = th0 + w * (t0s - 0.5 * T) + 0.5 * w * Ts
        end = contour_eval(g, th_end)
        before = contour_eval(g, th_end - K.STOP_CHORD_RAD)
        cx, cy = end[0] - before[0], end[1] - before[1]
        chord = _sqrt(cx * cx + cy * cy)
        direction = (cx / chord, cy / chord) if chord > 0.0 else (0.0, 0.0)
        band = K.SETTLE_COUNTS * P[K.P_ENC_LSB] if P[K.P_ENC_LSB] > 0.0 else K.SETTLE_BAND_EXACT
        band2 = band * band
        A[K.A_STOP_REST] = t_rest

    for li in range(n):
        if S[K.S_STATUS] != 0.0:
            break
        m = int(S[K.S_M])
        if S[K.S_M_END] > 0.0 and m >= S[K.S_M_END]:  # the stage's run is over
            break
        t = m * TAU_S

        # 1. feed and reference (polynomials first, then scaled, in the spec's grouping)
        if F[K.F_KIND] == K.FEED_PROFILE:
            theta, theta_dot, theta_ddot = _profile(F, t)
        elif T > 0.0 and t < T:
            x = t / T
            theta = th0 + (w * T) * (x * x * x * x * (2.5 + x * (-3.0 + x)))
            theta_dot = w * (x * x * x * (10.0 + x * (-15.0 + 6.0 * x)))
            theta_ddot = w * (30.0 * x * x * (1.0 - x) * (1.0 - x)) / T
        elif stopping and t >= t0s:  # the deceleration to rest, then at rest
            x = (t - t0s) / Ts
            th_s = th0 + w * (t0s - 0.5 * T)
            if x >= 1.0:
                theta, theta_dot, theta_ddot = th_s + 0.5 * w * Ts, 0.0, 0.0
            else:
                theta = th_s + (w * Ts) * (x - x * x * x * x * (2.5 + x * (-3.0 + x)))
                theta_dot = w * (1.0 - x * x * x * (10.0 + x * (-15.0 + 6.0 * x)))
                theta_ddot = -w * (30.0 * x * x * (1.0 - x) * (1.0 - x)) / Ts
        else:
            theta = th0 + w * (t - 0.5 * T)
            theta_dot = w
            theta_ddot = 0.0
        geo = contour_eval(g, theta)
        r = (geo[0], geo[1])
        r1 = (geo[2], geo[3])
        r2 = (geo[4], geo[5])
        r_d = [r1[i] * theta_dot for i in range(2)]
        r_dd = [r2[i] * (theta_dot * theta_dot) + r1[i] * theta_ddot for i in range(2)]

        # 2. measurement: the encoder is on the motor; noise, then the counter truncates
        table = [S[K.S_TABLE], S[K.S_TABLE + 1]]  # the table at the sample start (steps 3, 7, 8)
        noise = [0.0, 0.0]
        if P[K.P_NOISE] > 0.0:
            st, z0, z1 = normal_pair(int(rng[b]))
            rng[b] = st
            noise = [P[K.P_NOISE] * z0, P[K.P_NOISE] * z1]
        p = [_encoder(S[K.S_POS + i] + noise[i], P[K.P_ENC_LSB]) for i in range(2)]
        if m == 0:
            for i in range(2):
                S[K.S_PMEAS_PREV + i] = p[i]
        vf = [S[K.S_VFILT + i] + alpha_v * ((p[i] - S[K.S_PMEAS_PREV + i]) / TAU_S - S[K.S_VFILT + i])
              for i in range(2)]
        v = vf if P[K.P_VEL_W] > 0.0 else [S[K.S_VEL], S[K.S_VEL + 1]]  # else the true motor velocity

        # 3. estimates: the Newton window, controller CEE, monitor CEE, exact errors of the
        # measured and of the true (table) position, the CEE derivative, the CEE's transport delay
        win = newton_window(W, geo)
        th_hat, filt, e0, e1, switched = cee(cee_kind, g, C, p[0], p[1], theta, theta_dot, geo,
                                             S[K.S_THETA_HAT], S[K.S_NEWTON_FILT], win)
        eps_raw = [e0, e1]
        th_mon, filt_mon, m0, m1, _ = cee(mon_kind, g, C, p[0], p[1], theta, theta_dot, geo,
                                          S[K.S_THETA_HAT_MON], S[K.S_NEWTON_FILT_MON], win)
        eps_mon = [m0, m1]
        cert = S[K.S_CERT:K.S_CERT + 5]  # a copy of the list's slice: written back at once
        estar, th_star, estar_true, _ = certified_pair(g_metric, leaves, p, table, S[K.S_THETA_STAR], theta, th_hat,
                                                       cert)
        S[K.S_CERT:K.S_CERT + 5] = cert
        if m == 0:
            for i in range(2):
                S[K.S_EPS_PREV + i] = eps_raw[i]
        if switched:  # bumpless hand-over: the jump to the other branch is not differentiated
            epsd = [S[K.S_EPSD], S[K.S_EPSD + 1]]
        else:
            epsd = [S[K.S_EPSD + i] + alpha_eps * ((eps_raw[i] - S[K.S_EPS_PREV + i]) / TAU_S - S[K.S_EPSD + i])
                    for i in range(2)]
        # transport delay of the CEE board to the controller
        if cee_delay == 0:
            eps, epsd_c = list(eps_raw), list(epsd)
        else:
            j = CEE_SLOT * ((m - cee_delay) % NBUF)  # Python's non-negative modulo; unwritten slots hold 0
            eps = [S[K.S_CEEBUF + j + i] for i in range(2)]
            epsd_c = [S[K.S_CEEBUF + j + 2 + i] for i in range(2)]

        # 4. control per axis
        perr, verr, sigma, u, q_new, dh_new = [0.0] * 2, [0.0] * 2, [0.0] * 2, [0.0] * 2, [0.0] * 2, [0.0] * 2
        for i in range(2):
            perr[i] = r[i] - p[i]
            verr[i] = r_d[i] - v[i]
            pe = perr[i] + gamma * eps[i]
            ve = verr[i] + gamma * epsd_c[i]
            k = C[K.C_KNOM + i]
            tau = C[K.C_TAUNOM + i]
            a, bb = C[K.C_A + i], C[K.C_B + i]
            kappa, mu, c = C[K.C_KAPPA + i], C[K.C_MU + i], C[K.C_C + i]
            dbar = C[K.C_DBAR]
            q = S[K.S_Q + i]
            dh = S[K.S_DHAT + i]
            sg = ve + a * pe + bb * q
            s = _clip(sg / mu, -1.0, 1.0)
            ui = (((a + bb) * tau - 1.0) / k) * ve + (a * bb * tau / k) * pe + (tau / k) * r_dd[i] + r_d[i] / k
            ui += kappa * mu * s - dh
            q_new[i] = q + TAU_S * (-bb * q + mu * s)
            dh_new[i] = _clip(dh - TAU_S * c * sg, -dbar, dbar)
            if kind == K.CTRL_VG:
                ui += C[K.C_GCP] * eps[i] + C[K.C_GCD] * epsd_c[i]
            ui = _clip(ui, -umax, umax)
            ui = _quantize(ui, P[K.P_DAC_LSB])
            u[i] = _clip(ui, -umax, umax)
            sigma[i] = sg

        # 5. plant per axis: delayed command, drive lag, force and friction ripple, disturbance,
        # zero-order hold of the motor, structural mode of the table
        pos_new, vel_new, tab_new, tvel_new, ud_new = [0.0] * 2, [0.0] * 2, [0.0] * 2, [0.0] * 2, [0.0] * 2
        # the cutting load: on while any engagement window holds t, -level_i r'_i / |r'| per axis
        engaged = any(P[K.P_CUT_WIN + 2 * j] <= t < P[K.P_CUT_WIN + 2 * j + 1] for j in range(n_cut))
        r1_norm = _sqrt(r1[0] * r1[0] + r1[1] * r1[1])
        engaged = engaged and r1_norm > 0.0
        cut_scale = 1.0  # a fixed spindle: level (max(v_t, 0) / v_nom)^e, v_t the motor's along T
        if engaged and P[K.P_CUT_EXP] > 0.0:
            v_t = (S[K.S_VEL] * r1[0] + S[K.S_VEL + 1] * r1[1]) / r1_norm
            cut_scale = (v_t / P[K.P_CUT_VNOM]) ** P[K.P_CUT_EXP] if v_t > 0.0 else 0.0
        for i in range(2):
            if delay == 0:
                ua = u[i]
            else:
                ua = S[K.S_UBUF + 2 * ((m - delay) % NBUF) + i]
            if wd > 0.0:
                ud = S[K.S_UDRIVE + i]
                ub = ua + (ud - ua) * g_d  # the lag's mean output over the sample
                ud_new[i] = ua + (ud - ua) * e_d
            else:
                ub = ua
                ud_new[i] = ua
            pm = S[K.S_POS + i]
            vm = S[K.S_VEL + i]
            w_f = ripple_wave(pm, P[K.P_FRIC_RIP_CPM + i])
            w_c = ripple_wave(pm, P[K.P_FORCE_RIP_CPM + i])
            uin = ub + P[K.P_FORCE_RIP + i] * w_c
            if t >= P[K.P_DIST_TIME + i]:
                uin = uin + P[K.P_DIST_LEVEL + i]
            for j in range(n_win):  # intermittent loads, window by window
                o = K.P_LOAD_WIN + 4 * j
                if P[o] <= t < P[o + 1]:
                    uin = uin + P[o + 2 + i]
            if engaged:
                level = P[K.P_CUT_LEVEL + i] if P[K.P_CUT_EXP] == 0.0 else P[K.P_CUT_LEVEL + i] * cut_scale
                uin = uin + -level * (r1[i] / r1_norm)
            f_pos = P[K.P_FPOS + i] * (1.0 + P[K.P_FRIC_RIP + i] * w_f)
            f_neg = P[K.P_FNEG + i] * (1.0 + P[K.P_FRIC_RIP + i] * w_f)
            if fric_change and t >= P[K.P_FRIC_TIME + i]:  # the friction change
                f_pos = f_pos * P[K.P_FRIC_FACTOR + i]
                f_neg = f_neg * P[K.P_FRIC_FACTOR + i]
            stick = P[K.P_STICK + i]
            pm_new, vm_new = zoh(pm, vm, uin, P[K.P_K + i], P[K.P_TAU + i], f_pos, f_neg, stick, TAU_S,
                                 decay[i])
            pos_new[i], vel_new[i] = pm_new, vm_new
            if P[K.P_MODE_F + i] > 0.0:
                o = K.P_MODE + 10 * i
                phi11, phi12, phi21, phi22, ga1, ga2, gb1, gb2, w2, zw2 = P[o:o + 10]
                f0 = w2 * pm + zw2 * vm
                f1 = w2 * pm_new + zw2 * vm_new
                y = S[K.S_TABLE + i]
                yd = S[K.S_TABLE_VEL + i]
                tab_new[i] = phi11 * y + phi12 * yd + ga1 * f0 + gb1 * f1
                tvel_new[i] = phi21 * y + phi22 * yd + ga2 * f0 + gb2 * f1
            else:  # a rigid table moves with the motor
                tab_new[i] = pm_new
                tvel_new[i] = vm_new

        # 6. finite check
        vals = u + q_new + sigma + pos_new + vel_new + tab_new + tvel_new + [estar, estar_true] + eps_raw + [th_hat]
        finite = all(math.isfinite(x) for x in vals)

        # 7. metrics (each estimate against eps* of the position it was made from)
        eps_abs = _sqrt(eps_raw[0] * eps_raw[0] + eps_raw[1] * eps_raw[1])
        mon_abs = _sqrt(eps_mon[0] * eps_mon[0] + eps_mon[1] * eps_mon[1])
        delta = abs(eps_abs - estar)
        absu = abs(u[0]) + abs(u[1])
        tv = abs(u[0] - S[K.S_U]) + abs(u[1] - S[K.S_U + 1])
        ptrue = [r[i] - table[i] for i in range(2)]
        if finite:  # the window: every sample
            A[K.A_WIN_COUNT] += 1.0
            A[K.A_WIN_ESTAR_SUM] += estar
            A[K.A_WIN_ESTAR_MAX] = max(A[K.A_WIN_ESTAR_MAX], estar)
            A[K.A_WIN_DELTA_MAX] = max(A[K.A_WIN_DELTA_MAX], delta)
            A[K.A_WIN_TRK_SQ] += perr[0] * perr[0] + perr[1] * perr[1]
            A[K.A_WIN_ABSU_SUM] += absu
            A[K.A_WIN_TV_U] += tv
            A[K.A_WIN_SAT] += sum(1.0 for i in range(2) if abs(u[i]) >= umax)
        if finite and (t >= T or estar > C[K.C_ERR_LIMIT]):  # the run: after the ramp, or diverging
            A[K.A_COUNT] += 1.0
            A[K.A_ESTAR_SUM] += estar
            A[K.A_ESTAR_MAX] = max(A[K.A_ESTAR_MAX], estar)
            A[K.A_DELTA_SUM] += delta
            A[K.A_DELTA_MAX] = max(A[K.A_DELTA_MAX], delta)
            dmon = abs(mon_abs - estar)
            A[K.A_DMON_SUM] += dmon
            A[K.A_DMON_MAX] = max(A[K.A_DMON_MAX], dmon)
            for i in range(2):
                A[K.A_TRK_SQ + i] += perr[i] * perr[i]
            A[K.A_ABSU_SUM] += absu
            A[K.A_TV_U] += tv
            A[K.A_ESTAR_TRUE_SUM] += estar_true
            A[K.A_ESTAR_TRUE_MAX] = max(A[K.A_ESTAR_TRUE_MAX], estar_true)
            A[K.A_TRK_TRUE_SQ] += ptrue[0] * ptrue[0] + ptrue[1] * ptrue[1]
            for i in range(2):
                if abs(u[i]) >= umax:
                    A[K.A_SAT_COUNT] += 1.0
            A[K.A_UPEAK] = max(A[K.A_UPEAK], abs(u[0]), abs(u[1]))
        if finite and stopping and t >= t0s:  # the stop, on the table at the sample start
            o = [table[i] - end[i] for i in range(2)]
            A[K.A_OVERSHOOT] = max(A[K.A_OVERSHOOT], o[0] * direction[0] + o[1] * direction[1])
            if t >= t_rest and o[0] * o[0] + o[1] * o[1] > band2:
                A[K.A_SETTLE_OUT] = m + 1.0

        # 8. log (even when not finite)
        if log_every > 0 and li % log_every == 0 and li // log_every < rows:
            row = L[li // log_every]
            row[K.LOG_T] = t
            row[K.LOG_X], row[K.LOG_Y] = p
            row[K.LOG_XR], row[K.LOG_YR] = r
            row[K.LOG_ESTAR] = estar
            row[K.LOG_EPS] = eps_abs
            row[K.LOG_EPS_MON] = mon_abs
            row[K.LOG_U1], row[K.LOG_U2] = u
            row[K.LOG_THETA_REF] = theta
            row[K.LOG_THETA_HAT] = th_hat
            row[K.LOG_XT], row[K.LOG_YT] = table
            row[K.LOG_ESTAR_TRUE] = estar_true

        # 9. stop or commit
        if not finite:
            S[K.S_STATUS] = K.STATUS_NONFINITE
            break
        slot = m % NBUF
        cs = K.S_CEEBUF + CEE_SLOT * slot
        for i in range(2):
            S[K.S_UBUF + 2 * slot + i] = u[i]
            S[K.S_Q + i] = q_new[i]
            S[K.S_DHAT + i] = dh_new[i]
            S[K.S_SIGMA + i] = sigma[i]
            S[K.S_EPSD + i] = epsd[i]
            S[K.S_VFILT + i] = vf[i]
            S[K.S_PMEAS_PREV + i] = p[i]
            S[K.S_PMEAS + i] = p[i]
            S[K.S_POS + i] = pos_new[i]
            S[K.S_VEL + i] = vel_new[i]
            S[K.S_TABLE + i] = tab_new[i]
            S[K.S_TABLE_VEL + i] = tvel_new[i]
            S[K.S_UDRIVE + i] = ud_new[i]
            S[cs + i] = eps_raw[i]
            S[cs + 2 + i] = epsd[i]
            S[K.S_EPS_PREV + i] = eps_raw[i]
            S[K.S_EPS + i] = eps[i]
            S[K.S_EPS_MON + i] = eps_mon[i]
            S[K.S_U + i] = u[i]
            S[K.S_PERR + i] = perr[i]
            S[K.S_VERR + i] = verr[i]
        S[K.S_THETA_HAT] = th_hat
        S[K.S_NEWTON_FILT] = filt
        S[K.S_THETA_HAT_MON] = th_mon
        S[K.S_NEWTON_FILT_MON] = filt_mon
        S[K.S_THETA_STAR] = th_star
        S[K.S_ESTAR] = estar
        S[K.S_ESTAR_TRUE] = estar_true
        S[K.S_THETA_REF] = theta
        S[K.S_M] = m + 1
        if estar > C[K.C_ERR_LIMIT]:
            S[K.S_STATUS] = K.STATUS_DIVERGED
            break


def advance_twin(n: int, G: np.ndarray, GL: np.ndarray, F: np.ndarray, P: np.ndarray, C: np.ndarray, S: np.ndarray,
                 A: np.ndarray, rng: np.ndarray, L: np.ndarray, log_every: int) -> None:
    """Advance every stage of the batch by ``n`` samples in place (spec ``advance_serial``).

    ``S``, ``A`` (float64, one row per stage), ``rng`` (uint64, one state per stage) and
    ``L`` (shape (B, rows, NL), written when ``log_every > 0``) are modified in place.
    """
    for b in range(S.shape[0]):
        g = [float(x) for x in G[b]]
        leaves = [float(x) for x in GL[b]]
        Fb = [float(x) for x in F[b]]
        Pb = [float(x) for x in P[b]]
        Cb = [float(x) for x in C[b]]
        Sb = [float(x) for x in S[b]]
        Ab = [float(x) for x in A[b]]
        rb = [int(rng[b])]
        Lb = [[float(x) for x in row] for row in L[b]] if log_every > 0 else []
        _advance_stage(int(n), g, leaves, Fb, Pb, Cb, Sb, Ab, rb, 0, Lb, int(log_every))
        S[b, :] = Sb
        A[b, :] = Ab
        rng[b] = rb[0]
        if log_every > 0 and len(Lb):
            L[b, :, :] = Lb

