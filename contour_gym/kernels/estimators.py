"""Jitted contour error estimates (CEE) and the exact contour error, all from a measured position.

Every estimate returns the vector eps (mm) from the position p toward the
(estimated) nearest point of the contour, as in (4): eps = r(theta_hat) - p.

Newton CEE (Section II; discrete form of Fig. 2 as reconstructed in NOTES.md):
a warm start theta_hat(m-1) + theta_dot tau_s (the reference's advance, the default) or
Remark 3's plain theta_hat(m-1) (C_WARM_ADVANCE = 0), then N steps
theta <- theta - beta g / h with g = eps . r' (9) and h = |r'|^2 (11) or
eps . r'' + |r'|^2 (10), beta in (0, 1] the step fraction (1 a full Newton step; below 1
a damped step, whose error near the root shrinks by (1 - beta) per iteration, as the
discrete form of the continuous law (8) with its gain alpha, Remark 2's (13)).
Guards keep it finite and moving at cusps (r' = 0):
h has a floor (scaled with the contour's size when packed), a step has a bound,
theta_hat may be kept within a window of arc length (mm) around the reference point,
and the iterations may also be run from the reference parameter, keeping the end
closer to p (a reconstruction; see NOTES.md).

Static CEE at the reference point r(theta_ref), with e = p - r, unit tangent t,
unit normal n = (-t_y, t_x), signed curvature kappa, e_t = e.t, e_n = e.n:
tangent line eps = -e_n n (Remark 1: the contour replaced by its tangent line, here the
tangent at the reference point, so eps is the vector to the foot on that line, (6)-(7));
Koren-Lo variable gain eps = -(e_n - kappa e_t^2 / 2) n;
osculating circle: the vector to the nearest point of the osculating circle.
"""
import numpy as np

from .jit import njit_leaf

from .geometry import G_CLOSED, G_KIND, G_P0, G_PERIOD, KIND_CIRCLE, contour_eval, wrap_parameter
from .layout import (
    CEE_KOREN,
    CEE_NEWTON,
    CEE_NONE,
    CEE_OSCULATING,
    CEE_TANGENT,
    C_BETA,
    C_DUAL,
    C_FILT_W,
    C_HESS,
    C_HFLOOR,
    C_N,
    C_STEP_MAX,
    C_WARM_ADVANCE,
    TAU_S,
)

_TINY_SPEED_SQ = 1e-24  # |r'|^2 below this is a cusp (mm^2/rad^2)
_MAX_CURVATURE = 1e9  # 1/mm: a bound so an osculating circle at a cusp stays finite


@njit_leaf
def window_parameter(window_mm, d1x, d1y, d2x, d2y):
    """The Newton window in parameter units (rad) for a window of arc length (mm).

    Solves s1 w + s2 w^2 / 2 = window_mm with s1 = |r'|, s2 = |r''| at the reference point:
    the window bounds the arc length to second order, so it means the same on any contour
    size and stays finite at a cusp (s1 = 0). 0 = no window."""
    return _window_of(window_mm, d1x * d1x + d1y * d1y, d2x * d2x + d2y * d2y)


@njit_leaf
def window_args(window_mm, d1x, d1y, d2x, d2y):
    """What the Newton CEE takes for its window: (window_mm, |r'|^2, |r''|^2) at the reference
    point (mm, mm^2/rad^2, mm^2/rad^4). The window in rad (three square roots and a division,
    about a tenth of a circle's sample) is formed only where a clamp could act (_clamp_parameter)."""
    return window_mm, d1x * d1x + d1y * d1y, d2x * d2x + d2y * d2y


#: window_args of no window
NO_WINDOW = (0.0, 0.0, 0.0)


@njit_leaf
def _window_of(window_mm, q1, q2):
    """window_parameter from |r'|^2 = q1 and |r''|^2 = q2 (the same operations)."""
    if window_mm <= 0.0:
        return 0.0
    s1 = np.sqrt(q1)
    s2 = np.sqrt(q2)
    den = s1 + np.sqrt(s1 * s1 + 2.0 * s2 * window_mm)
    if den > 0.0:
        return 2.0 * window_mm / den
    return np.inf


#: |theta - theta_ref| is surely inside the window when (s1 d)^2 + (s2 d^2 / 2)^2 is at most this
#: times window_mm^2: then s1 d + s2 d^2 / 2 <= sqrt(2 * 0.45) window_mm < 0.95 window_mm, and d is
#: at least 2.5 % inside the window, far beyond any rounding of the window or of theta_ref + window
_SURELY_INSIDE = 0.45


