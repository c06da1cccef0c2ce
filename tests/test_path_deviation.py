"""Path deviation (two-sided distance) against closed forms and brute force on a cut corner and a cut cusp."""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.sim.path_deviation import path_deviation, polyline_distance


def _brute_segments(points, xy, chunk=500):
    """min over every segment of xy of the distance from each point (plain numpy, all pairs)."""
    a, b = xy[:-1], xy[1:]
    e = b - a
    ee = np.maximum((e * e).sum(axis=1), 1e-300)
    out = np.empty(len(points))
    for k in range(0, len(points), chunk):
        p = points[k:k + chunk, None, :]
        s = np.clip(((p - a) * e).sum(axis=2) / ee, 0.0, 1.0)
        out[k:k + chunk] = np.sqrt((((a + s[..., None] * e) - p) ** 2).sum(axis=2)).min(axis=1)
    return out


def _dense(vertices, step):
    """Points along a polyline every ``step`` mm or less, its vertices kept."""
    out = []
    for p, q in zip(vertices[:-1], vertices[1:]):
        n = max(1, int(math.ceil(np.hypot(*(q - p)) / step)))
        out.append(p + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (q - p))
    return np.vstack(out + [vertices[-1:]])


CORNER = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # a square's corner, legs of 1 mm


def _chamfered(c):
    return np.array([[0.0, 0.0], [1.0 - c, 0.0], [1.0, c], [1.0, 1.0]])


@pytest.mark.parametrize("c", [0.1, 0.02, 0.003])
def test_a_chamfered_corner_deviates_by_c_over_root_2(c):
    """A 45-degree chamfer of leg c cuts the corner by c / sqrt(2); eps* (the traced side) sees
    only c / 2, at the chamfer's middle. Four vertices: the trace must be read as segments."""
    path = contours.polyline(CORNER, blend_tolerance=0.0)
    sparse = path_deviation(path, _chamfered(c))
    assert sparse["path_deviation_max"] == pytest.approx(c / math.sqrt(2.0), rel=1e-9)
    assert sparse["path_to_traced_max"] == pytest.approx(c / math.sqrt(2.0), rel=1e-9)
    assert sparse["traced_to_path_max"] == pytest.approx(0.0, abs=1e-12)  # its vertices lie on the path
    step = c / 200.0
    dense = path_deviation(path, _dense(_chamfered(c), step))
    assert dense["traced_to_path_max"] == pytest.approx(c / 2.0, abs=step)  # read at the vertices
    assert dense["path_deviation_max"] == pytest.approx(c / math.sqrt(2.0), rel=1e-9)
    # the mean by hand: int d_P = c^2 / sqrt 2 (both legs), int d_T = sqrt 2 c^2 / 4 (the chamfer),
    # over the lengths 2 (programmed) and 2 - 2c + sqrt 2 c (traced)
    mean = 3.0 * math.sqrt(2.0) * c * c / 4.0 / (4.0 - 2.0 * c + math.sqrt(2.0) * c)
    assert dense["path_deviation_mean"] == pytest.approx(mean, rel=1e-4)


def test_corner_against_brute_force_two_sided_distance():
    c = 0.05
    path = contours.polyline(CORNER, blend_tolerance=0.0)
    trace = _dense(_chamfered(c), 1e-3)
    got = path_deviation(path, trace)
    programmed = _dense(CORNER, 2e-4)
    d_p = _brute_segments(programmed, trace)
    d_t = _brute_segments(trace, CORNER)
    assert got["path_to_traced_max"] == pytest.approx(d_p.max(), rel=1e-9)
    assert got["traced_to_path_max"] == pytest.approx(d_t.max(), rel=1e-9)
    assert got["path_deviation_max"] == pytest.approx(max(d_p.max(), d_t.max()), rel=1e-9)
    s_p = np.hypot(*np.diff(programmed, axis=0).T)
    s_t = np.hypot(*np.diff(trace, axis=0).T)
    brute_mean = (np.sum(0.5 * (d_p[1:] + d_p[:-1]) * s_p) + np.sum(0.5 * (d_t[1:] + d_t[:-1]) * s_t)) / (
        s_p.sum() + s_t.sum())
    assert got["path_deviation_mean"] == pytest.approx(brute_mean, rel=1e-3)


