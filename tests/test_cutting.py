"""The cutting load (sim/cutting.py, contours/engagement.py, the kernel's P_CUT_* term, Toolpath-v0's
cutting_load) against truths independent of the code:

- the force model against the milling geometry integrated by brute force (the chip thickness
  f_z sin(phi) of every tooth over a turn of the tool) and against the power balance
  F v_c = k_c a_p a_e v_f, and the drive-input conversion against a hand calculation;
- engagement windows against a hand-worked trapezoid (a duck-typed profile) and the first
  jerk phase of a planned S-curve (sigma = J t^3 / 6);
- the kernel: a straight line along +x engaged over the whole run, whose steady command the
  ISMC's integral action shifts by +U_cut (the closed-form cancellation), and no effect in air
  (bit for bit before a window and without one); the term against the twin is in test_twin.py.
"""
import json
import math
import os

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.contours.engagement import engaged_share, engagement_windows, first_times, toolpath_windows
from contour_gym.contours.feed import plan_feed
from contour_gym.contours.toolpath import Toolpath
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec
from contour_gym.sim.config import ControllerConfig, FeedConfig, PlantConfig, bench_plant, ideal_plant
from contour_gym.sim.cutting import MATERIALS, PARAMETERS, cutting_load_at, cutting_model

TAU_S = K.TAU_S


# ----------------------------------------------------------------------------- the force model
def _brute_force_mean_force(model, turns=1, steps=200_000):
    """The mean over a turn of the summed tangential force k_c a_p f_z sin(phi_j) of the teeth
    inside the cut (0 <= phi_j <= phi_s, up-milling from phi = 0), k_c at the model's h_m."""
    phi_s = math.acos(1.0 - 2.0 * model.a_e / model.diameter)
    phi = np.linspace(0.0, 2.0 * math.pi * turns, steps, endpoint=False)
    total = np.zeros_like(phi)
    for j in range(model.flutes):
        pj = np.mod(phi + 2.0 * math.pi * j / model.flutes, 2.0 * math.pi)
        total += np.where(pj <= phi_s, model.f_z * np.sin(pj), 0.0)
    return float(model.specific_force * model.a_p * total.mean())


@pytest.mark.parametrize("spec", ["aluminium", "stainless steel",
                                  {"material": "brass", "a_e": 3.0, "a_p": 0.5, "flutes": 3},
                                  {"material": "plastic", "diameter": 6.0, "a_e": 0.4, "f_z": 0.05}])
def test_force_against_the_milling_geometry_and_the_power_balance(spec):
    model = cutting_model(spec)
    # the mean chip thickness: the mean of f_z sin(phi) over the engagement arc, by quadrature
    phi_s = math.acos(1.0 - 2.0 * model.a_e / model.diameter)
    phi = np.linspace(0.0, phi_s, 100_001)
    h = model.f_z * np.sin(phi)
    assert model.mean_chip_thickness == pytest.approx(float(np.trapezoid(h, phi) / phi_s), rel=1e-9)
    assert model.specific_force == pytest.approx(model.k_c1 * model.mean_chip_thickness ** -model.m_c, rel=1e-12)
    assert model.force == pytest.approx(_brute_force_mean_force(model), rel=1e-4)
    # power: F pi D n = k_c a_p a_e (f_z z n), the removal rate's specific energy
    power_force = model.specific_force * model.a_p * model.a_e * model.f_z * model.flutes / (math.pi * model.diameter)
    assert model.force == pytest.approx(power_force, rel=1e-12)


def test_aluminium_default_by_hand_and_its_drive_input():
    model = cutting_model("aluminium")
    # by hand: 3 mm two-flute tool, a_e = a_p = 1 mm, f_z = 0.01 mm, k_c1 = 700 N/mm^2, m_c = 0.25
    phi_s = math.acos(1.0 - 2.0 / 3.0)  # 1.2310 rad
    h_m = 2.0 * 0.01 * 1.0 / (3.0 * phi_s)  # 5.416 um
    k_c = 700.0 * h_m ** -0.25  # 2580 N/mm^2
    force = k_c * 1.0 * 1.0 * 0.01 * 2 / (math.pi * 3.0)  # 5.48 N
    assert model.force == pytest.approx(force, rel=1e-12)
    plant = PlantConfig()  # the paper's axes: k = 28.2, 41.8 mm/(V s), tau = 0.11, 0.17 s
    # F tau / (m k): a force F on 20 kg accelerates it as the drive input u_F does through k / tau
    expect = (force * 0.11 / (20.0 * 0.0282), force * 0.17 / (20.0 * 0.0418))
    assert model.level(plant) == pytest.approx(expect, rel=1e-12)
    assert 0.3 <= min(expect) and max(expect) <= 3.0  # the bench studies' load range
    for name in MATERIALS:  # every material's default cut stays below the rail on the paper's and the bench's stage
        for p in (plant, bench_plant()):
            assert max(cutting_model(name).level(p)) < p.u_max