@njit_leaf
def _clamp_parameter(g, theta, theta_ref, window):
    """theta clamped to the window (window_args) around theta_ref and, on an open curve, to [0, period].

    The window in rad is computed only when the cheap test above cannot tell that theta is inside:
    the clamp is then the one of the window in rad, so the result is the same either way."""
    window_mm, q1, q2 = window
    if window_mm > 0.0:
        d = theta - theta_ref
        d2 = d * d
        if q1 * d2 + 0.25 * q2 * d2 * d2 > _SURELY_INSIDE * window_mm * window_mm:
            w = _window_of(window_mm, q1, q2)
            if theta > theta_ref + w:
                theta = theta_ref + w
            elif theta < theta_ref - w:
                theta = theta_ref - w
    if g[G_CLOSED] < 0.5:  # an open curve ends at 0 and at its period
        if theta < 0.0:
            theta = 0.0
        elif theta > g[G_PERIOD]:
            theta = g[G_PERIOD]
    return theta


#: below this turn (rad) circle_turn rotates; the series' first omitted terms, d^6 / 720 and
#: d^7 / 5040, are then under 1.4e-21 of the result, far below its last bit (1.1e-16)
TURN_SERIES_MAX = 1e-3


@njit_leaf
def circle_turn(c, s, theta, theta_new):
    """(cos, sin) of theta_new (rad) from (c, s) = (cos, sin) of theta: turned by d = theta_new - theta
    with cos d and sin d from their series when |d| < TURN_SERIES_MAX (about 1 ulp of rounding per
    turn), evaluated afresh otherwise. The plain-Python twin does the same arithmetic."""
    d = theta_new - theta
    if abs(d) < TURN_SERIES_MAX:
        d2 = d * d
        cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0))
        sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0)))
        return c * cd - s * sd, s * cd + c * sd
    return np.cos(theta_new), np.sin(theta_new)


@njit_leaf
def newton_iterate(g, px, py, theta, theta_ref, n_iter, full_hessian, beta, h_floor, step_max, window):
    """Run n_iter guarded Newton steps on J = |r(theta) - p|^2 / 2 from theta.

    Returns (theta, eps_x, eps_y) with eps = r(theta) - p (mm) at the iterate nearest to p:
    near a cusp J is flat and a full step can overshoot, and keeping the best iterate
    (which costs nothing, every iterate is evaluated anyway) means the estimate is never
    worse than its start.
    """
    theta = _clamp_parameter(g, theta, theta_ref, window)
    # on a circle each iterate's (cos, sin) is the last one's turned by the step (circle_turn):
    # the iterations wait on each other, and a sin and cos of their own were most of an iteration
    circle = int(g[G_KIND]) == KIND_CIRCLE
    R = g[G_P0]
    c = 0.0
    s = 0.0
    if circle:
        c = np.cos(theta)
        s = np.sin(theta)
    best_t = theta
    best_j = np.inf
    best_ex = 0.0
    best_ey = 0.0
    ex = 0.0
    ey = 0.0
    fixed = False
    theta_back = np.nan  # the iterate before the current one
    for _ in range(n_iter):
        if circle:
            x, y, dx, dy, ddx, ddy = R * c, R * s, -R * s, R * c, -R * c, -R * s
        else:
            x, y, dx, dy, ddx, ddy = contour_eval(g, theta)
        ex = x - px
        ey = y - py
        j = ex * ex + ey * ey
        if j < best_j:
            best_t, best_j, best_ex, best_ey = theta, j, ex, ey
        grad = ex * dx + ey * dy
        h = dx * dx + dy * dy
        if full_hessian:
            h += ex * ddx + ey * ddy
        if h < h_floor:
            h = h_floor
        step = beta * grad / h
        if step > step_max:
            step = step_max
        elif step < -step_max:
            step = -step_max
        theta_new = _clamp_parameter(g, theta - step, theta_ref, window)
        if theta_new == theta or theta_new == theta_back:
            # a fixed point, or a 2-cycle between neighbouring doubles: the remaining
            # iterations would only repeat these, and (ex, ey) already belong to theta
            fixed = True
            break
        if circle:
            c, s = circle_turn(c, s, theta, theta_new)
        theta_back = theta
        theta = theta_new
    if not fixed:
        if circle:
            ex = R * c - px
            ey = R * s - py
        else:
            x, y, dx, dy, ddx, ddy = contour_eval(g, theta)
            ex = x - px
            ey = y - py
    # the last iterate stands unless an earlier one is clearly nearer (not by round-off)
    if ex * ex + ey * ey <= best_j * (1.0 + 1e-6):
        return theta, ex, ey
    return best_t, best_ex, best_ey


