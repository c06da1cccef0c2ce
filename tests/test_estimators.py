"""Contour error estimates against independent truths: a brute-force foot point and analytic limits."""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.sim.bounds import leaf_table
from contour_gym.sim.config import ControllerConfig, NewtonConfig
from contour_gym.kernels import layout as K
from contour_gym.kernels.estimators import NO_WINDOW, exact_contour_error, newton_iterate, static_cee


def brute_force_foot(curve, p, theta_lo, theta_hi, n=200_001):
    """The nearest point by dense sampling of [theta_lo, theta_hi], then a golden-section polish."""
    t = np.linspace(theta_lo, theta_hi, n)
    d2 = np.sum((curve.point(t) - p) ** 2, axis=1)
    i = int(np.argmin(d2))
    a, b = t[max(i - 1, 0)], t[min(i + 1, n - 1)]
    f = lambda s: float(np.sum((curve.point(s) - p) ** 2))  # noqa: E731
    phi = (math.sqrt(5) - 1) / 2
    for _ in range(100):
        c, d = b - phi * (b - a), a + phi * (b - a)
        if f(c) < f(d):
            b = d
        else:
            a = c
    s = 0.5 * (a + b)
    return s, math.sqrt(f(s))


CURVES = [
    contours.make("circle", radius=10.0),
    contours.make("astroid", a=40.0),
    contours.make("lemniscate", a=30.0),
    contours.make("hypocycloid", r=5.0, n=5),
    contours.make("spline", points=[[0, 0], [20, 5], [30, 25], [10, 35], [-10, 20]], closed=True),
]


@pytest.mark.parametrize("curve", CURVES, ids=lambda c: c.name)
@pytest.mark.parametrize("hessian", [0, 1])
def test_newton_converges_to_the_brute_force_foot_point(curve, hessian):
    rng = np.random.default_rng(3)
    g = curve.packed()
    checked = 0
    for _ in range(40):
        theta0 = rng.uniform(0.2, 2 * math.pi - 0.2)
        d1 = curve.derivative(theta0)
        if np.hypot(*d1) < 0.3 * curve.max_speed_per_rad():
            continue  # near a cusp the nearest point may sit on the other branch: Newton is local by design
        normal = np.array([-d1[1], d1[0]]) / np.hypot(*d1)
        p = curve.point(theta0) + rng.uniform(-0.2, 0.2) * normal
        start = theta0 + rng.uniform(-0.02, 0.02)
        th, ex, ey = newton_iterate(g, p[0], p[1], start, start, 50, hessian == 1, 1.0, 1e-6, 0.1, NO_WINDOW)
        t_bf, d_bf = brute_force_foot(curve, p, theta0 - 0.1, theta0 + 0.1)
        assert abs(math.hypot(ex, ey) - d_bf) < 1e-9
        assert abs(th - t_bf) < 1e-6
        checked += 1
    assert checked >= 20


def test_newton_cee_vector_points_from_the_position_to_the_foot():
    curve = contours.make("circle", radius=10.0)
    p = np.array([10.5 * math.cos(1.0), 10.5 * math.sin(1.0)])
    th, ex, ey = newton_iterate(curve.packed(), p[0], p[1], 0.9, 0.9, 20, False, 1.0, 1e-6, 0.1, NO_WINDOW)
    assert abs(th - 1.0) < 1e-12
    assert np.allclose([ex, ey], -0.5 * np.array([math.cos(1.0), math.sin(1.0)]), atol=1e-12)


def test_static_estimates_in_their_limits_on_a_circle():
    R = 10.0
    g = contours.make("circle", radius=R).packed()
    theta_ref = 0.7
    radial = np.array([math.cos(theta_ref), math.sin(theta_ref)])
    tangent = np.array([-math.sin(theta_ref), math.cos(theta_ref)])
    # on the normal through the reference point (e_t = 0) tangent and Koren are exact
    for off in (-0.3, 0.01, 0.3):
        p = (R + off) * radial
        for kind in (K.CEE_TANGENT, K.CEE_KOREN, K.CEE_OSCULATING):
            ex, ey = static_cee(kind, g, p[0], p[1], theta_ref)
            assert abs(math.hypot(ex, ey) - abs(off)) < 1e-12
    # an error e = s (e_n, e_t) shrinking with s: the tangent line errs at second order in s,
    # the Koren-Lo second-order expansion at third; the osculating circle of a circle is exact
    errs = {K.CEE_TANGENT: [], K.CEE_KOREN: []}
    lags = [0.4, 0.2, 0.1]
    for lag in lags:
        p = (R + 0.5 * lag) * radial + lag * tangent
        exact = abs(math.hypot(*p) - R)
        for kind in errs:
            ex, ey = static_cee(kind, g, p[0], p[1], theta_ref)
            errs[kind].append(abs(math.hypot(ex, ey) - exact))
        ex, ey = static_cee(K.CEE_OSCULATING, g, p[0], p[1], theta_ref)
        assert abs(math.hypot(ex, ey) - exact) < 1e-12
    order = lambda e: math.log(e[0] / e[-1]) / math.log(lags[0] / lags[-1])  # noqa: E731
    assert 1.8 < order(errs[K.CEE_TANGENT]) < 2.2
    assert order(errs[K.CEE_KOREN]) > 2.8
    assert all(k < t for k, t in zip(errs[K.CEE_KOREN], errs[K.CEE_TANGENT]))


