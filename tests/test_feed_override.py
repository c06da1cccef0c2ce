"""Feed-override changes within a run of a named curve (contours/feed_override.py), against
closed forms of the S-curve, ruckig's time-optimal velocity change, the kernel's own feed
schedule and hand integration (mm, s)."""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.contours.feed import DEFAULT_ACCEL as A
from contour_gym.contours.feed import DEFAULT_JERK as J
from contour_gym.contours.feed_override import OverrideProfile, change_duration, override_profile
from contour_gym.kernels import layout as K
from contour_gym.kernels.feed_schedule import feed as kernel_feed

TWO_PI = 2.0 * math.pi


def s_curve_time(dv):
    """The S-curve's duration (s) by hand: a trapezoid of acceleration when A is reached
    (dv >= A^2 / J: jerk phases of A / J each side of (dv - A^2 / J) / A at A), a triangle else."""
    dv = abs(dv)
    if dv >= A * A / J:
        return 2.0 * A / J + (dv - A * A / J) / A
    return 2.0 * math.sqrt(dv / J)


CURVES = [("circle", {"radius": 20.0}, 2.0 * math.pi), ("circle", {"radius": 40.0}, math.pi),
          ("astroid", {"a": 30.0}, 0.7 * math.pi), ("hypocycloid", {"r": 25.0 / 3, "n": 3}, 0.6 * math.pi)]


def _plan(curve, changes):
    name, params, omega = curve
    c = contours.make(name, **params)
    return c, override_profile(c, omega, 2.0, changes)


@pytest.mark.parametrize("curve", CURVES)
@pytest.mark.parametrize("ratio", [0.5, 0.95, 1.5])
def test_speed_is_f_before_and_f_times_r_after_the_changes_closed_form_duration(curve, ratio):
    c, p = _plan(curve, [(1.0, ratio)])
    F = curve[2] * c.max_speed_per_rad()
    assert p.feed_mm_s == pytest.approx(F, rel=1e-14)
    (start, end, r), = p.changes
    assert (start, r) == (1.0, ratio)
    assert end - start == pytest.approx(s_curve_time(F * (ratio - 1.0)), rel=1e-12)
    assert p.ramp_time == pytest.approx(s_curve_time(F), rel=1e-12)
    before = np.linspace(p.ramp_time, start, 50, endpoint=False)
    after = np.linspace(end, p.duration, 50)
    np.testing.assert_allclose(p.state(before)[:, 1], F, rtol=1e-12)
    np.testing.assert_allclose(p.state(after)[:, 1], F * ratio, rtol=1e-12)
    np.testing.assert_allclose(p.state(np.r_[before, after])[:, 2:4], 0.0, atol=1e-9)
    # the run's end by hand: the ramp and the change each cover their mean speed times their time
    ramp, change = s_curve_time(F), s_curve_time(F * (ratio - 1.0))
    covered = 0.5 * F * ramp + F * (start - ramp) + 0.5 * F * (1.0 + ratio) * change
    total = 2.0 * TWO_PI * c.max_speed_per_rad()
    assert p.duration == pytest.approx(end + (total - covered) / (F * ratio), rel=1e-12)


@pytest.mark.parametrize("dv", [3.0, 20.0, 62.8, 90.0])
def test_a_change_takes_ruckigs_time_optimal_duration(dv):
    """ruckig's velocity interface, from a speed at zero acceleration to another at zero
    acceleration within A and J, takes as long as the change, up and down."""
    ruckig = pytest.importorskip("ruckig")
    for v1, v2 in ((100.0, 100.0 + dv), (100.0 + dv, 100.0)):
        inp = ruckig.InputParameter(1)
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v1], [0.0]
        inp.target_velocity, inp.target_acceleration = [v2], [0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1e4], [A], [J]
        traj = ruckig.Trajectory(1)
        assert ruckig.Ruckig(1).calculate(inp, traj) == ruckig.Result.Working
        assert change_duration(v1, v2) == pytest.approx(traj.duration, rel=1e-9)
        c = contours.make("circle", radius=50.0)
        p = override_profile(c, v1 / 50.0, 2.0, [(1.0, v2 / v1)])
        (start, end, _), = p.changes
        t = np.linspace(start, end, 41)
        theirs = np.array([traj.at_time(ti - start)[0][0] for ti in t])
        np.testing.assert_allclose(p.state(t)[:, 0] - p.state(start)[0, 0], theirs, atol=1e-9 * 50.0 * p.duration)