@njit_leaf
def newton_cee(g, C, px, py, theta_prev, filt_prev, theta_ref, theta_dot, rx, ry, window):
    """Newton CEE of one sample; returns (theta_hat, filter_state, eps_x, eps_y, switched).

    (rx, ry) is the reference point r(theta_ref), which the loop has already evaluated;
    ``window`` is this sample's window_args. ``switched`` is True when the
    second start won: the estimate jumped to another branch, which the loop does not
    differentiate (a bumpless hand-over of the CEE's derivative filter).
    """
    n_iter = int(C[C_N])
    full = C[C_HESS] > 0.5
    beta = C[C_BETA]
    h_floor = C[C_HFLOOR]
    step_max = C[C_STEP_MAX]
    # C_WARM_ADVANCE is 1 (the reference's own advance, the default) or 0 (Remark 3's plain
    # theta_hat(m-1)); 1 * theta_dot is theta_dot exactly, so the default rounds as before
    theta_warm = theta_prev + C[C_WARM_ADVANCE] * theta_dot * TAU_S
    th, ex, ey = newton_iterate(g, px, py, theta_warm, theta_ref, n_iter, full, beta, h_floor, step_max, window)
    # The second start from the reference parameter runs only when the warm start
    # ended farther from p than the reference point itself: then it is surely not the
    # nearest point (it stalled at a cusp or on another branch). Elsewhere the warm
    # start is at a local minimum no farther than the reference point, and the cost
    # of a second run is saved.
    ref_sq = (rx - px) * (rx - px) + (ry - py) * (ry - py)
    switched = False
    if C[C_DUAL] > 0.5 and ref_sq < ex * ex + ey * ey:
        th2, ex2, ey2 = newton_iterate(g, px, py, theta_ref, theta_ref, n_iter, full, beta, h_floor, step_max, window)
        if ex2 * ex2 + ey2 * ey2 < ex * ex + ey * ey:
            th, ex, ey = th2, ex2, ey2
            switched = True
    filt = 0.0
    w = C[C_FILT_W]
    if w > 0.0:
        # low-pass the correction beyond the warm start, not the reference's advance
        alpha = 1.0 - np.exp(-w * TAU_S)
        filt = filt_prev + alpha * ((th - theta_warm) - filt_prev)
        th = _clamp_parameter(g, theta_warm + filt, theta_ref, window)
        x, y, _, _, _, _ = contour_eval(g, th)
        ex = x - px
        ey = y - py
    return th, filt, ex, ey, switched


@njit_leaf
def static_cee(kind, g, px, py, theta_ref):
    """Static CEE at the reference point (tangent, Koren-Lo or osculating); returns (eps_x, eps_y)."""
    x, y, dx, dy, ddx, ddy = contour_eval(g, theta_ref)
    speed_sq = dx * dx + dy * dy
    if speed_sq > _TINY_SPEED_SQ:
        speed = np.sqrt(speed_sq)
        tx = dx / speed
        ty = dy / speed
        kappa = (dx * ddy - dy * ddx) / (speed_sq * speed)
    else:
        # at a cusp the tangent's limit lies along r''; the curvature is unbounded
        acc = np.sqrt(ddx * ddx + ddy * ddy)
        if acc > 0.0:
            tx = ddx / acc
            ty = ddy / acc
        else:
            tx = 1.0
            ty = 0.0
        kappa = 0.0
    if kappa > _MAX_CURVATURE:
        kappa = _MAX_CURVATURE
    elif kappa < -_MAX_CURVATURE:
        kappa = -_MAX_CURVATURE
    nx = -ty
    ny = tx
    e_x = px - x
    e_y = py - y
    e_t = e_x * tx + e_y * ty
    e_n = e_x * nx + e_y * ny
    if kind == CEE_TANGENT or (kind == CEE_OSCULATING and kappa == 0.0):
        return -e_n * nx, -e_n * ny
    if kind == CEE_KOREN:
        s = e_n - 0.5 * kappa * e_t * e_t
        return -s * nx, -s * ny
    # osculating circle: centre r + n / kappa, radius 1 / |kappa|
    cx = x + nx / kappa
    cy = y + ny / kappa
    ox = px - cx
    oy = py - cy
    dist = np.sqrt(ox * ox + oy * oy)
    if dist == 0.0:  # at the centre every point of the circle is nearest; take the reference
        return x - px, y - py
    rho = 1.0 / abs(kappa)
    return cx + ox * rho / dist - px, cy + oy * rho / dist - py


