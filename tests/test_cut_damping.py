"""A fixed spindle's cutting load (sim/cutting.py's spindle="fixed", the kernel's P_CUT_EXP and
P_CUT_VNOM, margins.cut_plant) against truths independent of the code:

- a straight line at constant feed: at the steady state the table moves at v_nom, so the
  load and the command equal those of the constant load (e = 0);
- the open-loop axis (the command held at the rail by a reference racing ahead): the velocity's
  approach to its steady state, the root of v = k (u_max - level (v / v_nom)^e), decays with the
  time constant tau' = tau / (1 + k c), c = e level / v_nom, which margins.cut_plant gives;
- the explicit hold of the load over a sample: its step's rate (TAU_S / tau)(1 + k c(v)) over the
  bench's ranges, computed, not assumed.
The twin against the kernel with the option on is in test_twin.py.
"""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.contours.feed import plan_feed
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec
from contour_gym.sim.config import MIN_CUTTING_FEED, ControllerConfig, FeedConfig, bench_plant, ideal_plant
from contour_gym.sim.cutting import MATERIALS, curve_feed, cutting_model, pass_feed
from contour_gym.sim.margins import axis_margins, cut_plant

LINE = contours.polyline([[0.0, 0.0], [1000.0, 0.0]], 0.0)
LINEAR = dict(friction_pos=(0.0, 0.0), friction_neg=(0.0, 0.0), dac_bits=0, encoder_counts_per_mm=0.0)


def _log(plant, feed, n):
    b = Batch([StageSpec(LINE, feed=feed, plant=plant, controller=ControllerConfig(), seed=1)], parallel=False)
    log = b.advance(n, log_every=1)[0]
    assert b.status[0] == K.STATUS_RUNNING
    return log


def test_steady_state_at_the_nominal_feed_equals_the_constant_load():
    v = 20.0  # mm/s along +x
    feed = FeedConfig(omega=v / LINE.max_speed_per_rad(), ramp_time=0.1)
    base = ideal_plant(**LINEAR).replace(cutting_level=(1.5, 0.7), cutting_windows=((0.0, 1e3),))
    const = _log(base, feed, 15_000)
    fixed = _log(base.replace(cutting_exponent=0.75, cutting_feed=v), feed, 15_000)
    late = const[:, K.LOG_T] >= 1.2
    assert not np.array_equal(const[:, K.LOG_U1], fixed[:, K.LOG_U1])  # the transients differ
    np.testing.assert_allclose(fixed[late, K.LOG_U1], const[late, K.LOG_U1], rtol=0, atol=1e-7)  # of 1.5 V
    np.testing.assert_allclose(fixed[late, K.LOG_XT] - fixed[late, K.LOG_XR],
                               const[late, K.LOG_XT] - const[late, K.LOG_XR], rtol=0, atol=1e-7)  # mm


def _open_loop_time_constant(plant, v_ss, n=14_000):
    """The time constant (s) of the velocity's tail v_ss - v ~ exp(-t / tau') with the x command
    at the rail all along the tail (fitted where 1e-6 < (v_ss - v) / v_ss < 1e-3)."""
    feed = plan_feed(contours.from_gcode(f"G1 X1000 F{60 * 4 * v_ss:g}"))  # the reference races ahead
    path = contours.from_gcode(f"G1 X1000 F{60 * 4 * v_ss:g}")
    b = Batch([StageSpec(path, feed=feed, plant=plant, controller=ControllerConfig(), seed=1)], parallel=False)
    log = b.advance(n, log_every=1)[0]
    assert b.status[0] == K.STATUS_RUNNING
    v = np.diff(log[:, K.LOG_XT]) / K.TAU_S  # the mean velocity over each sample
    t = log[:-1, K.LOG_T]
    gap = (v_ss - v) / v_ss
    tail = (gap > 1e-6) & (gap < 1e-3) & (t > 0.05)
    assert tail.sum() > 1000 and np.all(log[:-1][tail, K.LOG_U1] == plant.u_max)
    slope = np.polyfit(t[tail], np.log(gap[tail]), 1)[0]
    return -1.0 / slope


