"""The gain line (envs.gain_line): a one-entry action between two gain settings, checked
against the log-space blend of the ends computed here, for any action sequence."""
import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import contour_gym  # noqa: F401 - registers the ids
from contour_gym.envs.gains import GAIN_NAMES
from contour_gym.envs.options import build_task
from contour_gym.kernels import layout as K

SOFT = {"gamma": 19.0, "a": 28.5, "b": 7.9, "kappa": 0.81, "mu": 0.0148}
STIFF = {"gamma": 4.4, "a": 90.7, "b": 35.1, "kappa": 0.52, "mu": 0.0183}


def line_task(**kwargs):
    args = dict(controller=SOFT, preset_gains=True, gain_line=[SOFT, STIFF], revolutions=0.3)
    args.update(kwargs)
    return build_task(**args)


def place_on_line(gains):
    """t in [0, 1] with ln g = ln soft + t (ln stiff - ln soft) for every gain, or None."""
    ln0 = np.log([SOFT[g] for g in GAIN_NAMES])
    ln1 = np.log([STIFF[g] for g in GAIN_NAMES])
    t = (np.log(gains[GAIN_NAMES[0]]) - ln0[0]) / (ln1[0] - ln0[0])
    blend = ln0 + t * (ln1 - ln0)
    on = np.allclose(np.log([gains[g] for g in GAIN_NAMES]), blend, rtol=0, atol=1e-9)
    return t if on and -1e-9 <= t <= 1 + 1e-9 else None


def test_the_ends_and_the_middle_are_the_settings_and_their_log_blend():
    for x, t in ((-1.0, 0.0), (1.0, 1.0), (0.0, 0.5)):
        task = line_task()
        task.reset_stage(0, 0)
        task.step(np.array([[x]]))
        gains = task.gains_in_force(0)
        assert place_on_line(gains) == pytest.approx(t, abs=1e-9)
        for g in GAIN_NAMES:
            assert gains[g] == pytest.approx(SOFT[g] ** (1 - t) * STIFF[g] ** t, rel=1e-9)
        assert task.gain_change[0] == 0.0  # the preset is free


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=2, max_size=40),
       st.floats(0.01, 1.0), st.sampled_from([0.0, 0.0, 0.05, 0.3]))
def test_any_action_sequence_keeps_the_gains_on_the_line_within_the_rate_limit(actions, limit, deadband):
    task = line_task(reward={"gain_rate_limit": limit}, target_deadband=deadband)
    task.reset_stage(0, 0)
    longest = np.abs(np.log([STIFF[g] / SOFT[g] for g in GAIN_NAMES])).max()
    prev = None
    for a in actions:
        x_before = float(task.line_x[0])
        task.step(np.array([[a]]))
        gains = task.gains_in_force(0)
        t = place_on_line(gains)
        assert t is not None, gains
        now = np.log([gains[g] for g in GAIN_NAMES])
        if prev is not None:
            change = np.abs(now - prev)
            assert np.all(change <= limit * (1 + 1e-9))
            assert task.gain_change[0] == pytest.approx(change.sum(), rel=1e-9, abs=1e-12)
            goal = (np.clip(a, -1, 1) + 1) / 2  # where on the line the action asks for
            if abs(np.clip(a, -1, 1) - x_before) <= deadband:
                assert change.max() == 0.0
            else:  # there, or the longest way moved at the limit
                assert t == pytest.approx(goal, abs=1e-9) or change.max() == pytest.approx(limit, rel=1e-6)
        prev = now
        if task.batch.S[0, K.S_STATUS] != K.STATUS_RUNNING or task.steps[0] >= task.episode_steps(0):
            break
    assert longest > limit  # the line is longer than one move: the limit was exercised


def test_a_non_finite_action_changes_nothing():
    task = line_task()
    task.reset_stage(0, 0)
    task.step(np.array([[0.2]]))
    before = (task.line_x.copy(), task.gains_in_force(0))
    with pytest.raises(ValueError, match="must be finite"):
        task.step(np.array([[np.nan]]))
    assert task.line_x[0] == before[0][0] and task.gains_in_force(0) == before[1]


def test_the_projection_of_a_point_on_the_line_is_its_coordinate():
    task = line_task()
    line = task.gain_line
    for x in (-1.0, -0.3, 0.55, 1.0):
        assert line.action(line.gains(np.array([x])))[0] == pytest.approx(x, abs=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    ({"gain_line": [SOFT]}, "must be a list of two gain settings"),
    ({"gain_line": [SOFT, SOFT]}, "has two equal ends"),
    ({"gain_line": [SOFT, {k: v for k, v in STIFF.items() if k != "mu"}]}, r"gain_line\[1\] = .* must give exactly"),
    ({"gain_line": [SOFT, dict(STIFF, a=1000.0)]}, r"gain_line\[1\]\['a'\] = 1000.0 must lie in the action box \[3.5625, 228\]"),
    ({"gain_line": [dict(SOFT, b=float("nan")), STIFF]}, r"gain_line\[0\]\['b'\] = nan must lie"),
    ({"preset_gains": False}, "gain_line needs preset_gains = True"),
])
def test_a_bad_gain_line_is_refused_naming_it(kwargs, message):
    with pytest.raises(ValueError, match=message):
        line_task(**kwargs)