@njit_leaf
def _local_foot(g, px, py, theta, period):
    """Refine theta to a local minimum of J with full-Newton steps and backtracking (rad, mm)."""
    x, y, dx, dy, ddx, ddy = contour_eval(g, theta)
    ex = x - px
    ey = y - py
    j = ex * ex + ey * ey
    for _ in range(100):  # a degenerate minimum (p at a cusp) converges only linearly
        grad = ex * dx + ey * dy
        speed_sq = dx * dx + dy * dy
        h = speed_sq + ex * ddx + ey * ddy
        if h <= 1e-3 * speed_sq:  # not convex here: a Gauss-Newton step still descends
            h = speed_sq
        if h <= 1e-300:
            h = 1e-300
        step = grad / h
        if step > 0.05:
            step = 0.05
        elif step < -0.05:
            step = -0.05
        improved = False
        for _ in range(20):
            t_new = theta - step
            if g[G_CLOSED] < 0.5:
                t_new = min(max(t_new, 0.0), period)
            x2, y2, dx2, dy2, ddx2, ddy2 = contour_eval(g, t_new)
            ex2 = x2 - px
            ey2 = y2 - py
            j2 = ex2 * ex2 + ey2 * ey2
            if j2 <= j:
                improved = True
                break
            step *= 0.5
        if not improved:
            break
        moved = abs(t_new - theta)
        theta = t_new
        ex, ey, dx, dy, ddx, ddy, j = ex2, ey2, dx2, dy2, ddx2, ddy2, j2
        if moved < 1e-12 * (1.0 + abs(theta)):
            break
    return theta, np.sqrt(j)


@njit_leaf
def _three_starts(g, px, py, theta_a, theta_b, theta_c, period):
    """The nearest of three local refinements (ties keep the earlier): (theta, distance)."""
    best_t, best_d = _local_foot(g, px, py, theta_a, period)
    t2, d2 = _local_foot(g, px, py, theta_b, period)
    if d2 < best_d:
        best_t, best_d = t2, d2
    t3, d3 = _local_foot(g, px, py, theta_c, period)
    if d3 < best_d:
        best_t, best_d = t3, d3
    return best_t, best_d


@njit_leaf
def exact_contour_error(g, leaves, px, py, theta_star_prev, theta_ref, theta_hint):
    """The contour error |eps*| of p (mm) and the parameter of its foot point.

    A circle uses the closed form. Other curves refine three starts (the previous
    foot point, the reference parameter and a hint such as the CEE's estimate), then
    every leaf of ``leaves`` (bounds.py) whose bounding circle passes closer to p than
    the best distance so far, and keep the nearest: so a jump of the nearest point
    to another branch (at a cusp, at a crossing) is found too.
    """
    if int(g[G_KIND]) == KIND_CIRCLE:
        rad = np.sqrt(px * px + py * py)
        return abs(rad - g[G_P0]), theta_ref  # the foot parameter is not needed for a circle
    period = g[G_PERIOD]
    best_t, best_d = _three_starts(g, px, py, theta_star_prev, theta_ref, theta_hint, period)
    return _leaf_search(g, leaves, px, py, best_t, best_d)


@njit_leaf
def _home(g, theta):
    """The wrapped parameter of a foot, or -1 for a foot stuck on a cusp (whose leaf must be searched too)."""
    _, _, dx, dy, _, _ = contour_eval(g, theta)
    if dx * dx + dy * dy < _TINY_SPEED_SQ:
        return -1.0
    return wrap_parameter(g, theta)


