"""envs.action.ActionConfig: its validation messages, the action row it packs for before_step,
its round trip through the env kwargs, and the kernel against a plain-Python reading of the row."""
import json
import math
import re

import gymnasium as gym
import numpy as np
import pytest

import contour_gym  # noqa: F401 - registers the ids
from contour_gym.sim.config import ControllerConfig
from contour_gym.envs.action import ACTION_KWARGS, ActionConfig, as_action
from contour_gym.envs.gains import GAIN_COLUMNS, GAIN_NAMES, PAPER_GAINS, GainMap
from contour_gym.envs.options import build_task
from contour_gym.envs.suites import FixedDraw
from contour_gym.envs.task import ContouringTask
from contour_gym.kernels import env_step as E
from contour_gym.kernels import layout as K

SOFT = {k: v * 0.5 for k, v in PAPER_GAINS.items()}
STIFF = {k: v * 2.0 for k, v in PAPER_GAINS.items()}
GAINS = "gamma, a, b, kappa, mu"

#: (ActionConfig kwargs, the whole message): each is the message the env raised before ActionConfig
BAD = [
    ({"tuned_gains": []}, f"tuned_gains = () must name at least one of {GAINS}"),
    ({"tuned_gains": ["a", "zeta"]}, f"tuned_gains entry 'zeta' is not one of {GAINS}"),
    ({"tuned_gains": ["a", "a"]}, "tuned_gains = ('a', 'a') names a gain twice"),
    ({"tuned_gains": "a"}, f"tuned_gains = 'a' must be a list of gain names from {GAINS}"),
    ({"gain_span": 1.0}, "gain_span = 1.0 is outside the allowed range (1, 1000]"),
    ({"gain_span": 2e3}, "gain_span = 2000.0 is outside the allowed range (1, 1000]"),
    ({"gain_span": float("nan")}, "gain_span = nan must be a finite number"),
    ({"gain_span": "x"}, "gain_span = 'x' is not a number"),
    ({"action_mode": "move"}, "action_mode = 'move' is not one of 'target', 'increment', 'sets'"),
    ({"hold_band": 0.96}, "hold_band = 0.96 is outside the allowed range [0, 0.95]"),
    ({"hold_band": -0.1}, "hold_band = -0.1 is outside the allowed range [0, 0.95]"),
    ({"target_deadband": 1.5}, "target_deadband = 1.5 is outside the allowed range [0, 1]"),
    ({"target_deadband": -1e-3}, "target_deadband = -0.001 is outside the allowed range [0, 1]"),
    ({"preset_gains": 1}, "preset_gains = 1 must be True or False"),
    ({"preset_gains": True, "action_mode": "increment"},
     "preset_gains = True needs action_mode = 'target' (the first action is where the gains start), not 'increment'"),
    ({"gain_line": [SOFT, STIFF]},
     "gain_line needs preset_gains = True: the drive starts on the line, configured before the program runs "
     "(preset_gains = False starts at the controller's gains)"),
    ({"gain_line_levels": 2}, "gain_line_levels = 2 needs a gain_line: the levels are settings on it"),
    ({"preset_gains": True, "gain_line": [SOFT, STIFF], "gain_line_levels": 1},
     "gain_line_levels = 1 must be 0 (a continuous line) or a whole number of settings in [2, 101]"),
    ({"preset_gains": True, "gain_line": [SOFT, STIFF], "gain_line_levels": 2.0},
     "gain_line_levels = 2.0 must be 0 (a continuous line) or a whole number of settings in [2, 101]"),
    ({"preset_gains": True, "gain_line": [SOFT, STIFF], "gain_line_levels": True},
     "gain_line_levels = True must be 0 (a continuous line) or a whole number of settings in [2, 101]"),
    ({"preset_gains": True, "gain_line": "soft"},
     f"gain_line = 'soft' must be a list of two gain settings (dicts of {GAINS}), the ends of the line"),
    ({"preset_gains": True, "gain_line": [SOFT, {"a": 1.0}]},
     f"gain_line[1] = ['a'] must give exactly the tuned gains {GAINS}"),
    ({"preset_gains": True, "gain_line": [SOFT, 3]}, f"gain_line[1] = 3 must give exactly the tuned gains {GAINS}"),
]

#: errors that need the centre (the box around the controller's gains): raised when the task builds the line
BAD_ON_THE_BOX = [
    ({"preset_gains": True, "gain_line": [dict(SOFT, a=1.0), STIFF]},
     "gain_line[0]['a'] = 1.0 must lie in the action box [2.5, 160] around the controller's gains"),
    ({"preset_gains": True, "gain_line": [SOFT, dict(STIFF, mu=float("nan"))]},
     "gain_line[1]['mu'] = nan must lie in the action box [0.015625, 1] around the controller's gains"),
    ({"preset_gains": True, "gain_line": [SOFT, SOFT]},
     f"gain_line = {[SOFT, SOFT]!r} has two equal ends: the line must have a length"),
    ({"preset_gains": True, "gain_line": [SOFT, STIFF], "gain_span": 1.5},
     "gain_line[0]['gamma'] = 10.0 must lie in the action box [13.3333, 30] around the controller's gains"),
]


