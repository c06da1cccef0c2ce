"""The v1 reward: its kernel against a plain-Python twin and a full-rate log, the gain-rate
limit for any action sequence, and the exploits it must not pay for."""
import math

import gymnasium as gym

import contour_gym  # noqa: F401 - registers the ids
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from contour_gym.sim.config import ControllerConfig
from contour_gym.envs import ContouringEnv
from contour_gym.envs.gains import PAPER_GAINS
from contour_gym.envs.options import build_task
from contour_gym.kernels import layout as K


def episode(env, action, seed=0):
    """(return, steps, terminated, last info) of a constant action."""
    env.reset(seed=seed)
    total, n = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(np.asarray(action, np.float32))
        total += r
        n += 1
        if term or trunc:
            return total, n, term, info


def test_kernel_reward_equals_the_plain_python_terms():
    env = gym.make("contour_gym/Randomized-v1", revolutions=0.5)
    cfg = env.unwrapped.task.reward_config
    rng = np.random.default_rng(1)
    env.reset(seed=4)
    seen = set()
    for _ in range(400):
        _, r, term, trunc, info = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
        if term:
            continue
        terms = cfg.terms(info)
        seen |= {k for k, v in terms.items() if v > 0}
        assert r == pytest.approx(-min(sum(terms.values()), cfg.step_cost_max), rel=1e-12, abs=1e-15)
        if trunc:
            env.reset()
    assert {"contour", "tracking", "chatter", "gain_rate"} <= seen


def test_window_figures_equal_a_full_rate_log():
    """chatter, saturation share and lag of each window recomputed from every sample's log."""
    plant = "bench"
    task = build_task(contour="astroid", plant=plant, log_every=1, reward={"lag_tolerance": 0.0})
    task.reset_stage(0, 3)
    u_max = task.scenarios[0].plant.u_max
    rng = np.random.default_rng(0)
    u_prev = np.zeros(2)
    checked_sat = False
    for step in range(60):
        action = np.ones(5) if step > 30 else rng.uniform(-1, 1, 5)  # the top corner saturates the astroid
        task.step(action[None, :])
        log = task.logs[0][-1]
        w = task.window_info(0)
        u = log[:, [K.LOG_U1, K.LOG_U2]]
        du = np.abs(np.diff(np.vstack([u_prev, u]), axis=0))
        u_prev = u[-1]
        assert w["window_chatter"] == pytest.approx(du.mean(), rel=1e-9)
        sat = float(np.mean(np.abs(u) >= u_max))
        assert w["window_saturation_fraction"] == pytest.approx(sat, abs=1e-12)
        checked_sat |= sat > 0
        lag2 = (log[:, K.LOG_XR] - log[:, K.LOG_X]) ** 2 + (log[:, K.LOG_YR] - log[:, K.LOG_Y]) ** 2
        assert w["window_lag_rms"] == pytest.approx(math.sqrt(lag2.mean()), rel=1e-9)
        assert w["window_contour_error_ave"] == pytest.approx(log[:, K.LOG_ESTAR].mean(), rel=1e-9)
    assert checked_sat


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=3, max_size=3), min_size=1, max_size=40),
       st.floats(0.01, 3.0), st.sampled_from([0.0, 0.0, 0.02, 0.3]))
