"""Toolpaths (lines, arcs, corner blends) against independent truths: r, r', r'' of lines and
arcs written out by hand, the exact distance against a brute force of its own (closed-form
distance to a segment and to an arc, the roots of a degree-9 polynomial for a quintic
blend), blends within their tolerance and C2 at every join, and G-code programs."""
import math

import numpy as np
import pytest

from contour_gym import contours as C
from contour_gym.contours.pieces import piece_eval
from contour_gym.kernels.geometry import PIECE_ARC, PIECE_LINE, PIECE_QUINTIC

TWO_PI = 2.0 * math.pi

# a slot: a line, a half circle (ccw, centre (20, 5), radius 5), a line back, a cw quarter arc
SLOT = [
    {"type": "line", "start": [0, 0], "end": [20, 0]},
    {"type": "arc", "start": [20, 0], "end": [20, 10], "centre": [20, 5], "ccw": True},
    {"type": "line", "start": [20, 10], "end": [5, 10]},
    {"type": "arc", "start": [5, 10], "end": [0, 5], "centre": [5, 5], "ccw": True},
]


def test_lines_and_arcs_against_analytic_r_and_derivatives():
    path = C.toolpath(SLOT, blend_tolerance=0.0)
    # programmed lengths 20, 5 pi, 15, 2.5 pi; theta proportional to arc length
    L = 35.0 + 7.5 * math.pi
    assert path.length() == pytest.approx(L, rel=1e-12)
    V = L / TWO_PI  # |r'| on every piece, mm/rad
    t1, t2, t3 = TWO_PI * 20 / L, TWO_PI * (20 + 5 * math.pi) / L, TWO_PI * (35 + 5 * math.pi) / L
    # on the first line, theta = 0.3 t1: (0.3 * 20, 0), r' = (V, 0), r'' = 0
    e = path._eval(0.3 * t1)
    np.testing.assert_allclose(e, [6.0, 0.0, V, 0.0, 0.0, 0.0], atol=1e-12)
    # on the half circle at a quarter of its sweep: angle -pi/2 + pi/4 from (20, 5)
    t = t1 + 0.25 * (t2 - t1)
    phi, w = -math.pi / 2 + math.pi / 4, V / 5.0
    expected = [20 + 5 * math.cos(phi), 5 + 5 * math.sin(phi), -5 * w * math.sin(phi), 5 * w * math.cos(phi),
                -5 * w * w * math.cos(phi), -5 * w * w * math.sin(phi)]
    np.testing.assert_allclose(path._eval(t), expected, atol=1e-12)
    # on the line back, half way: (12.5, 10), r' = (-V, 0)
    np.testing.assert_allclose(path._eval(0.5 * (t2 + t3)), [12.5, 10.0, -V, 0.0, 0.0, 0.0], atol=1e-12)
    # the end: the quarter arc ends at (0, 5)
    np.testing.assert_allclose(path.point(TWO_PI), [0.0, 5.0], atol=1e-12)
    assert path.max_speed_per_rad() == pytest.approx(V, rel=1e-12)


def test_a_full_circle_and_a_clockwise_arc():
    full = C.toolpath([{"type": "arc", "start": [3, 0], "end": [3, 0], "centre": [0, 0], "ccw": True}], 0.0)
    circle = C.circle(3.0)
    theta = np.linspace(0, TWO_PI, 7)
    np.testing.assert_allclose(full._eval(theta), circle._eval(theta), atol=1e-12)
    cw = C.toolpath([{"type": "arc", "start": [0, 1], "end": [1, 0], "centre": [0, 0], "ccw": False}], 0.0)
    # a clockwise quarter from (0, 1) to (1, 0): half way at 45 degrees, r' pointing down-right
    x, y, dx, dy, _, _ = cw._eval(math.pi)
    s = math.sqrt(0.5)
    assert (x, y) == pytest.approx((s, s), abs=1e-12)
    assert dx > 0 and dy < 0 and math.hypot(dx, dy) == pytest.approx((math.pi / 2) / TWO_PI, rel=1e-12)


