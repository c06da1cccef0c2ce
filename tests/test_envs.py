"""The Gymnasium environments: checkers, determinism, extremes, vector env, reference policy, rendering."""
import itertools
import pickle

import gymnasium as gym
import numpy as np
import pytest

import contour_gym
from contour_gym.config import ControllerConfig
from contour_gym.envs import ENV_IDS, ContouringEnv, ContouringVectorEnv
from contour_gym.simulate import Batch, StageSpec

IDS = list(ENV_IDS)


def run_episode(env, actions, seed):
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_checkers_pass(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id)  # with the passive env checker enabled
    env.reset(seed=0)
    env.step(env.action_space.sample())
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)


def test_registration_forms():
    env = gym.make("contour_gym:contour_gym/Circle-v0")
    assert isinstance(env.unwrapped, ContouringEnv)
    venv = gym.make_vec("contour_gym/Circle-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv, ContouringVectorEnv) and venv.num_envs == 3
    env = gym.make("contour_gym/Circle-v0", radius=10.0, feedrate=31.4, plant="lab")
    assert env.reset(seed=0)[1]["contour"] == {"name": "circle", "params": {"radius": 10.0}}


@pytest.mark.parametrize("env_id", ["contour_gym/Circle-v0", "contour_gym/Randomized-v0"])
def test_same_seed_same_episode_and_other_seed_differs(env_id):
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (60, env.action_space.shape[0])).astype(np.float32)
    a = run_episode(env, actions, 7)
    b = run_episode(env, actions, 7)
    c = run_episode(env, actions, 8)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            if isinstance(u, np.ndarray):
                assert np.array_equal(u, v)
            else:
                assert u == v
    assert not all(np.array_equal(x[0], y[0]) for x, y in zip(a, c))


def test_observations_never_share_memory():
    env = gym.make("contour_gym/Circle-v0")
    o0, _ = env.reset(seed=0)
    o1 = env.step(env.action_space.sample())[0]
    o2 = env.step(env.action_space.sample())[0]
    assert not np.shares_memory(o0, o1) and not np.shares_memory(o1, o2)
    venv = gym.make_vec("contour_gym/Circle-v0", num_envs=2, vectorization_mode="vector_entry_point")
    v0, _ = venv.reset(seed=0)
    v1 = venv.step(venv.action_space.sample())[0]
    assert not np.shares_memory(v0, v1)


def _finite_tree(x):
    if isinstance(x, dict):
        return all(_finite_tree(v) for v in x.values())
    if isinstance(x, (list, tuple)):
        return all(_finite_tree(v) for v in x)
    if isinstance(x, (float, int, np.floating, np.integer)):
        return bool(np.isfinite(x))
    if isinstance(x, np.ndarray) and x.dtype.kind in "fiu":
        return bool(np.all(np.isfinite(x)))
    return True


@pytest.mark.parametrize("env_id", IDS)
def test_random_and_corner_actions_run_whole_episodes_finite(env_id):
    env = gym.make(env_id)
    n = env.action_space.shape[0]
    corners = [np.array(c, dtype=np.float32) for c in itertools.product((-1.0, 1.0), repeat=n)]
    rng = np.random.default_rng(1)
    plans = [lambda k, c=c: c for c in corners]  # every corner of the box
    plans.append(lambda k: rng.uniform(-1, 1, n).astype(np.float32))
    plans.append(lambda k: np.full(n, 5.0 * (-1) ** k, dtype=np.float32))  # beyond the box: clipped
    for seed, plan in enumerate(plans):
        obs, info = env.reset(seed=seed)
        assert _finite_tree(info)
        for k in range(1000):
            obs, r, term, trunc, info = env.step(plan(k))
            assert np.all(np.isfinite(obs)) and np.isfinite(r) and _finite_tree(info)
            assert env.observation_space.contains(obs)
            if term or trunc:
                assert "metrics" in info
                break
        assert term or trunc