def test_static_estimates_stay_finite_at_a_cusp():
    g = contours.make("astroid", a=40.0).packed()
    for kind in (K.CEE_TANGENT, K.CEE_KOREN, K.CEE_OSCULATING):
        ex, ey = static_cee(kind, g, 39.9, 0.05, 0.0)  # the reference point is the cusp (40, 0)
        assert math.isfinite(ex) and math.isfinite(ey)


@pytest.mark.parametrize("curve", CURVES[1:], ids=lambda c: c.name)
def test_exact_contour_error_matches_the_global_distance_near_the_hints(curve):
    rng = np.random.default_rng(11)
    g = curve.packed()
    thetas = rng.uniform(0, 2 * math.pi, 200)
    pts = curve.point(thetas) + rng.normal(scale=0.3, size=(200, 2))
    want = curve.distance(pts)
    for (x, y), th, w in zip(pts, thetas, want):
        got, _ = exact_contour_error(g, leaf_table(curve), x, y, th, th + 0.01, th - 0.01)
        assert got >= w - 1e-12  # never below the true minimum
        # the three local starts lie near the foot point here, so they must find it
        if abs(got - w) > 1e-9:
            t_glob = curve.closest(np.array([[x, y]]))[0][0]
            assert abs(((t_glob - th + math.pi) % (2 * math.pi)) - math.pi) > 0.05, (got, w)


def test_newton_stays_finite_and_moving_at_the_astroid_cusps():
    curve = contours.make("astroid", a=40.0)
    g = curve.packed()
    C = ControllerConfig(newton=NewtonConfig(window_mm=0.0, dual_start=False)).pack(1.0)
    from contour_gym.kernels.estimators import newton_cee
    th = 0.0
    for m in range(4000):  # the point traces the contour across the cusps at theta = 0 and pi/2
        theta_ref = m * math.pi * 1e-4
        p = curve.point(theta_ref)
        r = curve.point(theta_ref)
        th, _, ex, ey, _ = newton_cee(g, C, p[0], p[1], th, 0.0, theta_ref, math.pi, r[0], r[1], NO_WINDOW)
        assert math.isfinite(th) and math.isfinite(ex) and math.isfinite(ey)
    assert abs(th - theta_ref) < 1e-3  # not stuck at a cusp while the reference moved on


def _window_arcs(curve, window_mm, thetas):
    """Arc length (mm, by quadrature) of the parameter span window_parameter gives, both ways."""
    from contour_gym.kernels.estimators import window_parameter
    arcs = []
    for theta in thetas:
        d1 = curve.derivative(theta)
        d2 = curve.second_derivative(theta)
        w = window_parameter(window_mm, d1[0], d1[1], d2[0], d2[1])
        for sign in (1.0, -1.0):
            t = np.linspace(theta, theta + sign * w, 2001)
            arcs.append(np.trapezoid(np.hypot(*curve.derivative(t).T), t) * sign)
    return np.array(arcs)


@pytest.mark.parametrize("name, small, large", [("astroid", {"a": 10.0}, {"a": 40.0}),
                                                ("hypocycloid", {"r": 2.0, "n": 7}, {"r": 8.0, "n": 7})])