@pytest.mark.parametrize("spec, message", [
    ("unobtanium", "material 'unobtanium' is not one of"),
    (42, "must be None, a material name"),
    ({"a_p": 0.0}, r"cutting_load.a_p = 0.0 is outside the allowed range \(0, 20\]"),
    ({"f_z": 0.6}, r"cutting_load.f_z = 0.6 is outside the allowed range \(0, 0.5\]"),
    ({"a_e": 3.5}, r"cutting_load.a_e = 3.5 mm must be in \(0, 3.0\] mm"),
    ({"flutes": 2.5}, r"cutting_load.flutes = 2.5 must be an integer in \[1, 12\]"),
    ({"mass": 50.0}, r"cutting_load.mass\[0\] = 50.0 is outside the allowed range \[5, 40\]"),
    ({"k_c1": -1.0}, "cutting_load.k_c1 = -1.0 is outside"),
    ({"speed": 3}, "cutting_load parameter 'speed' is not one of"),
])
def test_bad_model_parameters_are_refused(spec, message):
    with pytest.raises(ValueError, match=message):
        cutting_model(spec)


def test_a_load_past_the_rail_is_refused():
    model = cutting_model({"material": "stainless steel", "a_p": 5.0, "a_e": 3.0})
    with pytest.raises(ValueError, match=r"V at the x axis's drive input .* the allowed load is \[0, 10\) V"):
        model.level(PlantConfig())
    assert set(PARAMETERS) <= set(model.describe())


