"""Feed profiles along toolpaths: limits checked numerically from the planned path position
alone (finite differences at 10 kHz), the analytic jerk-limited time of a straight line, rest
at the end, slow-downs at corners, and the kernel's evaluation against the plan's."""
import math

import numpy as np
import pytest

from contour_gym import contours as C
from contour_gym.contours.feed import DEFAULT_ACCEL, DEFAULT_JERK, jerk_limited_time, plan_feed
from contour_gym.kernels.geometry import PIECE_QUINTIC
from contour_gym.kernels.feed_schedule import feed as kernel_feed

A, J = DEFAULT_ACCEL, DEFAULT_JERK


def numeric_limits(profile, dt=1e-4):
    """Speed, acceleration and jerk of sigma(t) by finite differences of the position only."""
    t = np.arange(0.0, profile.duration + dt, dt)
    s = profile.state(t)[:, 0]
    v = np.diff(s) / dt
    a = np.diff(v) / dt
    j = np.diff(a) / dt
    return v, a, j


def test_a_100_mm_line_takes_the_analytic_jerk_limited_time_within_the_limits():
    line = C.polyline([[0, 0], [100, 0]])
    profile = plan_feed(line, feedrate=50.0)
    # accel phase: jerk A/J, constant A, jerk A/J; total T = L/F + F/A + A/J
    assert profile.duration == pytest.approx(jerk_limited_time(100.0, 50.0, A, J), rel=1e-12)
    assert profile.duration == pytest.approx(100 / 50 + 50 / 1000 + 1000 / 50000, rel=1e-12)
    v, a, j = numeric_limits(profile)
    assert v.max() <= 50.0 * (1 + 1e-9)
    assert np.abs(a).max() <= A * 1.01
    assert np.abs(j).max() <= J * 1.01
    end = profile.state(profile.duration)[0]
    assert end[0] == pytest.approx(100.0, abs=1e-9) and end[1] == 0.0 and end[2] == 0.0


def test_a_short_line_peaks_below_the_feed_and_still_stops_at_its_end():
    line = C.polyline([[0, 0], [0.5, 0.5]])  # 0.71 mm: too short to reach 50 mm/s
    profile = plan_feed(line, feedrate=50.0)
    v, a, j = numeric_limits(profile)
    assert 0 < v.max() < 50.0
    assert np.abs(a).max() <= A * 1.01 and np.abs(j).max() <= J * 1.01
    # rest to rest over the whole length: the two S-curves meet at the peak
    assert profile.state(profile.duration)[0, 0] == pytest.approx(math.sqrt(0.5), abs=1e-9)
    assert profile.state(profile.duration - 1e-12)[0, 1] == pytest.approx(0.0, abs=1e-6)


def test_corners_slow_the_feed_and_a_sharp_corner_stops_it():
    square = C.polyline([[0, 0], [20, 0], [20, 10], [0, 10], [0, 0]])
    profile = plan_feed(square, feedrate=30.0)
    V = profile.speed_per_rad
    t = np.linspace(0.0, profile.duration, 200001)
    state = profile.state(t)
    assert state[:, 1].max() <= 30.0 * (1 + 1e-9)
    for blend in (p for p in square.packed_pieces if p.kind == PIECE_QUINTIC):
        e = square._eval(np.linspace(blend.t0, blend.t1, 129))
        kappa = np.max(np.abs(e[:, 2] * e[:, 5] - e[:, 3] * e[:, 4]) / np.hypot(e[:, 2], e[:, 3]) ** 3)
        on = (state[:, 0] >= V * blend.t0) & (state[:, 0] <= V * blend.t1)
        assert on.any()
        # centripetal acceleration within A on the blend
        assert state[on, 1].max() <= math.sqrt(A / kappa) * (1 + 1e-9)
    sharp = C.polyline([[0, 0], [20, 0], [20, 10]], blend_tolerance=0.0)
    profile = plan_feed(sharp, feedrate=30.0)
    t = np.linspace(0.0, profile.duration, 400001)
    state = profile.state(t)
    at_corner = np.argmin(np.abs(state[:, 0] - 20.0))
    assert state[at_corner, 1] <= 1e-3


