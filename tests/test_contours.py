"""contour_gym.contours against independent truths: analytic formulas, finite differences,
a brute-force distance search, closed forms and the packed spline coefficients."""
import math
import pickle
import time

import numpy as np
import pytest

from contour_gym import contours as C

TWO_PI = 2.0 * np.pi
RNG = np.random.default_rng(20240601)

STAR = np.array([[(20 + 6 * math.cos(3 * a)) * math.cos(a), (20 + 6 * math.cos(3 * a)) * math.sin(a)]
                 for a in np.sort(RNG.uniform(0, TWO_PI, 9))])
ZIGZAG = np.array([[0.0, 0.0], [10.0, 6.0], [14.0, -3.0], [25.0, 2.0], [31.0, 12.0], [36.0, 0.0]])


def families():
    return {
        "circle": C.circle(12.0),
        "astroid": C.astroid(50.0),
        "lemniscate": C.lemniscate(40.0),
        "hypocycloid3": C.hypocycloid(6.0, 3),
        "hypocycloid5": C.hypocycloid(4.0, 5),
        "spline_closed": C.spline(STAR),
        "spline_open": C.spline(ZIGZAG, closed=False),
    }


FAMILIES = families()


# ------------------------------------------------------------------ independent curve formulas
def spline_xy(row, t):
    """Evaluate a packed spline row with plain numpy (layout of kernels/geometry.py)."""
    S = int(row[3])
    knots = row[4:5 + S]
    coef = row[5 + S:5 + S + 8 * S].reshape(S, 8)
    if row[1] > 0.5:
        t = np.mod(t, TWO_PI)
    j = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, S - 1)
    u = t - knots[j]
    c = coef[j]
    x = c[:, 0] + u * (c[:, 1] + u * (c[:, 2] + u * c[:, 3]))
    y = c[:, 4] + u * (c[:, 5] + u * (c[:, 6] + u * c[:, 7]))
    return np.stack([x, y], axis=-1)


def truth_xy(c, t):
    """r(t) from the family's textbook formula (mm)."""
    t = np.asarray(t, dtype=float)
    if isinstance(c, C.Circle):
        return np.stack([c.radius * np.cos(t), c.radius * np.sin(t)], -1)
    if isinstance(c, C.Astroid):
        return np.stack([c.a * np.cos(t) ** 3, c.a * np.sin(t) ** 3], -1)
    if isinstance(c, C.Hypocycloid):
        r, m = c.r, c.n - 1
        return np.stack([r * (m * np.cos(t) + np.cos(m * t)), r * (m * np.sin(t) - np.sin(m * t))], -1)
    if isinstance(c, C.Lemniscate):
        den = 1 + np.sin(t) ** 2
        return np.stack([c.a * np.cos(t) / den, c.a * np.sin(t) * np.cos(t) / den], -1)
    return spline_xy(c.packed(), t)


def brute_distance(c, pts, n=120000, chunk=16):
    """Global min distance by dense sampling (n per pass, cusps and the lemniscate
    crossing on the grid) plus a golden-section refinement of every sample-local minimum."""
    closed = c.closed
    t = np.linspace(0.0, TWO_PI, n, endpoint=not closed)
    xy = truth_xy(c, t)
    h = t[1] - t[0]
    best = np.empty(len(pts))
    for s in range(0, len(pts), chunk):
        p = pts[s:s + chunk]
        d2 = (xy[None, :, 0] - p[:, None, 0]) ** 2 + (xy[None, :, 1] - p[:, None, 1]) ** 2
        best[s:s + chunk] = d2.min(axis=1)
        if closed:
            left, right = np.roll(d2, 1, axis=1), np.roll(d2, -1, axis=1)
        else:
            left = np.concatenate([np.full((len(p), 1), np.inf), d2[:, :-1]], axis=1)
            right = np.concatenate([d2[:, 1:], np.full((len(p), 1), np.inf)], axis=1)
        ip, it = np.nonzero((d2 < left) & (d2 <= right))
        lo, hi = t[it] - h, t[it] + h
        if not closed:
            lo, hi = np.maximum(lo, 0.0), np.minimum(hi, TWO_PI)
        q = p[ip]

        def J(tt):
            r = truth_xy(c, tt)
            return (r[:, 0] - q[:, 0]) ** 2 + (r[:, 1] - q[:, 1]) ** 2

        g = (math.sqrt(5) - 1) / 2
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1, f2 = J(x1), J(x2)
        for _ in range(70):
            left_better = f1 < f2
            hi = np.where(left_better, x2, hi)
            lo = np.where(left_better, lo, x1)
            x2n = np.where(left_better, x1, lo + g * (hi - lo))
            x1n = np.where(left_better, hi - g * (hi - lo), x2)
            f2n = np.where(left_better, f1, np.nan)
            f1n = np.where(left_better, np.nan, f2)
            x1, x2 = x1n, x2n
            need1, need2 = np.isnan(f1n), np.isnan(f2n)
            f1n[need1] = J(x1)[need1]
            f2n[need2] = J(x2)[need2]
            f1, f2 = f1n, f2n
        np.minimum.at(best[s:s + chunk], ip, np.minimum(f1, f2))
    return np.sqrt(best)