def test_gain_rate_limit_holds_for_any_action_sequence(actions, limit, deadband):
    task = build_task(tuned_gains=("gamma", "a", "kappa"), reward={"gain_rate_limit": limit}, revolutions=0.2,
                      target_deadband=deadband)
    task.reset_stage(0, 0)
    bounds = task.gain_map.bounds()
    prev = np.log(task.gain_map.gains(task.last_action[0]))
    for a in actions:
        where = task.last_action[0].copy()
        task.step(np.array([a]))
        now = np.log(task.gain_map.gains(task.last_action[0]))
        change = np.abs(now - prev)
        assert np.all(change <= limit * (1 + 1e-12) + 1e-15)
        assert task.window_info(0)["gain_change"] == pytest.approx(change.sum(), rel=1e-9, abs=1e-12)
        gains = task.gains_in_force(0)
        for name, (lo, hi) in bounds.items():
            assert lo * (1 - 1e-12) <= gains[name] <= hi * (1 + 1e-12)
        # the gains hold where the clipped action is within the deadband of where they were,
        # and elsewhere head for it: at the limit, or there
        held = np.abs(np.clip(a, -1, 1) - where) <= deadband
        assert np.all(change[held] == 0.0)
        target = np.log(task.gain_map.gains(np.clip(a, -1, 1)))
        reached = np.isclose(now, target, rtol=0, atol=1e-9)
        assert np.all((reached | np.isclose(change, limit, rtol=1e-9))[~held])
        prev = now
        if task.batch.S[0, K.S_STATUS] != K.STATUS_RUNNING or task.steps[0] >= task.episode_steps(0):
            break


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=3, max_size=3), min_size=1, max_size=40),
       st.floats(0.01, 3.0), st.floats(0.0, 0.95))
def test_increment_actions_hold_inside_the_band_and_move_at_most_the_limit(actions, limit, band):
    task = build_task(tuned_gains=("gamma", "a", "kappa"), reward={"gain_rate_limit": limit}, revolutions=0.2,
                      action_mode="increment", hold_band=band)
    task.reset_stage(0, 0)
    span = task.gain_map.log_span
    prev = np.log(task.gain_map.gains(task.last_action[0]))
    for a in actions:
        task.step(np.array([a]))
        now = np.log(task.gain_map.gains(task.last_action[0]))
        change = now - prev
        assert task.window_info(0)["gain_change"] == pytest.approx(np.abs(change).sum(), rel=1e-9, abs=1e-12)
        # the move asked for: none inside the band, growing linearly to the limit at +-1
        x = np.clip(a, -1, 1)
        asked = np.sign(x) * limit * np.maximum(np.abs(x) - band, 0.0) / (1.0 - band)
        # ... granted unless the box's end (ln centre +- ln span) stops it
        expected = np.clip(prev + asked, np.log(task.gain_map.base) - span, np.log(task.gain_map.base) + span) - prev
        assert np.allclose(change, expected, rtol=0, atol=1e-9)
        assert np.all(np.abs(change) <= limit * (1 + 1e-12))
        assert np.all(change[np.abs(x) <= band] == 0.0)
        prev = now
        if task.batch.S[0, K.S_STATUS] != K.STATUS_RUNNING or task.steps[0] >= task.episode_steps(0):
            break


def test_the_zero_action_holds_the_gains_in_either_mode():
    for mode in ("target", "increment"):
        env = ContouringEnv(action_mode=mode)
        env.reset(seed=0)
        for _ in range(5):
            _, _, _, _, info = env.step(np.zeros(5, np.float32))
            assert info["gain_change"] == 0.0
            assert info["gains"] == {"gamma": 20.0, "a": 20.0, "b": 20.0, "kappa": 4.0, "mu": 0.125}


def test_action_mode_and_hold_band_errors_name_the_argument():
    with pytest.raises(ValueError, match="action_mode = 'delta'"):
        ContouringEnv(action_mode="delta")
    with pytest.raises(ValueError, match=r"hold_band = 1.0 is outside the allowed range \[0, 0.95\]"):
        ContouringEnv(action_mode="increment", hold_band=1.0)
    with pytest.raises(ValueError, match=r"target_deadband = -0.1 is outside the allowed range \[0, 1\]"):
        ContouringEnv(target_deadband=-0.1)


def test_a_crash_is_charged_more_than_any_finishing_continuation():
    env = ContouringEnv(controller=ControllerConfig(error_limit=2e-3), plant="lab", contour="astroid")
    env.reset(seed=0)
    rewards = []
    while True:
        _, r, term, trunc, info = env.step(np.ones(5, np.float32))
        rewards.append(r)
        if term or trunc:
            break
    assert term and info["diverged"]
    cap = env.unwrapped.task.reward_config.step_cost_max
    steps = env.unwrapped.task.episode_steps(0)
    # every step's reward is at least -cap, so a continuation from the crash step that finished
    # the run could have returned no less than this
    worst_finish = -cap * (steps - len(rewards) + 1)
    assert rewards[-1] < worst_finish
    assert all(-cap <= r < 0 for r in rewards[:-1])