def test_arcs_keep_their_centripetal_acceleration_and_jerk_within_the_limits():
    arc = C.toolpath([{"type": "arc", "start": [1, 0], "end": [1, 0], "centre": [0, 0], "ccw": True}])
    profile = plan_feed(arc, feedrate=100.0)
    v = profile.state(np.linspace(0, profile.duration, 10001))[:, 1]
    # R = 1 mm: the normal acceleration v^2 / R may take 70 % of A and the curvature's jerk
    # v^3 / R^2 30 % of J (the rest is the tangential change's): 26.5 and 24.7 mm/s
    assert v.max() == pytest.approx(min(math.sqrt(0.7 * A * 1.0), (0.3 * J * 1.0) ** (1 / 3)), rel=1e-9)


def test_the_kernel_follows_the_plan():
    path = C.from_gcode("G1 X20 F1800\nG3 X20 Y10 I0 J5\nG1 X0\n")
    profile = plan_feed(path)
    row = profile.pack()
    t = np.linspace(0.0, profile.duration + 0.05, 977)
    expected = profile.state(t)
    got = np.array([kernel_feed(row, ti) for ti in t])
    k = 1.0 / profile.speed_per_rad
    np.testing.assert_allclose(got[:, 0], k * expected[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[:, 1], k * expected[:, 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got[:, 2], k * expected[:, 2], rtol=0, atol=1e-6)
    # the programmed F of 1800 mm/min = 30 mm/s is the top speed
    assert profile.peak_feed == pytest.approx(30.0, rel=1e-12)
    end = path.point(got[-1, 0])
    np.testing.assert_allclose(end, [0.0, 10.0], atol=1e-9)


def test_feedrate_override_scales_and_bad_arguments_are_named():
    line = C.polyline([[0, 0], [100, 0]])
    half = plan_feed(line, feedrate=50.0, feedrate_override=0.5)
    assert half.peak_feed == pytest.approx(25.0)
    with pytest.raises(ValueError, match="plan_feed needs a Toolpath"):
        plan_feed(C.circle(10.0))
    with pytest.raises(ValueError, match=r"accel = -1 is outside the allowed range"):
        plan_feed(line, accel=-1)
    with pytest.raises(ValueError, match=r"feedrate_override = 0 is outside the allowed range"):
        plan_feed(line, feedrate_override=0)


def test_the_closed_loop_runs_a_program_to_rest_at_its_end():
    from contour_gym.sim.config import ControllerConfig, bench_plant
    from contour_gym.sim.feasibility import peak_feedforward
    from contour_gym.sim.batch import Batch, StageSpec

    path = C.from_gcode("G1 X10 F1200\nG1 Y5\nG2 X15 Y10 I5 J0\n")
    profile = plan_feed(path)
    assert max(peak_feedforward(path, profile, bench_plant())) < 9.0
    batch = Batch([StageSpec(path, profile, bench_plant(), ControllerConfig(), 0)])
    batch.run()
    m = batch.metrics()[0]
    # against the programmed path: the 10 um blend (at the tangent line-arc join, where it comes
    # nearest its tolerance: 8 um; the square corner's blend is held to 10 um of the corner point,
    # 7 um of the legs) plus the bench's own error, a few um
    assert not m["diverged"] and 0.006 < m["contour_error_max"] < 0.01 + 0.01


def test_the_contour_error_is_measured_against_the_programmed_path():
    """On the ideal plant the stage follows the blended reference closely, so its contour
    error against the programmed (sharp) path is the blends' own deviation: under each
    tolerance (the blends use 98 % of it, measured to the legs and to the corner point, so that
    the distance to the legs alone comes to 60-100 % of it), and growing with it."""
    from contour_gym.sim.config import ControllerConfig, ideal_plant
    from contour_gym.sim.batch import Batch, StageSpec

    program = "G1 X10 F1200\nG1 Y5\nG2 X15 Y10 I5 J0\n"
    worst = []
    for tol in (0.01, 0.05):
        path = C.from_gcode(program, blend_tolerance=tol)
        batch = Batch([StageSpec(path, plan_feed(path), ideal_plant(), ControllerConfig(), 0)])
        batch.run()
        worst.append(batch.metrics()[0]["contour_error_max"])
        assert 0.6 * tol < worst[-1] < 1.05 * tol
    assert worst[1] > 4 * worst[0]
