"""Corners, reversals and the XY motion of a feed plan, against truths of their own: the
programmed geometry, finite differences of the planned XY positions, and ruckig's
time-optimal rest-to-rest profiles."""
import math

import numpy as np
import pytest

import contour_gym.contours as C
from contour_gym.contours.feed import plan_feed
from contour_gym.contours.plan_check import plan_kinematics
from contour_gym.envs.toolpaths import HELDOUT_PROGRAMS, TRAINING_PROGRAMS, shipped_cases

A, J = 1000.0, 50_000.0


def _xy(path, profile, t):
    return path.point(profile.state(t)[:, 0] / profile.speed_per_rad)


def test_a_reversal_is_an_exact_stop_at_its_end_point():
    """G1 X10 then back to X5: the path reaches X10 (LinuxCNC stops within 2 degrees of a
    reversal) instead of turning back early inside a blend."""
    path = C.from_gcode(text="G1 X10 Y0 F600\nG1 X5 Y0\n")
    assert [j.kind for j in path.joins] == ["reversal"]
    profile = plan_feed(path)
    t = np.arange(0.0, profile.duration, 1e-4)
    x = _xy(path, profile, t)[:, 0]
    assert x.max() >= 10.0 - path.blend_tolerance
    # and the feed is at rest there
    at_end = np.argmax(x)
    assert profile.state(t[at_end])[0, 1] < 1e-3  # mm/s, within a sample of the stop


def test_a_near_reversal_plans_in_the_time_its_feed_needs():
    """X10 then X5 Y0.01 turns by 179.9 degrees: an exact stop, planned in 1.6 s, not 933."""
    path = C.from_gcode(text="G1 X10 Y0 F600\nG1 X5 Y0.01\n")
    assert path.joins[0].kind == "reversal"
    assert plan_feed(path).duration < 3.0
    # a sharp turn short of a reversal is blended within the tolerance of its corner point
    path = C.from_gcode(text="G1 X10 Y0 F600\nG1 X5 Y0.5\n")
    assert path.joins[0].kind == "blend" and path.joins[0].deviation <= 0.01
    assert path.distance([10.0, 0.0]) <= 0.01
    assert plan_feed(path).duration < 3.0


@pytest.mark.parametrize("turn_deg", [30.0, 90.0, 135.0, 170.0, 177.0])
def test_a_blend_passes_within_the_tolerance_of_its_corner_point(turn_deg):
    a = math.radians(180.0 - turn_deg)
    corner = np.array([10.0, 0.0])
    path = C.polyline([[0.0, 0.0], corner, corner + 10.0 * np.array([-math.cos(a), math.sin(a)])], 0.01)
    (join,) = path.joins
    assert join.kind == "blend" and join.turn_deg == pytest.approx(turn_deg, abs=1e-9)
    assert 0.0098 * 0.99 < path.distance(corner) <= 0.01
    assert join.deviation <= 0.01


def _random_polyline(rng):
    pts = np.cumsum(rng.normal(size=(10, 2)) * rng.choice([0.05, 0.5, 5.0], size=(10, 1)), axis=0)
    return C.polyline(pts, blend_tolerance=float(rng.choice([0.001, 0.01, 0.1])))


def test_the_plan_keeps_the_xy_motion_within_the_limits():
    """Total XY acceleration and jerk (not per component of the path parameter) within the
    limits at every sample, the speed within the feed: on random polylines (short and long
    legs, any turn) and every shipped program."""
    rng = np.random.default_rng(7)
    cases = [(_random_polyline(rng), float(rng.choice([5.0, 20.0, 60.0]))) for _ in range(12)]
    for path, feed in cases:
        k = plan_kinematics(path, plan_feed(path, feedrate=feed), feedrate=feed)
        assert k["peak_xy_accel_mm_s2"] <= A * (1 + 1e-9)
        assert k["peak_xy_jerk_mm_s3"] <= J * (1 + 1e-9)
        assert k["peak_speed_over_feed"] <= 1 + 1e-9
    for name, path, profile in shipped_cases(TRAINING_PROGRAMS + HELDOUT_PROGRAMS):
        k = plan_kinematics(path, profile)
        assert k["peak_xy_accel_mm_s2"] <= A * (1 + 1e-9), name
        assert k["peak_xy_jerk_mm_s3"] <= J * (1 + 1e-9), name
        assert k["peak_speed_over_feed"] <= 1 + 1e-9, name
        assert k["time_ratio"] < 1.5, name