def test_open_loop_velocity_time_constant_is_the_cut_plants():
    model = cutting_model({"material": "aluminium", "a_p": 4.0, "spindle": "fixed"})
    plant = ideal_plant(**LINEAR)
    level = model.level(plant)[0]
    v_nom = plant.k[0] * (plant.u_max - level)  # the steady speed at the rail: v_t = v_nom there
    cut = cut_plant(plant, model, v_nom)
    e = 1.0 - MATERIALS["aluminium"][1]
    kc = plant.k[0] * e * level / v_nom
    assert cut.tau[0] == pytest.approx(plant.tau[0] / (1.0 + kc), rel=1e-12)
    assert cut.k[0] == pytest.approx(plant.k[0] / (1.0 + kc), rel=1e-12)
    assert kc > 0.3  # a visible effect
    loaded = plant.replace(cutting_level=model.level(plant), cutting_windows=((0.0, 1e3),),
                           cutting_exponent=model.feed_exponent, cutting_feed=v_nom)
    assert _open_loop_time_constant(loaded, v_nom) == pytest.approx(cut.tau[0], rel=2e-3)
    # the constant load (e = 0): the air's tau, at the steady speed k (u_max - level)
    const = loaded.replace(cutting_exponent=0.0)
    assert _open_loop_time_constant(const, v_nom) == pytest.approx(plant.tau[0], rel=2e-3)


def test_cut_plant_margins_and_the_follows_feed_model():
    plant = bench_plant()
    model = cutting_model("aluminium")
    assert cut_plant(plant, model, 20.0) == plant  # e = 0: the air's plant
    fixed = cutting_model({"material": "aluminium", "spindle": "fixed"})
    cut = cut_plant(plant, fixed, 20.0)
    assert all(cut.tau[i] < plant.tau[i] for i in range(2))
    slanted = cut_plant(plant, fixed, 20.0, direction=math.pi / 2)  # fed along y: x sees no damping
    assert slanted.tau[0] == plant.tau[0] and slanted.tau[1] == pytest.approx(cut.tau[1], rel=1e-15)
    assert axis_margins(ControllerConfig(), cut)["x"]["tangent"]["stable"]
    with pytest.raises(ValueError, match="feed"):
        cut_plant(plant, fixed, 0.0)


def test_the_held_load_step_over_the_bench_ranges():
    """The rate of the held step, (TAU_S / tau)(1 + k c(v)), c(v) = e L / v_nom (v / v_nom)^(e - 1):
    below 1 (monotone, no overshoot) wherever v >= v_nom / 10, for levels up to the rail, the
    Kienzle tables' e = 1 - m_c over m_c in [0.15, 0.35], v_nom >= MIN_CUTTING_FEED and the bench's
    k, tau x [0.8, 1.2] (envs/suites.random_bench_plant); below 2 (stable) down to 1e-6 mm/s at
    the bench's aluminium level and feeds of 60 mm/min and up. At the rail and the lowest feed the
    held step does overshoot below a speed v* (< 0.02 mm/s): a bounded chatter (the load lies in
    [0, level (v / v_nom)^e] and vanishes for v <= 0), never a divergence."""
    plant = bench_plant()
    k = max(plant.k) * 1.2
    tau = min(plant.tau) * 0.8

    def rate(e, level, v_nom, v):
        return K.TAU_S / tau * (1.0 + k * e * level / v_nom * (v / v_nom) ** (e - 1.0))

    for e in np.linspace(0.65, 0.85, 5):
        for v_nom in (MIN_CUTTING_FEED, 10.0, 100.0):
            assert max(rate(e, plant.u_max, v_nom, v) for v in np.geomspace(0.1 * v_nom, 10 * v_nom, 50)) < 1.0
            v_star = v_nom * ((2.0 * tau / K.TAU_S - 1.0) * v_nom / (k * e * plant.u_max)) ** (1.0 / (e - 1.0))
            assert rate(e, plant.u_max, v_nom, v_star) == pytest.approx(2.0, rel=1e-9) and v_star < 0.02
    level = max(cutting_model("aluminium").level(plant))
    assert rate(0.75, level, MIN_CUTTING_FEED, 1e-6) < 2.0
    # a run at the rail and the lowest feed stays finite and running
    path = contours.from_gcode("G1 X20 F60")
    loaded = plant.replace(cutting_level=(9.5, 9.5), cutting_windows=((0.0, 1e3),), cutting_exponent=0.65,
                           cutting_feed=MIN_CUTTING_FEED)
    b = Batch([StageSpec(path, feed=plan_feed(path), plant=loaded, controller=ControllerConfig(), seed=1)],
              parallel=False)
    b.advance(10_000)
    assert b.status[0] == K.STATUS_RUNNING