def test_window_bounds_arc_length_not_parameter(name, small, large):
    """The window in mm means the same on a small and a large contour (the arc lengths it allows
    agree at the same parameters), never allows more arc length than the window (by quadrature),
    matches it within 2 % on smooth curves, and shrinks to no less than a fifth of it next to a
    cusp, where |r'| folds through 0."""
    thetas = np.linspace(0.0, 2 * math.pi, 181)[:-1] + 1e-3
    a_small = _window_arcs(contours.make(name, **small), 0.25, thetas)
    a_large = _window_arcs(contours.make(name, **large), 1.0, thetas)  # four times the size and window
    assert np.allclose(4.0 * a_small, a_large, rtol=1e-6)
    assert np.all((a_small > 0.2 * 0.25) & (a_small < 0.25 * (1 + 1e-4)))
    for smooth in (contours.make("circle", radius=10.0), contours.make("lemniscate", a=30.0)):
        assert np.allclose(_window_arcs(smooth, 0.25, thetas), 0.25, rtol=0.02)
    from contour_gym.kernels.estimators import window_parameter
    assert window_parameter(0.0, 1.0, 0.0, 0.0, 0.0) == 0.0  # 0 = no window


@pytest.mark.parametrize("name, params", [("astroid", {"a": 40.0}), ("hypocycloid", {"r": 4.0, "n": 7}),
                                          ("lemniscate", {"a": 30.0}), ("spline", {"points": [[0, 0], [25, -5], [40, 15], [20, 30], [-5, 25], [-15, 10]]})])
def test_pair_search_gives_both_points_their_global_distance(name, params):
    """The measured and the true position share one pass over the leaves; each result equals the
    branch-and-bound distance (contours.distance), also next to cusps and crossings, and the
    measured one equals the single-point search bit for bit."""
    from contour_gym.kernels.estimators import exact_contour_error_pair
    curve = contours.make(name, **params)
    g, leaves = curve.packed(), leaf_table(curve)
    rng = np.random.default_rng(1)
    theta = rng.uniform(0.0, 2 * math.pi, 400)
    p = curve.point(theta) + rng.normal(0.0, 0.05, (400, 2))  # up to a few tenths of a mm off
    q = p + rng.normal(0.0, 0.002, (400, 2))  # the true position: a few um from the measured one
    got_p, got_q = [], []
    for i in range(400):
        dp, tp, dq, tq = exact_contour_error_pair(g, leaves, p[i, 0], p[i, 1], q[i, 0], q[i, 1],
                                                  theta[i], theta[i] + 0.01, theta[i] - 0.01)
        single, _ = exact_contour_error(g, leaves, p[i, 0], p[i, 1], theta[i], theta[i] + 0.01, theta[i] - 0.01)
        assert dp == single
        got_p.append(dp)
        got_q.append(dq)
    np.testing.assert_allclose(got_p, curve.distance(p), atol=1e-9)
    np.testing.assert_allclose(got_q, curve.distance(q), atol=1e-9)


# ------------------------------------------------------------------ Remark 1's tangent line, the damped step, the warm start
def test_tangent_line_estimate_is_the_distance_to_the_tangent_at_the_reference_point_on_a_circle():
    """Remark 1's tangent-line estimate against its closed form: on a circle of radius R the tangent
    at r(phi) = R u (u = (cos phi, sin phi)) is the line {x : x.u = R}, so the foot of p on it is
    p - (p.u - R) u and the estimate is the vector -(p.u - R) u, of length |p.u - R|."""
    R = 7.5
    g = contours.make("circle", radius=R).packed()
    rng = np.random.default_rng(5)
    for _ in range(200):
        phi = rng.uniform(-math.pi, 3 * math.pi)
        p = rng.uniform(-2.0 * R, 2.0 * R, 2)
        u = np.array([math.cos(phi), math.sin(phi)])
        want = -(p @ u - R) * u
        ex, ey = static_cee(K.CEE_TANGENT, g, p[0], p[1], phi)
        np.testing.assert_allclose([ex, ey], want, rtol=0, atol=1e-12 * (1.0 + np.abs(p).max()))
        assert abs(math.hypot(ex, ey) - abs(p @ u - R)) < 1e-11
    # and the controller's "tangent" choice (a CEE or Fig. 12's monitor) is that estimate
    row = ControllerConfig(cee="tangent", monitor_cee="tangent").pack(1.0)
    assert row[K.C_CEE] == K.CEE_TANGENT and row[K.C_MON_CEE] == K.CEE_TANGENT


def _damped_newton_on_circle(R, p, theta, beta, n, full):
    """A plain damped Newton on J = |r(theta) - p|^2 / 2 for r = R (cos, sin), from the closed forms
    r' = R (-sin, cos), r'' = -r: theta <- theta - beta g / h, g = e.r', h = |r'|^2 (+ e.r'')."""
    out = []
    for _ in range(n):
        c, s = math.cos(theta), math.sin(theta)
        e = (R * c - p[0], R * s - p[1])
        grad = e[0] * (-R * s) + e[1] * (R * c)
        h = R * R + ((e[0] * (-R * c) + e[1] * (-R * s)) if full else 0.0)
        theta = theta - beta * grad / h
        out.append(theta)
    return out