def test_non_finite_action_raises():
    env = gym.make("contour_gym/Circle-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0, np.nan, 0, 0, 0], dtype=np.float32))


@pytest.mark.parametrize("kwargs, field", [
    ({"radius": -1.0}, "radius"),
    ({"controller": "pid"}, "controller"),
    ({"cee": "magic"}, "cee"),
    ({"plant": "factory"}, "plant"),
    ({"decision_period": 0.00015}, "decision_period"),
    ({"decision_period": 0.0}, "decision_period"),
    ({"tuned_gains": ("gamma", "zeta")}, "tuned_gains"),
    ({"controller": "ismc", "tuned_gains": ("gamma",)}, "tuned_gains"),
    ({"feedrate": float("nan")}, "feedrate"),
    ({"contour": "square"}, "square"),
    ({"render_mode": "ascii"}, "render_mode"),
    ({"revolutions": 0}, "revolutions"),
])
def test_bad_arguments_raise_a_clear_value_error(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ContouringEnv(**kwargs)


def test_zero_action_is_the_paper_gains_and_gains_stay_in_bounds():
    env = ContouringEnv()
    env.reset(seed=0)
    info = env.step(np.zeros(5, np.float32))[4]
    assert info["gains"] == pytest.approx({"gamma": 20.0, "a": 20.0, "b": 20.0, "kappa": 4.0, "mu": 0.125},
                                          rel=1e-15)
    info = env.step(np.ones(5, np.float32))[4]
    assert info["gains"] == pytest.approx({"gamma": 80.0, "a": 80.0, "b": 80.0, "kappa": 16.0, "mu": 0.5})
    info = env.step(-np.ones(5, np.float32))[4]
    assert info["gains"] == pytest.approx({"gamma": 5.0, "a": 5.0, "b": 5.0, "kappa": 1.0, "mu": 0.03125})


@pytest.mark.parametrize("env_id, plant", [("contour_gym/Circle-v0", "lab"), ("contour_gym/Astroid-v0", "ideal"),
                                           ("contour_gym/Astroid-v0", "lab")])
def test_reference_policy_gives_exactly_the_core_metrics(env_id, plant):
    env = gym.make(env_id, plant=plant)
    policy = contour_gym.ReferencePolicy.for_env(env)
    obs, info = env.reset(seed=3)
    done = False
    while not done:
        obs, r, term, trunc, step_info = env.step(policy.predict(obs, deterministic=True)[0])
        done = term or trunc
    task = env.unwrapped.task
    scenario = task.scenarios[0]
    core = Batch([StageSpec(scenario.contour, scenario.feed, scenario.plant, ControllerConfig(), info["noise_seed"])])
    core.run()
    want = core.metrics()[0]
    for key, value in step_info["metrics"].items():
        assert value == want[key], key
    assert step_info["metrics"]["contour_error_ave"] > 0


def test_divergence_terminates_cleanly_with_a_flag():
    env = ContouringEnv(controller=ControllerConfig(error_limit=1e-4), plant="lab")
    env.reset(seed=0)
    for _ in range(300):
        obs, r, term, trunc, info = env.step(np.ones(5, np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        if term or trunc:
            break
    assert term and info["diverged"] and info["metrics"]["diverged"] == 1.0
    assert r == -100.0
    with pytest.raises(RuntimeError):
        env.step(np.zeros(5, np.float32))


@pytest.mark.parametrize("env_id", ["contour_gym/Circle-v0", "contour_gym/Randomized-v0", "contour_gym/PaperSuite-v0"])
def test_vector_env_equals_single_envs_across_autoreset(env_id):
    n, steps, seed = 3, 500, 11
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", revolutions=0.3)
    singles = [gym.make(env_id, revolutions=0.3) for _ in range(n)]
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1, 1, (steps, n, venv.single_action_space.shape[0])).astype(np.float32)
    vobs, _ = venv.reset(seed=seed)
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(vobs, np.stack(sobs))
    done = [False] * n
    resets = 0
    for t in range(steps):
        vobs, vr, vterm, vtrunc, vinfo = venv.step(actions[t])
        for i, e in enumerate(singles):
            if done[i]:  # next-step autoreset: the vector env resets this stage now
                o, _ = e.reset()
                r, term, trunc = 0.0, False, False
                done[i] = False
                resets += 1
            else:
                o, r, term, trunc, _ = e.step(actions[t, i])
                done[i] = term or trunc
            assert np.array_equal(vobs[i], o), (t, i)
            assert vr[i] == r and vterm[i] == term and vtrunc[i] == trunc
    assert resets >= n  # every stage went through at least one autoreset


def test_pickle_round_trip_and_async_vector_env():
    env = gym.make("contour_gym/Astroid-v0")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(5, np.float32))
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    a = env.unwrapped.step(np.full(5, 0.3, np.float32))
    b = clone.step(np.full(5, 0.3, np.float32))
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    venv = gym.vector.AsyncVectorEnv([lambda: gym.make("contour_gym/Circle-v0") for _ in range(2)])
    try:
        obs, _ = venv.reset(seed=0)
        obs, r, term, trunc, _ = venv.step(np.zeros((2, 5), np.float32))
        assert obs.shape == (2, 26) and np.all(np.isfinite(r))
    finally:
        venv.close()


def test_rgb_array_render_and_record_video(tmp_path):
    env = gym.make("contour_gym/Circle-v0", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.zeros(5, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 5  # something is drawn
    pytest.importorskip("moviepy")
    rec = gym.wrappers.RecordVideo(gym.make("contour_gym/Circle-v0", render_mode="rgb_array", revolutions=0.2),
                                   str(tmp_path), episode_trigger=lambda e: True, disable_logger=True)
    rec.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = rec.step(np.zeros(5, np.float32))
        done = term or trunc
    rec.close()
    assert list(tmp_path.glob("*.mp4"))


def test_every_env_class_has_a_card():
    for cls in (ContouringEnv, ContouringVectorEnv):
        doc = cls.__doc__
        for section in ("## Description", "## Action Space", "## Observation Space", "## Rewards",
                        "## Starting State", "## Episode End", "## Arguments", "## Vectorized environment",
                        "## Version History"):
            assert section in doc, section
    assert "next-step mode" in ContouringVectorEnv.__doc__


def test_sb3_adapter_runs_and_resets_like_sb3_expects():
    from agents.sb3_vec_env import SB3VecEnv
    from stable_baselines3.common.vec_env import VecEnv

    venv = SB3VecEnv(ContouringVectorEnv(num_envs=2, revolutions=0.1))
    assert isinstance(venv, VecEnv)
    venv.seed(0)
    obs = venv.reset()
    ended = 0
    for _ in range(40):
        obs, r, done, infos = venv.step(np.zeros((2, 5), np.float32))
        assert obs.shape == (2, 26) and np.all(np.isfinite(obs))
        for i in np.flatnonzero(done):
            assert "terminal_observation" in infos[i] and "metrics" in infos[i]
            ended += 1
    assert ended >= 2


def test_human_render_mode_runs_headless(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")  # no display here: the window code runs on a non-interactive canvas
    env = ContouringEnv(render_mode="human", revolutions=0.05)
    env.reset(seed=0)
    for _ in range(3):
        assert env.step(np.zeros(5, np.float32))[0].shape == (26,)
    assert env.render() is None
    env.close()


def test_controller_fields_as_a_dict_set_what_the_zero_action_means():
    env = ContouringEnv(controller={"gamma": 10.0, "a": 40.0})
    env.reset(seed=0)
    info = env.step(np.zeros(5, np.float32))[4]
    assert info["gains"]["gamma"] == 10.0 and info["gains"]["a"] == 40.0 and info["gains"]["kappa"] == 4.0
    with pytest.raises(ValueError, match="controller"):
        ContouringEnv(controller={"gama": 10.0})