# ----------------------------------------------------------------------------- brute force
def _segment_distance(p, a, b):
    ab = (b[0] - a[0], b[1] - a[1])
    s = ((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / (ab[0] ** 2 + ab[1] ** 2)
    s = min(1.0, max(0.0, s))
    return math.hypot(a[0] + s * ab[0] - p[0], a[1] + s * ab[1] - p[1])


def _arc_distance(p, centre, radius, a0, sweep):
    ends = [(centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a)) for a in (a0, a0 + sweep)]
    best = min(math.dist(p, e) for e in ends)
    ang = math.atan2(p[1] - centre[1], p[0] - centre[0])
    along = (ang - a0) % TWO_PI if sweep > 0 else (a0 - ang) % TWO_PI
    if along <= abs(sweep) and math.dist(p, centre) > 0:
        best = min(best, abs(math.dist(p, centre) - radius))
    if math.dist(p, centre) == 0:
        best = min(best, radius)
    return best


def _quintic_distance(p, coef, h):
    a = np.array(coef[:6])
    b = np.array(coef[6:])
    a = a.copy()
    b = b.copy()
    a[0] -= p[0]
    b[0] -= p[1]
    # d/du |r - p|^2 / 2 = (r - p).r', a degree-9 polynomial: its real roots in [0, h] and the ends
    px, py = np.polynomial.Polynomial(a), np.polynomial.Polynomial(b)
    g = px * px.deriv() + py * py.deriv()
    dg = g.deriv()
    cand = [0.0, h]
    for r in g.roots():
        if abs(r.imag) < 1e-6 * max(1.0, h) and -1e-6 <= r.real <= h + 1e-6:
            u = r.real
            for _ in range(5):  # the roots of a degree-9 polynomial, polished by Newton
                if dg(u) != 0:
                    u -= g(u) / dg(u)
            cand.append(min(h, max(0.0, u)))
    return min(math.hypot(px(u), py(u)) for u in cand)


def brute_distance(path, p):
    best = math.inf
    for piece in path.packed_pieces:
        c, h = piece.coef, piece.t1 - piece.t0
        if piece.kind == PIECE_LINE:
            d = _segment_distance(p, (c[0], c[1]), (c[0] + c[2] * h, c[1] + c[3] * h))
        elif piece.kind == PIECE_ARC:
            d = _arc_distance(p, (c[0], c[1]), c[2], c[3], c[4] * h)
        else:
            assert piece.kind == PIECE_QUINTIC
            d = _quintic_distance(p, c, h)
        best = min(best, d)
    return best


def random_toolpath(rng, n_pieces):
    """Random lines and arcs, each starting where the last ended."""
    pieces, at = [], np.zeros(2)
    heading = rng.uniform(0, TWO_PI)
    for _ in range(n_pieces):
        if rng.random() < 0.5:
            heading += rng.uniform(-2.5, 2.5)
            end = at + rng.uniform(1, 15) * np.array([math.cos(heading), math.sin(heading)])
            pieces.append({"type": "line", "start": at.tolist(), "end": end.tolist()})
        else:
            radius = rng.uniform(0.5, 10)
            ccw = bool(rng.random() < 0.5)
            side = 1 if ccw else -1
            normal = side * np.array([-math.sin(heading), math.cos(heading)])
            centre = at + radius * rng.choice([1, -1]) * normal
            a0 = math.atan2(*(at - centre)[::-1])
            sweep = side * rng.uniform(0.2, 5.5)
            end = centre + radius * np.array([math.cos(a0 + sweep), math.sin(a0 + sweep)])
            pieces.append({"type": "arc", "start": at.tolist(), "end": end.tolist(), "centre": centre.tolist(),
                           "ccw": ccw})
            heading = a0 + sweep + side * math.pi / 2
        at = np.array(pieces[-1]["end"])
    return pieces


@pytest.mark.parametrize("tolerance", [0.0, 0.01, 0.2])
def test_distance_equals_a_brute_force_of_its_own(tolerance):
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(6):
        path = C.toolpath(random_toolpath(rng, int(rng.integers(2, 7))), tolerance)
        # points near every corner, on the path, near arc centres, and anywhere around
        breaks = path._breaks()
        near = path.point(breaks) + rng.normal(0, 0.05, (len(breaks), 2))
        on = path.point(rng.uniform(0, TWO_PI, 10))
        centres = [dict(p)["centre"] for p in path.pieces if dict(p)["type"] == "arc"]
        centres = np.array(centres).reshape(-1, 2) + rng.normal(0, 1e-3, (len(centres), 2))
        lo, hi = path.point(np.linspace(0, TWO_PI, 200)).min(0) - 5, path.point(np.linspace(0, TWO_PI, 200)).max(0) + 5
        anywhere = rng.uniform(lo, hi, (10, 2))
        pts = np.vstack([near, on, centres, anywhere])
        got = path.distance(pts)
        for p, d in zip(pts, got):
            assert d == pytest.approx(brute_distance(path, p), abs=1e-9)
            checked += 1
    assert checked > 150


# ----------------------------------------------------------------------------- blends
def _joins(path):
    return [p.t1 for p in path.packed_pieces[:-1]]


@pytest.mark.parametrize("tolerance", [0.001, 0.01, 0.1])
def test_blends_stay_within_the_tolerance_and_are_c2(tolerance):
    rng = np.random.default_rng(3)
    for pieces in [random_toolpath(rng, 6) for _ in range(4)] + [SLOT]:
        path = C.toolpath(pieces, tolerance)
        blends = [p for p in path.packed_pieces if p.kind == PIECE_QUINTIC]
        assert blends, "a random path has corners"
        for b in blends:
            pts = path.point(np.linspace(b.t0, b.t1, 2001))
            assert path.programmed.distance(pts).max() <= tolerance
        speed = path.length() / TWO_PI
        pieces = path.packed_pieces
        # a corner within 2 degrees of a reversal is an exact stop, not a blend: only r is continuous there
        stops = {j.theta for j in path.joins if j.kind == "reversal"}
        for left, right in zip(pieces[:-1], pieces[1:]):
            # each side's own piece at the join: its one-sided r, r', r''
            t = left.t1
            a, b = piece_eval(left, t)[0], piece_eval(right, t)[0]
            np.testing.assert_allclose(a[:2], b[:2], rtol=0, atol=1e-9 * speed)
            if t in stops:
                continue
            np.testing.assert_allclose(a[2:4], b[2:4], rtol=0, atol=1e-9 * speed)
            np.testing.assert_allclose(a[4:6], b[4:6], rtol=0, atol=1e-7 * max(speed, np.abs(a[4:6]).max()))
        # and through the whole path's evaluation just either side of each join
        for t in _joins(path):
            if t in stops:
                continue
            e = path._eval(np.array([np.nextafter(t, -1.0), t]))
            np.testing.assert_allclose(e[0, :4], e[1, :4], rtol=0, atol=1e-9 * speed)


def test_zero_tolerance_keeps_the_corners_sharp_and_programmed_is_the_sharp_path():
    sharp = C.polyline([[0, 0], [10, 0], [10, 10]], blend_tolerance=0.0)
    assert [p.kind for p in sharp.packed_pieces] == [PIECE_LINE, PIECE_LINE]
    assert sharp.programmed is sharp
    blended = C.polyline([[0, 0], [10, 0], [10, 10]])
    assert [p.kind for p in blended.packed_pieces] == [PIECE_LINE, PIECE_QUINTIC, PIECE_LINE]
    assert blended.programmed.packed().tolist() == sharp.packed().tolist()
    # the blend passes within 10 um of the sharp corner point (10, 0) itself (98 % of it, the
    # bisection's margin), and so within 10 um / sqrt(2) of the programmed legs
    assert 0.98 * 0.01 * 0.99 < blended.distance([10.0, 0.0]) <= 0.01
    blend = blended.packed_pieces[1]
    pts = blended.point(np.linspace(blend.t0, blend.t1, 2001))
    assert blended.programmed.distance(pts).max() <= 0.01 / math.sqrt(2) * 1.001
    assert sharp.distance([10.0, 0.0]) == 0.0


def test_a_straight_join_and_a_tangent_arc_get_what_they_need():
    # two collinear lines join smoothly: no blend
    straight = C.polyline([[0, 0], [5, 0], [10, 0]])
    assert [p.kind for p in straight.packed_pieces] == [PIECE_LINE, PIECE_LINE]
    # a line into a tangent arc: r' is continuous, r'' jumps, so it is blended too
    tangent = C.toolpath(SLOT[:2])
    assert [p.kind for p in tangent.packed_pieces] == [PIECE_LINE, PIECE_QUINTIC, PIECE_ARC]


def test_bad_pieces_get_clear_errors():
    with pytest.raises(ValueError, match=r"pieces\[1\] starts at \[11.0, 0.0\], 1 mm from the end"):
        C.toolpath([{"type": "line", "start": [0, 0], "end": [10, 0]},
                    {"type": "line", "start": [11, 0], "end": [20, 0]}])
    with pytest.raises(ValueError, match=r"pieces\[0\] = .* must be a dict with type 'line' or 'arc'"):
        C.toolpath([{"type": "spiral"}])
    with pytest.raises(ValueError, match=r"pieces\[0\] ends 1 mm off its circle"):
        C.toolpath([{"type": "arc", "start": [1, 0], "end": [0, 2], "centre": [0, 0], "ccw": True}])
    with pytest.raises(ValueError, match="blend_tolerance = -1 must be a number in"):
        C.polyline([[0, 0], [1, 0]], blend_tolerance=-1)
    with pytest.raises(ValueError, match="line of length 0"):
        C.polyline([[0, 0], [0, 0], [1, 0]])
    with pytest.raises(ValueError, match=r"polyline: points must have shape \(m, 2\) with m >= 2"):
        C.make("polyline", points=[[0, 0]])


# ----------------------------------------------------------------------------- G-code
PROGRAM = """%
(a slot, then a square after a rapid)
G21 G90 G17
G0 X0 Y0
G1 X20 F600
G3 X20 Y10 I0 J5
G1 X5
G0 X50 Y0
G1 X60 F1200
Y10
X50
Y0
M30
%"""


def test_from_gcode_gives_each_pass_as_a_blended_toolpath_with_its_feeds():
    passes = C.gcode_passes(PROGRAM)
    assert len(passes) == 2
    slot = C.from_gcode(PROGRAM)  # pass 0, blended within 10 um
    assert slot.blend_tolerance == 0.01
    assert slot.programmed.length() == pytest.approx(35.0 + 5 * math.pi, rel=1e-12)
    assert slot.feeds() == [10.0, 10.0, 10.0]  # F600 mm/min
    np.testing.assert_allclose(slot.point([0.0, TWO_PI]), [[0, 0], [5, 10]], atol=1e-12)
    square = C.from_gcode(PROGRAM, pass_index=1, blend_tolerance=0.0)
    assert square.length() == pytest.approx(40.0, rel=1e-12) and square.feeds() == [20.0] * 4
    with pytest.raises(ValueError, match=r"pass_index = 2 must be an integer in \[0, 1\]"):
        C.from_gcode(PROGRAM, pass_index=2)
    with pytest.raises(ValueError, match="no cutting move"):
        C.from_gcode("G0 X1 Y1\nM30\n")


def test_make_knows_the_toolpath_names_and_describe_rebuilds():
    path = C.make("toolpath", pieces=SLOT, blend_tolerance=0.02)
    again = C.make(path.describe()["name"], **path.describe()["params"])
    assert again.packed().tolist() == path.packed().tolist()
    line = C.make("polyline", points=[[0, 0], [3, 4]])
    assert line.length() == pytest.approx(5.0, rel=1e-12)