@pytest.mark.parametrize("curve", CURVES)
def test_the_kernels_schedule_stays_within_the_limits_and_is_continuous(curve):
    """At every 0.1 ms sample of the kernel's schedule (kernels/feed_schedule.feed on the packed
    row): sigma's acceleration within A, its jerk (by differences) within J, the along-path XY
    terms |r'| theta_ddot and |r'| theta_dddot within A and J, theta continuous, and theta at
    the end the passes' 2 pi x 2 (hand integration of the rate agrees)."""
    nominal = 2 * TWO_PI / curve[2]  # s the passes take at F
    c, p = _plan(curve, [(0.2 * nominal, 1.4), (0.4 * nominal, 0.6), (0.6 * nominal, 1.1)])
    row = p.pack()
    V = p.speed_per_rad
    t = np.arange(p.n_samples) * K.TAU_S
    t = t[t <= p.duration]
    th, th1, th2 = np.array([kernel_feed(row, ti) for ti in t]).T
    assert np.abs(th2 * V).max() <= A * (1 + 1e-12)
    jerk = np.diff(th2) / K.TAU_S * V
    assert np.abs(jerk).max() <= J * (1 + 1e-9)
    speed = np.hypot(*c.derivative(th).T)
    assert (speed <= V * (1 + 1e-12)).all()
    assert np.abs(speed * th2).max() <= A * (1 + 1e-12)
    assert np.abs(speed[:-1] * np.diff(th2) / K.TAU_S).max() <= J * (1 + 1e-9)
    # continuity: no step larger than the fastest rate's advance in a sample
    assert np.abs(np.diff(th)).max() <= th1.max() * K.TAU_S * (1 + 1e-9)
    # and at every segment boundary exactly: each segment ends where the next starts
    seg = np.array(p.segments)
    d = np.diff(seg[:, 0])
    s_end = seg[:-1, 1] + d * (seg[:-1, 2] + d * (seg[:-1, 3] / 2 + d * seg[:-1, 4] / 6))
    v_end = seg[:-1, 2] + d * (seg[:-1, 3] + d * seg[:-1, 4] / 2)
    a_end = seg[:-1, 3] + d * seg[:-1, 4]
    np.testing.assert_allclose(s_end, seg[1:, 1], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(v_end, seg[1:, 2], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(a_end, seg[1:, 3], atol=1e-6)
    fine = np.linspace(0.0, p.duration, 200_001)
    rate = np.array([kernel_feed(row, ti)[1] for ti in fine[::100]])
    assert np.trapezoid(rate, fine[::100]) == pytest.approx(2 * TWO_PI, rel=1e-6)
    assert kernel_feed(row, p.duration)[0] == pytest.approx(2 * TWO_PI, rel=1e-12)
    assert [r for *_, r in p.changes] == [1.4, 0.6, 1.1]
    assert p.ratio_at(0.3 * nominal) == 1.4 and p.ratio_at(0.1 * nominal) == 1.0 and p.ratio_at(p.duration) == 1.1


def test_without_changes_the_plan_is_the_ramp_and_the_feed():
    c, p = _plan(CURVES[0], [])
    F = p.feed_mm_s
    assert isinstance(p, OverrideProfile) and p.changes == ()
    assert p.duration == pytest.approx(0.5 * s_curve_time(F) + 2 * TWO_PI / CURVES[0][2], rel=1e-12)
    assert p.omega == pytest.approx(CURVES[0][2], rel=1e-14)


def test_bad_changes_are_refused_naming_the_change():
    c = contours.make("circle", radius=20.0)
    with pytest.raises(ValueError, match=r"changes\[0\] time = 0.01 s is before the start ramp ends"):
        override_profile(c, math.pi, 2.0, [(0.01, 0.8)])
    with pytest.raises(ValueError, match=r"changes\[1\] time = 1.01 s is before change 0 ends"):
        override_profile(c, math.pi, 2.0, [(1.0, 0.5), (1.01, 0.8)])
    with pytest.raises(ValueError, match=r"changes\[0\] ratio = 3.0 is outside the allowed range"):
        override_profile(c, math.pi, 2.0, [(1.0, 3.0)])
    late = override_profile(c, math.pi, 2.0).duration - 0.01  # the change covers more than 10 ms at 0.5 F
    with pytest.raises(ValueError, match=r"changes\[0\] time = .* s: the change ends past the passes' end"):
        override_profile(c, math.pi, 2.0, [(late, 0.5)])
    with pytest.raises(ValueError, match="named curve"):
        override_profile("circle", math.pi, 2.0)