def test_nominal_feeds_and_the_option_validated():
    assert curve_feed(contours.circle(7.0), 2.0) == pytest.approx(2.0 * 7.0, rel=1e-9)  # omega r on a circle
    path = contours.from_gcode("G1 X5 F600\nG1 X10 F1200\n")  # 10 then 20 mm/s
    prof = plan_feed(path)
    assert pass_feed(prof, [(0.0, prof.duration)]) == pytest.approx(20.0, rel=1e-12)
    assert pass_feed(prof, []) == 0.0
    with pytest.raises(ValueError, match="spindle"):
        cutting_model({"material": "brass", "spindle": "constant"})
    with pytest.raises(ValueError, match="cutting_feed"):
        bench_plant().replace(cutting_exponent=0.7, cutting_feed=0.5)
    with pytest.raises(ValueError, match="cutting_exponent"):
        bench_plant().replace(cutting_exponent=1.5)
    fixed = cutting_model({"material": "brass", "spindle": "fixed"})
    assert fixed.feed_exponent == pytest.approx(1.0 - MATERIALS["brass"][1], rel=1e-15)
    changes = fixed.plant_changes(bench_plant(), 12.0)
    assert changes["cutting_exponent"] == fixed.feed_exponent and changes["cutting_feed"] == 12.0
    assert set(cutting_model("brass").plant_changes(bench_plant(), 12.0)) == {"cutting_level"}


def test_toolpath_v0_fixed_spindle_takes_the_pass_feed(monkeypatch):
    """Toolpath-v0 with cutting_load spindle="fixed": the plant row holds e = 1 - m_c and v_nom =
    the pass's programmed 10 mm/s (the plan cruises in the cut), and the info reports the feed."""
    import gymnasium as gym

    from contour_gym.contours.toolpath import Toolpath
    from contour_gym.envs import options

    path = Toolpath([{"type": "line", "start": [0.0, 0.0], "end": [5.0, 0.0], "feed": 10.0},
                     {"type": "line", "start": [5.0, 0.0], "end": [20.0, 0.0], "feed": 10.0, "cutting": True},
                     {"type": "line", "start": [20.0, 0.0], "end": [30.0, 0.0], "feed": 10.0}], 0.0)
    prof = plan_feed(path)
    monkeypatch.setattr(options, "program_cases", lambda *a, **k: [("cut line", path, prof)])
    env = gym.make("contour_gym/Toolpath-v0", gcode="G1 X1 F600",
                   cutting_load={"material": "aluminium", "spindle": "fixed"})
    _, info = env.reset(seed=0)
    P = env.unwrapped.task.batch.P[0]
    assert P[K.P_CUT_EXP] == pytest.approx(1.0 - MATERIALS["aluminium"][1], rel=1e-15)
    assert P[K.P_CUT_VNOM] == pytest.approx(10.0, rel=1e-12)
    assert info["cutting_load"]["nominal_feed_mm_s"] == P[K.P_CUT_VNOM]
    assert info["cutting_load"]["spindle"] == "fixed"


def test_feasibility_load_follows_the_reference_speed():
    from contour_gym.sim.cutting import cutting_load_at

    plant = bench_plant().replace(cutting_level=(1.0, 0.5), cutting_windows=((0.0, 1.0),), cutting_exponent=0.75,
                                  cutting_feed=10.0)
    t = np.array([0.1, 0.2])
    d1 = np.array([[3.0, 0.0], [4.0, 2.0]])  # |r'| = 5 and 2 mm/rad
    rate = np.array([4.0, 10.0])  # 20 and 20 mm/s: twice v_nom
    load = cutting_load_at(plant, t, d1[0], d1[1], rate)
    s = 2.0 ** 0.75
    np.testing.assert_allclose(load, [[-0.6 * s, 0.0], [-0.4 * s, -0.5 * s]], rtol=1e-14)
    const = cutting_load_at(plant.replace(cutting_exponent=0.0), t, d1[0], d1[1], rate)
    np.testing.assert_allclose(const, [[-0.6, 0.0], [-0.4, -0.5]], rtol=1e-14)