@njit_leaf
def exact_contour_error_pair(g, leaves, px, py, tx, ty, theta_star_prev, theta_ref, theta_hint):
    """exact_contour_error of the measured position p and of the true position t beside it, in one
    pass over the leaves; returns (d_p, theta_p, d_t, theta_t) in mm and rad.

    p gets exactly exact_contour_error's search. t starts from p's best foot after its three
    starts; a leaf is refined for t only where its bounding circle reaches within t's best
    distance so far and, when p's search refined the same leaf (to its local minimum d4 at t4),
    only if d4 - |t - p| (a lower bound for t in that leaf, the distance being 1-Lipschitz) is
    below it, from t4 rather than the leaf's middle. Both results are as global as
    exact_contour_error's; t's costs a fraction of a second search."""
    if int(g[G_KIND]) == KIND_CIRCLE:
        rp = abs(np.sqrt(px * px + py * py) - g[G_P0])
        rt = abs(np.sqrt(tx * tx + ty * ty) - g[G_P0])
        return rp, theta_ref, rt, theta_ref  # the foot parameter is not needed for a circle
    period = g[G_PERIOD]
    best_t, best_d = _three_starts(g, px, py, theta_star_prev, theta_ref, theta_hint, period)
    tr_t, tr_d = _local_foot(g, tx, ty, best_t, period)
    gap = np.sqrt((tx - px) * (tx - px) + (ty - py) * (ty - py))
    home = _home(g, best_t)
    home_tr = _home(g, tr_t)
    for i in range(int(leaves[0])):
        j = 1 + 5 * i
        ta = leaves[j]
        tb = leaves[j + 1]
        refined = False
        t4 = 0.0
        d4 = 0.0
        if not ta <= home <= tb:
            dx = px - leaves[j + 2]
            dy = py - leaves[j + 3]
            reach = best_d + leaves[j + 4]
            if dx * dx + dy * dy < reach * reach:
                t4, d4 = _local_foot(g, px, py, 0.5 * (ta + tb), period)
                refined = True
                if d4 < best_d:
                    best_t, best_d = t4, d4
                    home = wrap_parameter(g, best_t)
        if ta <= home_tr <= tb:
            continue
        dx = tx - leaves[j + 2]
        dy = ty - leaves[j + 3]
        reach = tr_d + leaves[j + 4]
        if dx * dx + dy * dy >= reach * reach:
            continue
        if refined:
            if d4 - gap >= tr_d:
                continue  # no point of this leaf comes nearer t than tr_d
            # from p's foot in this leaf, unless that is a cusp, where r' = 0 leaves t stuck
            t5, d5 = _local_foot(g, tx, ty, t4 if _home(g, t4) >= 0.0 else 0.5 * (ta + tb), period)
        else:
            t5, d5 = _local_foot(g, tx, ty, 0.5 * (ta + tb), period)
        if d5 < tr_d:
            tr_t, tr_d = t5, d5
            home_tr = wrap_parameter(g, tr_t)
    return best_d, best_t, tr_d, tr_t


@njit_leaf
def _leaf_search(g, leaves, px, py, best_t, best_d):
    """Refine every leaf whose bounding circle passes closer to p than best_d; keep the nearest."""
    period = g[G_PERIOD]
    n_leaves = int(leaves[0])
    home = _home(g, best_t)
    for i in range(n_leaves):
        j = 1 + 5 * i
        ta = leaves[j]
        tb = leaves[j + 1]
        if ta <= home <= tb:
            continue  # the best foot so far lies in this leaf already
        dx = px - leaves[j + 2]
        dy = py - leaves[j + 3]
        reach = best_d + leaves[j + 4]
        if dx * dx + dy * dy >= reach * reach:
            continue  # no point of this leaf can be nearer than best_d
        t4, d4 = _local_foot(g, px, py, 0.5 * (ta + tb), period)
        if d4 < best_d:
            best_t, best_d = t4, d4
            home = wrap_parameter(g, best_t)
    return best_d, best_t


@njit_leaf
def cee_dispatch(kind, g, C, px, py, theta_prev, filt_prev, theta_ref, theta_dot, rx, ry, window):
    """Any CEE by kind; returns (theta_hat, filter_state, eps_x, eps_y, switched) (static kinds
    pass theta_ref and never switch)."""
    if kind == CEE_NONE:  # (the order of the tests changes nothing: the kinds are distinct)
        return theta_ref, 0.0, 0.0, 0.0, False
    return _cee_other(kind, g, C, px, py, theta_prev, filt_prev, theta_ref, theta_dot, rx, ry, window)


@njit_leaf
def _cee_other(kind, g, C, px, py, theta_prev, filt_prev, theta_ref, theta_dot, rx, ry, window):
    """cee_dispatch of every kind but none, out of line: cee_dispatch stays small enough to be
    inlined, so a monitor CEE of kind none (the default) costs the loop no call."""
    if kind == CEE_NEWTON:
        return newton_cee(g, C, px, py, theta_prev, filt_prev, theta_ref, theta_dot, rx, ry, window)
    ex, ey = static_cee(kind, g, px, py, theta_ref)
    return theta_ref, 0.0, ex, ey, False