@pytest.mark.parametrize("full", [False, True], ids=["approx", "full"])
@pytest.mark.parametrize("beta", [0.2, 0.45, 0.8])
def test_step_fraction_damps_each_newton_iteration_by_one_minus_beta(beta, full):
    """The kernel's iterations equal a plain-Python damped Newton step by step, and near the root
    the parameter error shrinks per iteration by (1 - beta) with the full Hessian (10) (there
    g / h = tan(theta - phi) on a circle) and by (1 - beta rho / R) with (11) (g / h =
    (rho / R) sin(theta - phi)), rho = |p|, phi its angle."""
    R, rho, phi = 10.0, 10.3, 0.8
    p = (rho * math.cos(phi), rho * math.sin(phi))
    g = contours.make("circle", radius=R).packed()
    start = phi + 2e-3
    ref = _damped_newton_on_circle(R, p, start, beta, 8, full)
    got = [newton_iterate(g, p[0], p[1], start, start, n, full, beta, 1e-12, 0.1, NO_WINDOW)[0] for n in range(1, 9)]
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)  # newton_iterate(n) ends at the n-th iterate
    errors = [start - phi] + [t - phi for t in ref]
    factor = (1.0 - beta) if full else (1.0 - beta * rho / R)
    for a, b in zip(errors[3:], errors[4:]):
        assert abs(b / a - factor) < 1e-5, (b / a, factor)


@pytest.mark.parametrize("warm_start", ["advance", "previous"])
def test_newton_cee_warm_start_option_starts_where_it_says(warm_start):
    """One sample of newton_cee with a packed NewtonConfig: its N damped steps start from
    theta_hat(m-1) + theta_dot tau_s ("advance") or theta_hat(m-1) (Remark 3, "previous")."""
    from contour_gym.kernels.estimators import newton_cee

    R, beta, n = 10.0, 0.45, 3
    curve = contours.make("circle", radius=R)
    g = curve.packed()
    cfg = ControllerConfig(newton=NewtonConfig(iterations=n, step_fraction=beta, warm_start=warm_start,
                                               window_mm=0.0, dual_start=False))
    C = cfg.pack(curve.speed_scale())
    theta_prev, theta_dot = 1.0, 40.0  # a large advance (4 mrad a sample) so the two starts differ clearly
    p = (10.1 * math.cos(1.01), 10.1 * math.sin(1.01))
    ref_theta = 1.005
    r = curve.point(ref_theta)
    th, _, ex, ey, _ = newton_cee(g, C, p[0], p[1], theta_prev, 0.0, ref_theta, theta_dot, r[0], r[1], NO_WINDOW)
    start = theta_prev + (theta_dot * K.TAU_S if warm_start == "advance" else 0.0)
    want = _damped_newton_on_circle(R, p, start, beta, n, False)[-1]
    assert abs(th - want) < 1e-14
    other = theta_prev + (0.0 if warm_start == "advance" else theta_dot * K.TAU_S)
    assert abs(th - _damped_newton_on_circle(R, p, other, beta, n, False)[-1]) > 1e-5


def test_circle_turn_stays_within_a_few_ulp_of_sin_and_cos():
    """Newton's iterates on a circle turn (cos, sin) instead of evaluating them: over ten turns of
    random size (all below and some above the series' limit) the pair stays within 4 ulp of libm's
    cos and sin of the end parameter, and a large turn evaluates afresh (exactly libm's)."""
    from contour_gym.kernels.estimators import TURN_SERIES_MAX, circle_turn
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(2000):
        theta = rng.uniform(-50.0, 50.0)
        c, s = math.cos(theta), math.sin(theta)
        for _ in range(10):
            new = theta + rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-17.0, -3.0)
            c, s = circle_turn(c, s, theta, new)
            theta = new
        for got, want in ((c, math.cos(theta)), (s, math.sin(theta))):
            worst = max(worst, abs(got - want) / np.spacing(1.0))  # ulp of the unit circle's scale
    assert worst <= 4.0, worst
    assert circle_turn(1.0, 0.0, 0.0, 2 * TURN_SERIES_MAX) == (math.cos(2e-3), math.sin(2e-3))