def test_a_gain_line_env_passes_both_checkers_and_takes_one_entry():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("contour_gym/Randomized-v1", controller=SOFT, preset_gains=True, target_deadband=0.3,
                   program_preview=True, gain_line=[SOFT, STIFF])
    assert env.action_space.shape == (1,)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    with pytest.raises(ValueError, match=r"must have shape \(1, 1\) or \(1,\): 1 entries \(the gain line coordinate\)"):
        env.step(np.zeros(5, np.float32))


def test_the_cusp_rule_of_line_family_rule_finds_exactly_the_cusped_cases():
    """benchmarks/studies/line_family_rule.py's rule reads one observation entry: it must mark the
    suites' hypocycloids (cusps) and nothing else (circles, lemniscates, splines)."""
    import importlib.util
    import os

    from contour_gym.envs.options import EVALUATION_CASES

    path = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "studies", "line_family_rule.py")
    spec = importlib.util.spec_from_file_location("line_family_rule", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for suite in ("validation", "test"):
        n = len(EVALUATION_CASES[suite]())
        task = build_task(num_stages=n, suite=suite, program_preview=True)
        peak = task.obs[:, task.obs_names.index("program_curvature_peak")]
        cusped = np.array([s.name.startswith("hypocycloid") for s in task.scenarios])
        assert cusped.sum() == 1
        np.testing.assert_array_equal(peak >= module.CUSP_LEVEL, cusped)


def nearest_setting(a, levels):
    """Brute force: the nearest of `levels` evenly spaced settings of [-1, 1] to clip(a), ties stiffer."""
    settings_ = np.linspace(-1.0, 1.0, levels)
    distance = np.abs(settings_ - np.clip(a, -1.0, 1.0))
    return settings_[np.flatnonzero(distance <= distance.min() + 1e-12)[-1]]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=2, max_size=30),
       st.sampled_from([2, 3, 5, 101]), st.sampled_from([0.0, 0.3, 1.0]))
def test_with_levels_the_gains_head_for_the_nearest_setting_along_the_line(actions, levels, deadband):
    task = line_task(gain_line_levels=levels, target_deadband=deadband)
    task.reset_stage(0, 0)
    for k, a in enumerate(actions):
        x_before = float(task.line_x[0])
        task.step(np.array([[a]]))
        goal = nearest_setting(a, levels)
        x = float(task.line_x[0])
        assert place_on_line(task.gains_in_force(0)) == pytest.approx((x + 1) / 2, abs=1e-9)
        if k == 0:  # the preset lands on a setting
            assert x == pytest.approx(goal, abs=1e-12)
        elif abs(goal - x_before) <= deadband:
            assert x == x_before
        else:  # toward the setting, never past it
            assert (x - x_before) * (goal - x_before) > 0 and abs(x - x_before) <= abs(goal - x_before) + 1e-12
        if task.batch.S[0, K.S_STATUS] != K.STATUS_RUNNING or task.steps[0] >= task.episode_steps(0):
            break


def test_two_levels_are_the_two_ends_and_a_tie_goes_to_the_stiffer():
    task = line_task(gain_line_levels=2)
    np.testing.assert_array_equal(task.gain_line.snapped(np.array([-7.0, -0.2, 0.0, 1e-9, 0.4, 3.0])),
                                  [-1.0, -1.0, 1.0, 1.0, 1.0, 1.0])
    for a, end in ((-0.01, SOFT), (0.0, STIFF)):
        task.reset_stage(0, 0)
        task.step(np.array([[a]]))
        gains = task.gains_in_force(0)
        assert all(gains[g] == pytest.approx(end[g], rel=1e-9) for g in GAIN_NAMES)


@pytest.mark.parametrize("levels, message", [
    (1, r"gain_line_levels = 1 must be 0 \(a continuous line\) or a whole number of settings in \[2, 101\]"),
    (102, r"gain_line_levels = 102 must be"), (2.0, r"gain_line_levels = 2.0 must be"),
    (True, r"gain_line_levels = True must be"), (-3, r"gain_line_levels = -3 must be"),
])
def test_bad_levels_are_refused_naming_them(levels, message):
    with pytest.raises(ValueError, match=message):
        line_task(gain_line_levels=levels)


def test_levels_without_a_line_are_refused():
    with pytest.raises(ValueError, match="gain_line_levels = 2 needs a gain_line"):
        build_task(gain_line_levels=2)


def test_a_two_setting_env_passes_both_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("contour_gym/Randomized-v1", controller=SOFT, preset_gains=True, target_deadband=1.0,
                   program_preview=True, gain_line=[SOFT, STIFF], gain_line_levels=2)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