def test_the_measured_kinematics_agree_with_finite_differences_of_the_positions():
    """plan_kinematics' analytic derivatives against central differences of r(theta(t))."""
    path = C.from_gcode(text="G1 X10 F1200\nG1 Y5\nG2 X15 Y10 I5 J0\nG1 X14 Y2\n")
    profile = plan_feed(path)
    h = 2e-5
    t = np.arange(2 * h, profile.duration - 2 * h, 1e-3)
    p = [_xy(path, profile, t + k * h) for k in (-2, -1, 0, 1, 2)]
    acc = (p[3] - 2 * p[2] + p[1]) / h ** 2
    jerk = (p[4] - 2 * p[3] + 2 * p[1] - p[0]) / (2 * h ** 3)
    k = plan_kinematics(path, profile, dt=1e-3)
    assert np.hypot(*acc.T).max() == pytest.approx(k["peak_xy_accel_mm_s2"], rel=0.02)
    # jerk steps at the S-curve's phase changes, where a difference straddles a step: the bound
    assert np.hypot(*jerk.T).max() <= J * 1.03


def test_a_dwell_rests_at_its_join():
    moving = C.from_gcode(text="G1 X10 F600\nG1 X20\n")
    dwelling = C.from_gcode(text="G1 X10 F600\nG4 P0.5\nG1 X20\n") if _reads_g4() else None
    if dwelling is None:  # the reader of this checkout does not know G4: the pieces' own key
        dwelling = C.toolpath([{"type": "line", "start": [0, 0], "end": [10, 0], "feed": 10.0, "stop_after": 0.5},
                               {"type": "line", "start": [10, 0], "end": [20, 0], "feed": 10.0}])
    (join,) = dwelling.joins
    assert join.kind == "stop" and join.dwell == 0.5
    p0, p1 = plan_feed(moving), plan_feed(dwelling)
    # a stop from F = 10 mm/s (< A^2/J: no constant-acceleration phase) costs each of its two
    # changes half its time 2 sqrt(F/J) over cruising the same distance, and the dwell
    assert p1.duration == pytest.approx(p0.duration + 0.5 + 2.0 * math.sqrt(10.0 / J), rel=1e-9)
    t = np.arange(0.0, p1.duration, 1e-3)
    x = _xy(dwelling, p1, t)[:, 0]
    assert ((np.abs(x - 10.0) < 1e-9).sum() * 1e-3) == pytest.approx(0.5, abs=2e-3)


def _reads_g4():
    try:
        C.from_gcode(text="G1 X1 F600\nG4 P0.1\nG1 X2\n")
        return True
    except ValueError:
        return False


@pytest.mark.parametrize("length", [0.05, 0.4, 2.0, 10.0, 100.0])
@pytest.mark.parametrize("feed", [5.0, 30.0, 200.0])
def test_a_straight_line_takes_ruckigs_time_optimal_duration(length, feed):
    """Rest to rest on one line, the S-curve plan is time-optimal: ruckig (0.19.4) with the
    same speed, acceleration and jerk limits finds the same duration, whether the line is long
    enough to reach F and A or not."""
    ruckig = pytest.importorskip("ruckig")
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [length], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [feed], [A], [J]
    traj = ruckig.Trajectory(1)
    assert ruckig.Ruckig(1).calculate(inp, traj) == ruckig.Result.Working
    profile = plan_feed(C.polyline([[0.0, 0.0], [length, 0.0]]), feedrate=feed)
    assert profile.duration == pytest.approx(traj.duration, rel=1e-6)
    # and the two agree on the position along the way
    t = np.linspace(0.0, traj.duration, 41)
    ours = profile.state(t)[:, 0]
    theirs = np.array([traj.at_time(ti)[0][0] for ti in t])
    np.testing.assert_allclose(ours, theirs, atol=1e-6 * length + 1e-9)