@pytest.mark.parametrize("kwargs, message", BAD)
def test_bad_action_arguments_raise_the_envs_messages(kwargs, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        ActionConfig(**kwargs)
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        gym.make("contour_gym/Contouring-v1", **kwargs)


@pytest.mark.parametrize("kwargs, message", BAD_ON_THE_BOX)
def test_line_ends_outside_the_box_raise_when_the_task_builds_the_line(kwargs, message):
    config = ActionConfig(**kwargs)  # the ends' names are right: the box needs the controller's gains
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        config.line(config.gain_map(PAPER_GAINS), 0.1)
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        build_task(**kwargs)


def test_gamma_needs_mf_ismc():
    message = ("tuned_gains = ('gamma', 'a') includes gamma, which controller = 'ismc' does not use; "
               "tune it with 'mf-ismc' only")
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        ActionConfig(tuned_gains=("gamma", "a")).check_controller("ismc")
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        build_task(controller="ismc", tuned_gains=["gamma", "a"])
    ActionConfig(tuned_gains=("gamma", "a")).check_controller("mf-ismc")


CONFIGS = [
    ActionConfig(),
    ActionConfig(action_mode="increment", hold_band=0.2),
    ActionConfig(tuned_gains=("mu", "a"), gain_span=4.0, target_deadband=0.05),
    ActionConfig(tuned_gains=("kappa",), action_mode="increment", hold_band=0.0, gain_span=2.5),
    ActionConfig(preset_gains=True, gain_line=(SOFT, STIFF), gain_line_levels=3, target_deadband=0.1),
    ActionConfig(tuned_gains=["gamma", "b"], preset_gains=True, gain_line=[{"gamma": 10, "b": 30.0},
                                                                           {"gamma": 40.0, "b": 12}]),
]


@pytest.mark.parametrize("config", CONFIGS)
def test_packed_row_holds_the_config(config):
    limit = 0.07
    row = config.packed(limit)
    gm = config.gain_map(PAPER_GAINS)
    assert row.dtype == np.float64 and row.shape == (E.action_row_size(len(gm.columns)),)
    assert row[E.AC_LOG_SPAN] == math.log(config.gain_span) == gm.log_span
    assert row[E.AC_MAX_MOVE] == limit / math.log(config.gain_span) == config.max_move(limit)
    assert row[E.AC_INCREMENT] == (1.0 if config.action_mode == "increment" else 0.0)
    assert row[E.AC_HOLD_BAND] == config.hold_band
    # with a gain line the deadband acts on the line's coordinate, never again in the kernel
    assert row[E.AC_DEADBAND] == (0.0 if config.gain_line is not None else config.target_deadband)
    n = int(row[E.AC_N_COLUMNS])
    assert n == sum(len(GAIN_COLUMNS[g]) for g in config.tuned_gains)
    np.testing.assert_array_equal(row[E.AC_COLUMNS::E.AC_FIELDS], gm.columns)
    np.testing.assert_array_equal(row[E.AC_COLUMNS + 1::E.AC_FIELDS], gm.column_source)
    assert config.size == (1 if config.gain_line is not None else len(config.tuned_gains))


@pytest.mark.parametrize("config", CONFIGS)
def test_round_trip_through_the_env_kwargs(config):
    kwargs = config.env_kwargs()
    assert set(kwargs) == set(ACTION_KWARGS)
    assert ActionConfig.from_env_kwargs(kwargs) == config
    assert ActionConfig.from_env_kwargs(json.loads(json.dumps(kwargs))) == config  # JSON-friendly
    env = gym.make("contour_gym/Contouring-v1", **kwargs)
    assert env.unwrapped.task.action == config
    assert env.action_space.shape == (config.size,)


def test_from_env_kwargs_takes_the_action_arguments_and_the_controllers_default():
    kwargs = {"contour": "astroid", "revolutions": 0.5, "hold_band": 0.3, "action_mode": "increment"}
    assert ActionConfig.from_env_kwargs(kwargs) == ActionConfig(hold_band=0.3, action_mode="increment")
    assert ActionConfig.from_env_kwargs({}, "ismc").tuned_gains == ("a", "b", "kappa", "mu")
    assert ActionConfig.from_env_kwargs({"tuned_gains": None}, "vg-ccc").tuned_gains == ("a", "b", "kappa", "mu")
    assert build_task(controller="ismc").action.tuned_gains == ("a", "b", "kappa", "mu")
    # checked values replace the given ones: floats, tuples, copies of the ends
    ends = [dict(SOFT), dict(STIFF)]
    c = ActionConfig(tuned_gains=["a", "b", "gamma", "kappa", "mu"], hold_band=0, preset_gains=True, gain_line=ends,
                     gain_line_levels=np.int64(4))
    ends[0]["a"] = 99.0
    assert c.tuned_gains == ("a", "b", "gamma", "kappa", "mu") and type(c.hold_band) is float
    assert c.gain_line[0]["a"] == SOFT["a"] and type(c.gain_line_levels) is int


def test_the_task_keeps_its_old_settings_readable():
    task = build_task(preset_gains=True, target_deadband=0.2, revolutions=0.1)
    assert (task.action_mode, task.hold_band, task.target_deadband, task.preset_gains) == ("target", 0.5, 0.2, True)
    with pytest.raises(AttributeError):
        task.hold_band = 0.1


def test_a_list_of_names_is_the_default_action_tuning_them():
    assert as_action(["a", "mu"]) == ActionConfig(tuned_gains=("a", "mu"))
    with pytest.raises(ValueError, match="must be an ActionConfig"):
        as_action("a")


def test_the_centre_is_read_each_step():
    """baselines.tune sets task.gain_map.base in place: the zero action's gains follow it."""
    scenario = build_task(suite="validation").scenarios[0]
    draw = FixedDraw(scenario.name, scenario.contour, scenario.feed, scenario.plant)
    task = ContouringTask(1, draw, ControllerConfig(), GAIN_NAMES)
    centre = np.array([15.0, 35.0, 12.0, 1.0, 0.3])
    task.gain_map.base[:] = centre
    task.reset_stage(0, 3)
    task.step(np.zeros((1, 5)))
    np.testing.assert_allclose([task.gains_in_force(0)[g] for g in GAIN_NAMES], centre, rtol=1e-15)


def _before_step_reference(actions, active, preset, last_action, C, A, row, base, gain_change):
    """before_step read off its docstring and the row's layout, in plain Python."""
    log_span, max_move = row[E.AC_LOG_SPAN], row[E.AC_MAX_MOVE]
    increment, hold, deadband = row[E.AC_INCREMENT] != 0.0, row[E.AC_HOLD_BAND], row[E.AC_DEADBAND]
    cols = [(int(row[E.AC_COLUMNS + 2 * c]), int(row[E.AC_COLUMNS + 2 * c + 1]))
            for c in range(int(row[E.AC_N_COLUMNS]))]
    if not np.isfinite(actions).all():
        return False
    for b in range(actions.shape[0]):
        moved = 0.0
        if active[b]:
            for j, x in enumerate(np.clip(actions[b], -1.0, 1.0)):
                if preset[b]:
                    last_action[b, j] = x
                    continue
                if increment:
                    excess = abs(x) - hold
                    step = 0.0 if excess <= 0.0 else math.copysign(max_move * excess / (1.0 - hold), x)
                    step = min(max(last_action[b, j] + step, -1.0), 1.0) - last_action[b, j]
                else:
                    step = x - last_action[b, j]
                    step = 0.0 if abs(step) <= deadband else min(max(step, -max_move), max_move)
                last_action[b, j] += step
                moved += abs(step)
        gain_change[b] = moved * log_span
        for col, j in cols:
            C[b, col] = base[j] * math.exp(log_span * last_action[b, j])
        for c in K.WINDOW_COLUMNS:
            A[b, c] = 0.0
    return True


@pytest.mark.parametrize("config", CONFIGS[:4])
def test_before_step_reads_the_row_as_documented(config):
    rng = np.random.default_rng(5)
    B, n = 4, len(config.tuned_gains)
    row = config.packed(0.1)
    base = config.gain_map(PAPER_GAINS).base
    state = [rng.uniform(-1, 1, (B, n)), rng.normal(size=(B, K.NC)), rng.normal(size=(B, K.NA)), np.zeros(B)]
    twin = [s.copy() for s in state]
    for t in range(30):
        actions = rng.uniform(-1.5, 1.5, (B, n)) * (0.2 if t % 3 == 0 else 1.0)
        actions[rng.random((B, n)) < 0.2] = 0.0
        active = rng.random(B) < 0.8
        preset = rng.random(B) < 0.15
        ok = E.before_step(actions, active, preset, state[0], state[1], state[2], row, base, state[3])
        assert ok and _before_step_reference(actions, active, preset, twin[0], twin[1], twin[2], row, base, twin[3])
        np.testing.assert_array_equal(state[0], twin[0])  # where the gains are: exact arithmetic
        np.testing.assert_allclose(state[1], twin[1], rtol=1e-14, atol=0)  # exp: numba's against math's
        np.testing.assert_array_equal(state[2], twin[2])
        np.testing.assert_allclose(state[3], twin[3], rtol=1e-15, atol=0)
    bad = np.zeros((B, n))
    bad[2, 0] = np.nan
    before = [s.copy() for s in state]
    assert not E.before_step(bad, np.ones(B, bool), np.zeros(B, bool), *state[:3], row, base, state[3])
    for s, s0 in zip(state, before):
        np.testing.assert_array_equal(s, s0)  # nothing changed


def test_gain_map_of_the_config_is_the_old_one():
    config = ActionConfig(tuned_gains=("b", "gamma"), gain_span=5.0)
    centre = dict(PAPER_GAINS, b=31.0)
    old = GainMap(("b", "gamma"), 5.0, paper=centre)
    new = config.gain_map(centre)
    assert new.tuned == old.tuned and new.span == old.span
    np.testing.assert_array_equal(new.base, old.base)
    np.testing.assert_array_equal(new.columns, old.columns)