# ----------------------------------------------------------------------------- windows in time
class _Trapezoid:
    """sigma(t) of a trapezoidal speed profile (accel A to speed V, cruise, decel A), written here."""

    def __init__(self, length, v, a):
        self.L, self.v, self.a = length, v, a
        self.ta = v / a
        self.duration = 2.0 * self.ta + (length - v * self.ta) / v

    def state(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        T, ta, v, a = self.duration, self.ta, self.v, self.a
        s = np.where(t < ta, 0.5 * a * t * t,
                     np.where(t < T - ta, 0.5 * v * ta + v * (t - ta), self.L - 0.5 * a * np.clip(T - t, 0, None) ** 2))
        return np.column_stack([np.where(t >= T, self.L, s), np.zeros((len(t), 3))])


def test_windows_of_a_hand_worked_trapezoid():
    prof = _Trapezoid(length=30.0, v=10.0, a=20.0)  # 0.5 s to 10 mm/s over 2.5 mm; T = 3.5 s
    assert prof.duration == pytest.approx(3.5)
    # in the ramp: t = sqrt(2 s / A); cruising: 0.5 + (s - 2.5) / 10; slowing: T - sqrt(2 (L - s) / A)
    windows = engagement_windows([(1.0, 10.0), (29.0, 30.0)], prof)
    expect = [(math.sqrt(2.0 / 20.0), 0.5 + 7.5 / 10.0), (3.5 - math.sqrt(2.0 / 20.0), 3.5)]
    np.testing.assert_allclose(windows, expect, rtol=0, atol=1e-12)
    share = (expect[0][1] - expect[0][0] + expect[1][1] - expect[1][0]) / 3.5
    assert engaged_share(windows, prof.duration) == pytest.approx(share, rel=1e-12)
    assert first_times(prof, [0.0, 31.0]).tolist() == [0.0, 3.5]  # before the start; past the end: the rest


def test_windows_merge_gaps_under_a_sample_drop_empty_ones_and_refuse_too_many():
    prof = _Trapezoid(length=300.0, v=10.0, a=20.0)
    # cruising at 10 mm/s, a sample is 1 um: a gap of 0.5 um merges, a gap of 2 um does not
    assert len(engagement_windows([(10.0, 11.0), (11.0005, 12.0)], prof)) == 1
    assert len(engagement_windows([(10.0, 11.0), (11.002, 12.0)], prof)) == 2
    # 0.2 um between two samples holds none: dropped
    t0 = first_times(prof, [10.0])[0]
    m = math.ceil(t0 / TAU_S)
    s_a, s_b = prof.state([m * TAU_S + 0.2 * TAU_S, m * TAU_S + 0.4 * TAU_S])[:, 0]
    assert engagement_windows([(s_a, s_b)], prof) == []
    many = [(10.0 + i, 10.5 + i) for i in range(K.MAX_CUT_WINDOWS + 1)]
    with pytest.raises(ValueError, match=f"enters the cut {K.MAX_CUT_WINDOWS + 1} times .* at most "
                                         f"{K.MAX_CUT_WINDOWS} engagement windows"):
        engagement_windows(many, prof)
    assert len(engagement_windows(many[:-1], prof)) == K.MAX_CUT_WINDOWS


def _cut_line(length=30.0, cut=(5.0, 20.0), feed=None):
    pieces = [{"type": "line", "start": [0.0, 0.0], "end": [cut[0], 0.0]},
              {"type": "line", "start": [cut[0], 0.0], "end": [cut[1], 0.0], "cutting": True},
              {"type": "line", "start": [cut[1], 0.0], "end": [length, 0.0]}]
    if feed is not None:
        for p in pieces:
            p["feed"] = feed
    return Toolpath(pieces, 0.01)


def test_windows_on_a_planned_s_curve_first_jerk_phase():
    # a cut starting 0.1 um in: inside the first jerk phase (A / J = 20 ms covers J t^3 / 6 = 67 um)
    path = Toolpath([{"type": "line", "start": [0.0, 0.0], "end": [1e-4, 0.0]},
                     {"type": "line", "start": [1e-4, 0.0], "end": [40.0, 0.0], "cutting": True}], 0.01)
    prof = plan_feed(path, feedrate=10.0)
    (t_on, t_off), = toolpath_windows(path, prof)
    assert t_on == pytest.approx((6.0 * 1e-4 / prof.jerk) ** (1.0 / 3.0), rel=1e-9)
    assert t_off == pytest.approx(prof.duration, abs=1e-12)  # engaged to the end: off as the feed comes to rest


# ----------------------------------------------------------------------------- the kernel
LINE = contours.polyline([[0.0, 0.0], [100.0, 0.0]], 0.0)
LINE_FEED = FeedConfig(omega=20.0 / LINE.max_speed_per_rad(), ramp_time=0.1)  # 20 mm/s along +x


def _log(plant, n=20_000, contour=LINE, feed=LINE_FEED):
    b = Batch([StageSpec(contour, feed=feed, plant=plant, controller=ControllerConfig(), seed=1)], parallel=False)
    log = b.advance(n, log_every=1)[0]
    assert b.status[0] == K.STATUS_RUNNING
    return log


def test_ismc_integral_action_cancels_a_cutting_load_on_a_straight_line():
    u_cut = 1.5  # V on x; the tangent is +x, so the load is -1.5 V on x and 0 on y
    free = _log(ideal_plant())
    cut = _log(ideal_plant().replace(cutting_level=(u_cut, 0.7), cutting_windows=((0.0, 1e3),)))
    t = free[:, K.LOG_T]
    steady = (t >= 1.0) & (t < 2.0)
    shift = float(np.mean(cut[steady, K.LOG_U1] - free[steady, K.LOG_U1]))
    assert shift == pytest.approx(u_cut, rel=0.02)
    np.testing.assert_allclose(cut[:, K.LOG_U2], free[:, K.LOG_U2], rtol=0, atol=1e-12)
    # the load pushed the stage back (behind the reference) until the integral caught it
    assert np.max(free[:2000, K.LOG_XR] - free[:2000, K.LOG_X]) < np.max(cut[:2000, K.LOG_XR] - cut[:2000, K.LOG_X])


def test_no_cutting_load_in_the_air_bit_for_bit():
    free = _log(bench_plant(), n=6000)
    assert np.array_equal(_log(bench_plant().replace(cutting_level=(1.0, 1.0)), n=6000), free)  # no windows
    assert np.array_equal(_log(bench_plant().replace(cutting_windows=((0.1, 0.3),)), n=6000), free)  # no level
    t_on = 0.30005  # between samples 3000 and 3001: the load acts from sample 3001
    cut = _log(bench_plant().replace(cutting_level=(1.0, 1.0), cutting_windows=((t_on, 0.4),)), n=6000)
    m_on = math.ceil(t_on / TAU_S)
    assert np.array_equal(cut[:m_on + 1], free[:m_on + 1])  # the sample's plant step moves the next one
    assert cut[m_on + 1, K.LOG_XT] != free[m_on + 1, K.LOG_XT]  # the true position (the encoder counts whole um)
    row = bench_plant().replace(cutting_level=(1.0, 2.0), cutting_windows=((t_on, 0.4),)).pack()
    assert row[K.P_CUT_N] == 1 and row[K.P_CUT_WIN:K.P_CUT_WIN + 2].tolist() == [t_on, 0.4]
    assert bench_plant().pack()[K.P_CUT_LEVEL:].tolist() == [0.0] * (K.NP - K.P_CUT_LEVEL)


def test_feasibility_counts_the_cutting_load_along_the_path():
    plant = bench_plant().replace(cutting_level=(1.0, 0.5), cutting_windows=((0.2, 0.5),))
    t = np.array([0.1, 0.2, 0.35, 0.5])
    d1 = np.array([[3.0, 0.0, -3.0, 3.0], [4.0, 2.0, 0.0, 4.0]])  # r' (mm/rad) at those times
    load = cutting_load_at(plant, t, d1[0], d1[1])
    np.testing.assert_allclose(load, [[0.0, 0.0, 1.0, 0.0], [0.0, -0.5, 0.0, 0.0]], atol=1e-15)


# ----------------------------------------------------------------------------- the env and run
def _cutting_program(monkeypatch):
    """Toolpath-v0's program cases replaced by one hand-built pass that cuts along 5-20 mm of 30."""
    from contour_gym.envs import options

    path = _cut_line(feed=10.0)
    prof = plan_feed(path)
    monkeypatch.setattr(options, "program_cases", lambda *a, **k: [("cut line", path, prof)])
    return path, prof


def test_toolpath_v0_cutting_load_reports_the_engaged_share_and_passes_the_checkers(monkeypatch):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    path, prof = _cutting_program(monkeypatch)
    env = gym.make("contour_gym/Toolpath-v0", gcode="G1 X1 F600", cutting_load="aluminium")
    _, info = env.reset(seed=0)
    t_on, t_off = first_times(prof, [5.0, 20.0])
    assert info["engaged_share"] == pytest.approx((t_off - t_on) / prof.duration, rel=1e-12)
    assert info["cutting_load"]["level_v"] == pytest.approx(list(cutting_model("aluminium").level(bench_plant())))
    assert env.unwrapped.task.batch.P[0, K.P_CUT_N] == 1
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    plain = gym.make("contour_gym/Toolpath-v0", gcode="G1 X1 F600")
    assert "engaged_share" not in plain.reset(seed=0)[1] and plain.unwrapped.task.batch.P[0, K.P_CUT_N] == 0


def test_toolpath_v0_without_cutting_pieces_runs_unloaded_and_says_so():
    import gymnasium as gym

    env = gym.make("contour_gym/Toolpath-v0", gcode="G1 X5 F600\nG1 Y5\n", cutting_load={"material": "brass"})
    _, info = env.reset(seed=0)
    assert info["engaged_share"] == 0.0 and "load is zero" in info["cutting_load"]["note"]
    assert env.unwrapped.task.batch.P[0, K.P_CUT_N] == 0
    with pytest.raises(ValueError, match="cutting_load = 'brass' applies to Toolpath-v0"):
        gym.make("contour_gym/Circle-v1", cutting_load="brass")
    with pytest.raises(ValueError, match="cutting_load.a_p = 50"):
        gym.make("contour_gym/Toolpath-v0", cutting_load={"a_p": 50})


def test_run_cutting_load_writes_the_engaged_share_and_the_level(tmp_path, monkeypatch, capsys):
    from contour_gym.cli import main

    _, prof = _cutting_program(monkeypatch)
    program = tmp_path / "p.nc"
    program.write_text("G1 X30 F600\n")
    out = tmp_path / "run"
    assert main(["run", str(program), "--cutting-load", "aluminium", "--out", str(out)]) == 0
    assert "cutting load (aluminium)" in capsys.readouterr().out
    run = json.loads((out / "run.json").read_text())
    t_on, t_off = first_times(prof, [5.0, 20.0])
    assert run["engaged_share"] == pytest.approx((t_off - t_on) / prof.duration, rel=1e-12)
    assert run["cutting_load"]["level_v"] == pytest.approx(list(cutting_model("aluminium").level(bench_plant())))
    assert main(["run", str(program), "--cutting-load", "cheese", "--out", str(tmp_path / "bad")]) == 2
    assert "material 'cheese'" in capsys.readouterr().err and not os.path.exists(tmp_path / "bad")