@pytest.mark.parametrize("plant", ["lab", "bench"])
def test_rail_to_rail_gains_do_not_out_score_the_papers_on_the_astroid(plant):
    """a = b = 80, kappa = 16, mu = 0.03 switches the command rail to rail: it must not pay."""
    rail = {"gamma": 20.0, "a": 80.0, "b": 80.0, "kappa": 16.0, "mu": 0.03}
    paper_env = gym.make("contour_gym/Astroid-v1", plant=plant)
    rail_env = gym.make("contour_gym/Astroid-v1", plant=plant, controller=rail)
    paper_return, _, _, paper_info = episode(paper_env, np.zeros(5))
    rail_return, _, _, rail_info = episode(rail_env, np.zeros(5))
    assert rail_info["metrics"]["chatter"] > 1.5 * paper_info["metrics"]["chatter"]  # it does chatter
    assert rail_return < paper_return


@pytest.mark.parametrize("plant, corner", [("lab", (1, 1, -1, 1, 1)), ("bench", (1, -1, 0, 1, 0))])
def test_a_diverging_constant_policy_returns_less_than_the_papers_gains_on_the_7_cusp_hypocycloid(plant, corner):
    """Fixed gains at a corner of the box (the latest-diverging corner of a search over the
    3^5 grid {-1, 0, 1}) crash part-way; under v0 such runs out-scored the paper's gains."""
    kwargs = dict(contour="hypocycloid", contour_kwargs={"r": 4.0, "n": 7}, omega=math.pi, plant=plant)
    paper_return, paper_steps, paper_term, _ = episode(gym.make("contour_gym/Contouring-v1", **kwargs), np.zeros(5))
    span = 8.0
    gains = {g: v * span ** c for (g, v), c in zip(PAPER_GAINS.items(), corner)}
    crash_return, crash_steps, crash_term, info = episode(
        gym.make("contour_gym/Contouring-v1", controller=gains, gain_span=span, **kwargs), np.zeros(5))
    assert not paper_term and crash_term and info["diverged"]
    assert crash_steps > 0.2 * paper_steps  # it crashes well into the run, not at once
    assert crash_return < paper_return


def test_preset_gains_sets_the_first_decision_at_once_then_rate_limits():
    """preset_gains: the episode's first action is the gains, at no rate cost; the next
    decisions move at most the rate limit and pay for it; a reset presets again."""
    task = build_task(tuned_gains=("gamma", "a", "kappa"), revolutions=0.2, preset_gains=True)
    task.reset_stage(0, 0)
    first = np.array([[0.7, -0.4, 0.2]])
    task.step(first)
    np.testing.assert_array_equal(task.last_action, first)
    assert task.gain_change[0] == 0.0
    limit = task.reward_config.gain_rate_limit / task.gain_map.log_span
    task.step(np.array([[-1.0, 1.0, 0.2]]))
    np.testing.assert_allclose(task.last_action, [[0.7 - limit, -0.4 + limit, 0.2]], rtol=0, atol=1e-15)
    assert task.gain_change[0] == pytest.approx(2 * task.reward_config.gain_rate_limit, rel=1e-12)
    task.reset_stage(0, 0)
    task.step(np.array([[-1.0, 1.0, -1.0]]))
    np.testing.assert_array_equal(task.last_action, [[-1.0, 1.0, -1.0]])


@pytest.mark.parametrize("kwargs, message", [
    ({"preset_gains": "yes"}, "preset_gains = 'yes' must be True or False"),
    ({"preset_gains": True, "action_mode": "increment"}, "preset_gains = True needs action_mode = 'target'"),
])
def test_preset_gains_refuses_what_it_cannot_mean(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace("[", r"\[")):
        build_task(**kwargs)