def sample_points(c, k=80):
    """Random points around the curve, far away points, and curve points."""
    xy = truth_xy(c, np.linspace(0, TWO_PI, 2001))
    lo, hi = xy.min(0), xy.max(0)
    span = hi - lo
    pts = [RNG.uniform(lo - 0.5 * span, hi + 0.5 * span, (k, 2))]
    ang = RNG.uniform(0, TWO_PI, 6)
    pts.append(1e3 * np.stack([np.cos(ang), np.sin(ang)], 1))
    on = truth_xy(c, RNG.uniform(0, TWO_PI, 6))
    pts.append(on)
    pts.append(on + RNG.normal(scale=1e-4, size=on.shape))
    return np.concatenate(pts)


def near(centre, scales=(1e-3, 1e-5), k=6):
    out = [np.asarray(centre, float)[None, :]]
    for s in scales:
        ang = RNG.uniform(0, TWO_PI, k)
        out.append(centre + s * np.stack([np.cos(ang), np.sin(ang)], 1) * RNG.uniform(0.1, 1, (k, 1)))
    return np.concatenate(out)


def special_points(name, c):
    if name in ("astroid", "hypocycloid3", "hypocycloid5"):
        n = c.n
        cusps = truth_xy(c, TWO_PI * np.arange(n) / n)
        # exact cusps, points within 1e-3 / 1e-5 mm, and points on the cusps' axes inside
        axis = cusps[:, None, :] * np.array([0.999, 0.99999, 1.001])[None, :, None]
        return np.concatenate([near(q) for q in cusps] + [axis.reshape(-1, 2), [[0.0, 0.0]]])
    if name == "lemniscate":
        return np.concatenate([near([0.0, 0.0], (1e-3, 1e-6, 1.0)), [[1e-3, 0.0], [0.0, 1e-3]]])
    if name == "circle":
        return near([0.0, 0.0], (1e-3, 1e-6))[1:]  # the exact centre is a closed-form test
    if name == "spline_open":
        ends = truth_xy(c, np.array([0.0, TWO_PI]))
        return np.concatenate([near(e, (1e-3, 5.0)) for e in ends] + [[[-20.0, -3.0], [60.0, -2.0]]])
    knots = C.from_packed(c.packed()).knots
    return truth_xy(c, knots[:-1]) + 0.01


# ------------------------------------------------------------------ evaluation
@pytest.mark.parametrize("name", FAMILIES)
def test_point_matches_formula_and_shapes(name):
    c = FAMILIES[name]
    t = RNG.uniform(-7, 14, 40) if c.closed else RNG.uniform(0, TWO_PI, 40)
    np.testing.assert_allclose(c.point(t), truth_xy(c, t), rtol=0, atol=1e-12 * 60)
    assert c.point(0.3).shape == (2,) and c.derivative(0.3).shape == (2,)
    assert c.second_derivative(t).shape == (40, 2)
    assert c.period == TWO_PI