def _astroid_cut_at_cusp(a, theta_c, n):
    """An astroid traced from theta_c to 2 pi - theta_c (n points), closed by the chord across the
    cusp at theta = 0: the tip (a, 0) is cut short by a (1 - cos^3 theta_c)."""
    t = np.linspace(theta_c, 2.0 * math.pi - theta_c, n)
    trace = np.column_stack([a * np.cos(t) ** 3, a * np.sin(t) ** 3])
    return np.vstack([trace, trace[:1]])


def test_a_cusp_turned_back_before_its_tip():
    a = 40.0
    theta_c = 0.0334  # the tip cut by about 67 um, as the tuned gains on Astroid-v1
    curve = contours.make("astroid", a=a)
    trace = _astroid_cut_at_cusp(a, theta_c, 1500)
    got = path_deviation(curve, trace)
    cut = a * (1.0 - math.cos(theta_c) ** 3)
    assert got["path_to_traced_max"] == pytest.approx(cut, rel=1e-9)
    assert got["path_deviation_max"] == pytest.approx(cut, rel=1e-9)
    # brute force: every programmed sample (every 20 um, the cusps among them) against every segment,
    # every traced vertex against the densely sampled astroid
    theta = np.linspace(0.0, 2.0 * math.pi, 12001)
    programmed = curve.point(theta)
    d_p = _brute_segments(programmed, trace)
    d_t = _brute_segments(trace, np.vstack([programmed, programmed[:1]]))
    assert got["path_to_traced_max"] == pytest.approx(d_p.max(), rel=1e-9)
    # (the brute force's polyline through programmed samples 20 um apart sags by up to a few um
    # from the astroid near its cusps, where the curvature is large)
    assert got["traced_to_path_max"] == pytest.approx(d_t.max(), abs=5e-6)
    assert got["traced_to_path_max"] < 0.01 * cut  # eps* of the trace does not see the cut


def test_a_shifted_circle_reads_its_offset_both_ways():
    """A circle traced 3 um off centre: both one-sided distances peak at 3 um; the mean is 2/pi of it."""
    r, off = 10.0, 0.003
    curve = contours.make("circle", radius=r)
    t = np.linspace(0.0, 2.0 * math.pi, 20001)
    trace = np.column_stack([r * np.cos(t) + off, r * np.sin(t)])
    got = path_deviation(curve, trace)
    assert got["path_deviation_max"] == pytest.approx(off, rel=1e-4)
    assert got["path_deviation_mean"] == pytest.approx(2.0 / math.pi * off, rel=1e-3)


def test_polyline_distance_is_brute_force_near_and_far():
    rng = np.random.default_rng(4)
    xy = np.cumsum(rng.normal(scale=0.05, size=(800, 2)), axis=0)
    near = xy[rng.integers(0, 800, 300)] + rng.normal(scale=0.02, size=(300, 2))
    far = rng.uniform(-30.0, 30.0, size=(100, 2))
    q = np.vstack([near, far])
    assert np.allclose(polyline_distance(q, xy), _brute_segments(q, xy), rtol=0, atol=1e-13)
    still = np.array([[1.0, 2.0]])  # a stage that never moved: one point
    assert polyline_distance(np.array([[4.0, 6.0]]), still)[0] == pytest.approx(5.0)


@pytest.mark.parametrize("kwargs, word", [
    (dict(traced_xy=np.zeros((3, 3))), "traced_xy"),
    (dict(traced_xy=np.full((3, 2), np.nan)), "finite"),
    (dict(traced_xy=np.zeros((3, 2)), theta_range=(1.0, 1.0)), "theta_range"),
    (dict(traced_xy=np.zeros((3, 2)), spacing_mm=0.0), "spacing_mm"),
    (dict(traced_xy=np.zeros((3, 2)), traced_distance=np.zeros(2)), "traced_distance"),
])
def test_bad_input_named(kwargs, word):
    with pytest.raises(ValueError, match=word):
        path_deviation(contours.make("circle", radius=10.0), **kwargs)