@pytest.mark.parametrize("name", FAMILIES)
def test_derivatives_against_central_differences(name):
    c = FAMILIES[name]
    t = RNG.uniform(0.01, TWO_PI - 0.01, 60)
    if isinstance(c, C.Spline):  # keep the stencil inside one cubic piece (r''' jumps at knots)
        k = c.knots
        t = t[np.min(np.abs(t[:, None] - k[None, :]), axis=1) > 1e-3]
    h = 1e-5
    fd1 = (truth_xy(c, t + h) - truth_xy(c, t - h)) / (2 * h)
    fd2 = (truth_xy(c, t + h) - 2 * truth_xy(c, t) + truth_xy(c, t - h)) / h ** 2
    s1 = np.abs(c.derivative(t)).max()
    s2 = np.abs(c.second_derivative(t)).max()
    np.testing.assert_allclose(c.derivative(t), fd1, rtol=0, atol=1e-7 * s1)
    np.testing.assert_allclose(c.second_derivative(t), fd2, rtol=0, atol=2e-4 * s2)
    fd2b = (c.derivative(t + h) - c.derivative(t - h)) / (2 * h)
    np.testing.assert_allclose(c.second_derivative(t), fd2b, rtol=0, atol=1e-7 * s2)


def test_astroid_is_cos3_sin3_and_hypocycloid_quarter():
    a = 37.5
    t = np.linspace(-1, 7, 101)
    ast = C.astroid(a)
    np.testing.assert_allclose(ast.point(t), np.stack([a * np.cos(t) ** 3, a * np.sin(t) ** 3], 1),
                               rtol=0, atol=1e-13)
    hyp = C.hypocycloid(a / 4, 4)
    np.testing.assert_array_equal(ast.packed(), hyp.packed())
    np.testing.assert_array_equal(ast.point(t), hyp.point(t))
    assert ast.describe() == {"name": "astroid", "params": {"a": a}}


def test_curvature():
    R = 7.0
    np.testing.assert_allclose(C.circle(R).curvature(np.linspace(0, 6, 7)), 1 / R, rtol=1e-14)
    lem = C.lemniscate(40.0)
    assert abs(lem.curvature(0.0)) == pytest.approx(3 / 40.0, rel=1e-12)  # kappa = 3 rho / a^2
    assert C.astroid(10.0).curvature(0.0) == np.inf  # r' = 0 exactly at the cusp
    assert abs(C.astroid(10.0).curvature(1e-9)) > 1e7


# ------------------------------------------------------------------ distance
@pytest.mark.parametrize("name", FAMILIES)
def test_distance_against_brute_force(name):
    c = FAMILIES[name]
    pts = np.concatenate([sample_points(c), special_points(name, c)])
    truth = brute_distance(c, pts)
    theta, d = c.closest(pts)
    err = np.abs(d - truth)
    assert err.max() <= 1e-9, (pts[np.argmax(err)], d[np.argmax(err)], truth[np.argmax(err)])
    np.testing.assert_array_equal(c.distance(pts), d)
    # theta is where the distance is attained
    np.testing.assert_allclose(np.hypot(*(c.point(theta) - pts).T), d, rtol=0, atol=1e-11)
    assert np.all((theta >= 0) & (theta < TWO_PI) if c.closed else (theta >= 0) & (theta <= TWO_PI))


def test_distance_circle_closed_form():
    R = 9.0
    c = C.circle(R)
    p = RNG.uniform(-30, 30, (500, 2))
    np.testing.assert_allclose(c.distance(p), np.abs(np.hypot(*p.T) - R), rtol=0, atol=1e-12)
    t, d = c.closest([0.0, 0.0])
    assert d == R and 0 <= t < TWO_PI
    t, d = c.closest([0.0, -2.0])
    assert t == pytest.approx(1.5 * np.pi) and d == pytest.approx(R - 2)


def astroid_axis_distance(a, x0):
    """Closed form for (x0, 0), |x0| <= a: critical points t = 0, pi/2, pi and
    cos t = (x + sqrt(x^2 + 8 a^2)) / (4 a) with x = |x0|; beyond the cusp |x0| - a."""
    x = abs(x0)
    if x >= a:
        return x - a
    cand = [a - x, math.hypot(x, a), x + a]
    cs = (x + math.sqrt(x * x + 8 * a * a)) / (4 * a)
    s = math.sqrt(1 - cs * cs)
    cand.append(math.hypot(x - a * cs ** 3, a * s ** 3))
    return min(cand)


def test_distance_astroid_axes_closed_form():
    a = 50.0
    c = C.astroid(a)
    xs = np.concatenate([np.linspace(-80, 80, 161), [0.0, 1e-9, a - 1e-6, a + 1e-6]])
    want = np.array([astroid_axis_distance(a, x) for x in xs])
    np.testing.assert_allclose(c.distance(np.stack([xs, 0 * xs], 1)), want, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c.distance(np.stack([0 * xs, xs], 1)), want, rtol=0, atol=1e-9)
    assert c.distance([0.0, 0.0]) == pytest.approx(a / 2, abs=1e-12)
    assert c.distance([a, 0.0]) <= 1e-12


def test_distance_throughput_astroid():
    c = C.astroid(50.0)
    p = RNG.uniform(-80, 80, (20000, 2))
    c.distance(p[:10])
    t0 = time.perf_counter()
    c.distance(p)
    assert time.perf_counter() - t0 < 1.0


def test_distance_rejects_bad_points():
    c = C.astroid(5.0)
    with pytest.raises(ValueError, match="shape"):
        c.distance(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        c.distance([[np.nan, 0.0]])
    assert np.shape(c.distance([1.0, 2.0])) == ()


# ------------------------------------------------------------------ splines
def pieces(c):
    row = c.packed()
    S = int(row[3])
    return row[4:5 + S], row[5 + S:5 + S + 8 * S].reshape(S, 8)


def ends(coef, h):
    """(value, first, second derivative) of each piece at u = 0 and u = h, per axis."""
    def at(u):
        out = []
        for o in (0, 4):
            c0, c1, c2, c3 = (coef[:, o + i] for i in range(4))
            out.append(np.stack([c0 + u * (c1 + u * (c2 + u * c3)), c1 + u * (2 * c2 + 3 * u * c3),
                                 2 * c2 + 6 * u * c3], 1))
        return np.stack(out, 2)  # (S, 3 orders, 2 axes)
    return at(0.0), at(h)


def test_closed_spline_interpolates_c2_and_periodic():
    c = C.spline(STAR)
    knots, coef = pieces(c)
    assert knots[0] == 0.0 and knots[-1] == TWO_PI
    chords = np.hypot(*(np.roll(STAR, -1, 0) - STAR).T)
    np.testing.assert_allclose(np.diff(knots), TWO_PI * chords / chords.sum(), rtol=1e-12)
    np.testing.assert_allclose(c.point(knots[:-1]), STAR, rtol=0, atol=1e-12)
    start, end = ends(coef, np.diff(knots))
    scale = np.abs(start).max(axis=(0, 2))
    # piece j's end equals piece j+1's start in value, r' and r'' -- including the seam
    jump = np.abs(end - np.roll(start, -1, axis=0)).max(axis=(0, 2))
    assert np.all(jump <= 1e-11 * scale), jump
    t = RNG.uniform(0, TWO_PI, 50)
    np.testing.assert_allclose(c.point(t + TWO_PI), c.point(t), rtol=0, atol=1e-11)
    np.testing.assert_allclose(c.second_derivative(t - TWO_PI), c.second_derivative(t), rtol=0, atol=1e-9)


def test_open_spline_interpolates_natural_ends():
    c = C.spline(ZIGZAG, closed=False)
    knots, coef = pieces(c)
    assert not c.closed and len(coef) == len(ZIGZAG) - 1
    np.testing.assert_allclose(c.point(knots), ZIGZAG, rtol=0, atol=1e-12)
    start, end = ends(coef, np.diff(knots))
    jump = np.abs(end[:-1] - start[1:]).max(axis=(0, 2))
    assert np.all(jump <= 1e-11 * np.abs(start).max(axis=(0, 2)))
    np.testing.assert_allclose(c.second_derivative(np.array([0.0, TWO_PI])), 0.0, atol=1e-11)
    assert c.describe() == {"name": "spline", "params": {"points": ZIGZAG.tolist(), "closed": False}}


def test_closed_spline_drops_duplicate_closing_point():
    a = C.spline(np.vstack([STAR, STAR[:1]]))
    assert a == C.spline(STAR)
    np.testing.assert_array_equal(a.packed(), C.spline(STAR).packed())


# ------------------------------------------------------------------ length / speed
def test_lengths():
    assert C.circle(7.5).length() == pytest.approx(TWO_PI * 7.5, rel=1e-9)
    assert C.astroid(50.0).length() == pytest.approx(300.0, rel=1e-9)
    assert C.hypocycloid(3.0, 5).length() == pytest.approx(8 * 3.0 * 4, rel=1e-9)
    agm_a, agm_b = 1.0, math.sqrt(2.0)
    for _ in range(8):
        agm_a, agm_b = (agm_a + agm_b) / 2, math.sqrt(agm_a * agm_b)
    lemniscate_constant = math.pi / agm_a  # varpi; the Bernoulli lemniscate's length is 2 varpi a
    assert C.lemniscate(40.0).length() == pytest.approx(2 * lemniscate_constant * 40.0, rel=1e-9)
    for c in (FAMILIES["spline_closed"], FAMILIES["spline_open"]):
        t = np.linspace(0, TWO_PI, 1_000_001)
        xy = truth_xy(c, t)
        poly = np.hypot(*np.diff(xy, axis=0).T).sum()
        assert c.length() == pytest.approx(poly, rel=1e-9)


@pytest.mark.parametrize("name", FAMILIES)
def test_max_speed(name):
    c = FAMILIES[name]
    t = np.linspace(0, TWO_PI, 400001)
    sampled = np.hypot(*c.derivative(t).T).max()
    assert sampled <= c.max_speed_per_rad() * (1 + 1e-12)
    assert c.max_speed_per_rad() <= sampled * (1 + 1e-6)


# ------------------------------------------------------------------ validation
BAD = [
    (lambda v: C.circle(v), "radius", [0.0, -1.0, float("nan"), float("inf"), "3", True]),
    (lambda v: C.astroid(v), "a", [0, -2.5, float("nan")]),
    (lambda v: C.lemniscate(v), "a", [-1e-3, float("-inf")]),
    (lambda v: C.hypocycloid(v, 3), "r", [0.0, float("nan")]),
    (lambda v: C.hypocycloid(1.0, v), "n", [2, 3.5, 0, -4, True, "4"]),
]


@pytest.mark.parametrize("build, field, value", [(b, f, v) for b, f, vs in BAD for v in vs])
def test_bad_scalars_raise(build, field, value):
    with pytest.raises(ValueError) as e:
        build(value)
    msg = str(e.value)
    assert field in msg and repr(value) in msg, msg


@pytest.mark.parametrize("points, closed, needle", [
    (STAR[:3], True, "m = 3"),
    (np.vstack([STAR[:3], STAR[:1]]), True, "m = 3"),  # closing duplicate dropped -> 3 left
    (ZIGZAG[:3], False, "m = 3"),
    (np.zeros((5, 3)), True, "(5, 3)"),
    (np.arange(8.0), True, "(8,)"),
    (np.vstack([STAR[:4], [[np.nan, 1.0]]]), True, "nan"),
    (np.vstack([ZIGZAG[:3], ZIGZAG[2:3], ZIGZAG[3:]]), False, str(ZIGZAG[2].tolist())),
    (np.vstack([ZIGZAG[:3], ZIGZAG[2:3], ZIGZAG[3:]]), True, str(ZIGZAG[2].tolist())),
])
def test_bad_spline_raises(points, closed, needle):
    with pytest.raises(ValueError) as e:
        C.spline(points, closed=closed)
    msg = str(e.value)
    assert "points" in msg and needle in msg, msg


def test_bad_spline_closed_flag_and_ragged():
    with pytest.raises(ValueError, match="closed.*'yes'"):
        C.spline(STAR, closed="yes")
    with pytest.raises(ValueError, match="points"):
        C.spline([[0, 1], [2]])


def test_make_and_unknown_name():
    assert C.make("circle", radius=3.0) == C.circle(3.0)
    assert C.make("astroid", a=4.0) == C.astroid(4.0)
    assert C.make("lemniscate", a=4.0) == C.lemniscate(4.0)
    assert C.make("hypocycloid", r=1.0, n=5) == C.hypocycloid(1.0, 5)
    assert C.make("spline", points=ZIGZAG, closed=False) == C.spline(ZIGZAG, False)
    with pytest.raises(ValueError) as e:
        C.make("ellipse", a=1.0)
    for known in ("circle", "astroid", "lemniscate", "hypocycloid", "spline", "ellipse"):
        assert known in str(e.value)
    with pytest.raises(ValueError, match="radius"):
        C.make("circle", r=1.0)


# ------------------------------------------------------------------ packing
@pytest.mark.parametrize("name", FAMILIES)
def test_packed_round_trip(name):
    c = FAMILIES[name]
    row = c.packed()
    assert row.dtype == np.float64 and row.ndim == 1
    back = C.from_packed(row)
    np.testing.assert_array_equal(back.packed(), row)
    np.testing.assert_array_equal(C.from_packed(np.concatenate([row, np.zeros(7)])).packed(), row)
    assert back == c and back.describe() == c.describe() or isinstance(c, C.Spline) and not c.closed
    assert pickle.loads(pickle.dumps(c)) == c
    t = np.linspace(0, TWO_PI, 33)
    np.testing.assert_array_equal(back.point(t), c.point(t))


def test_from_packed_hypocycloid_four_is_astroid_and_bad_rows():
    back = C.from_packed(C.hypocycloid(2.5, 4).packed())
    assert isinstance(back, C.Astroid) and back.a == 10.0
    with pytest.raises(ValueError, match="kind"):
        C.from_packed([9.0, 1.0, TWO_PI, 1.0])
    with pytest.raises(ValueError):
        C.from_packed([0.0, 1.0])


def test_the_banded_spline_solve_equals_a_dense_solve():
    from contour_gym.contours.spline import cyclic_tridiagonal_solve, tridiagonal_solve

    rng = np.random.default_rng(11)
    for n in (3, 4, 9, 60):
        lower, upper = rng.uniform(0.1, 2, n), rng.uniform(0.1, 2, n)
        diag = lower + upper + rng.uniform(0.1, 1, n)  # strictly dominant, as the spline's rows are
        rhs = rng.normal(size=(n, 2))
        cyclic = np.diag(diag) + np.diag(lower[1:], -1) + np.diag(upper[:-1], 1)
        cyclic[0, -1], cyclic[-1, 0] = lower[0], upper[-1]
        np.testing.assert_allclose(cyclic_tridiagonal_solve(lower, diag, upper, rhs),
                                   np.linalg.solve(cyclic, rhs), rtol=0, atol=1e-12)
        plain = np.diag(diag) + np.diag(lower[1:], -1) + np.diag(upper[:-1], 1)
        np.testing.assert_allclose(tridiagonal_solve(lower, diag, upper, rhs), np.linalg.solve(plain, rhs),
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("closed", [True, False])
def test_a_spline_of_20000_points_fits_and_passes_through_them(closed):
    t = np.linspace(0, 2 * np.pi, 20000, endpoint=not closed)
    pts = np.c_[30 * np.cos(t) + np.sin(7 * t), 20 * np.sin(t)]
    s = C.spline(pts, closed=closed)  # a dense solve would need 3.2 GB here
    knots = s.knots
    np.testing.assert_allclose(s.point(knots[:-1]), pts[: len(knots) - 1], atol=1e-9)
    # C2 at an interior knot: r'' from either side's cubic
    k = knots[5000]
    left, right = s._eval(np.nextafter(k, 0)), s._eval(k)
    np.testing.assert_allclose(left[4:6], right[4:6], rtol=1e-6, atol=1e-9)


def test_degenerate_spline_points_and_huge_curves_are_refused_by_name():
    with pytest.raises(ValueError, match=r"rows 2 and 3 .* 1e-18 mm apart, less than 1e-09 of the polygon"):
        C.make("spline", points=[(0, 0), (0, 1), (0, 1e-18), (0, 0)], closed=False)
    with pytest.raises(ValueError, match=r"m = 100001 rows; at most 100000"):
        C.spline(np.c_[np.arange(100001.0), np.zeros(100001)], closed=False)
    with pytest.raises(ValueError, match=r"n must be an integer in \[3, 1000\]"):
        C.make("hypocycloid", r=1.0, n=10 ** 9)
