"""Agents with memory (issue 25): RecurrentPPO (sb3-contrib) and the history window.

The truths: sb3-contrib's own RecurrentPPO.predict over a run with its state carried (the safe
files must give its bits); windows built by hand from the raw observations (zeros before a
run's start, the oldest first, zeroed at each reset) for the vector env adapter, gymnasium's
FrameStackObservation and the evaluation's agent alike; and two evaluations of the same seed.
"""
import json
import os

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from agents import safe_agent  # noqa: E402
from agents.configs import load_hyperparams  # noqa: E402
from agents.history import check_history, history_env  # noqa: E402
from agents.models import build_model, make_vec_env  # noqa: E402
from baselines.policies import AgentPolicy, make_policy  # noqa: E402

#: short runs (about 23 decisions of 10 ms), so a few dozen steps cross several resets
SHORT = {"mdp": "v2", "revolutions": 0.05}


def hand_windows(raw, starts, k):
    """The windows of k observations of a run of raw observations, a new run where starts is
    True: plain Python, one row at a time."""
    out, window = [], None
    for obs, start in zip(raw, starts):
        if start or window is None:
            window = [np.zeros_like(obs)] * k
        window = window[1:] + [obs]
        out.append(np.concatenate(window))
    return np.array(out)


def _rollout(venv, actions):
    """(observations, dones) of the vector env under the given actions, from its reset."""
    obs = [venv.reset()]
    dones = [np.ones(venv.num_envs, dtype=bool)]
    for a in actions:
        o, _, d, infos = venv.step(a)
        obs.append(o)
        dones.append(d)
    return np.array(obs), np.array(dones), infos


def test_the_vector_env_windows_are_the_raw_observations_stacked_by_hand():
    k, n, steps = 3, 2, 60
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, n, 5)).astype(np.float32)
    raw, dones, _ = _rollout(make_vec_env("contour_gym/Circle-v2", n, 7, SHORT), actions)
    stacked_env = make_vec_env("contour_gym/Circle-v2", n, 7, SHORT, history=k)
    assert stacked_env.observation_space.shape == (k * raw.shape[-1],)
    stacked, dones_k, _ = _rollout(stacked_env, actions)
    assert np.array_equal(dones, dones_k) and dones[1:].sum() >= 2 * n  # runs did end and restart
    for i in range(n):  # an ended stage's next observation is its new run's first: a new window
        assert np.array_equal(stacked[:, i], hand_windows(raw[:, i], dones[:, i], k))
    assert all(stacked_env.observation_space.contains(row) for row in stacked.reshape(-1, stacked.shape[-1]))


def test_the_terminal_observation_is_the_ended_run_s_last_window():
    k, n = 4, 1
    raw_env = make_vec_env("contour_gym/Circle-v2", n, 3, SHORT)
    env = make_vec_env("contour_gym/Circle-v2", n, 3, SHORT, history=k)
    zero = np.zeros((n, 5), dtype=np.float32)
    raw, window = [raw_env.reset()[0]], env.reset()
    while True:
        o, _, d, info = raw_env.step(zero)
        window, _, d_k, info_k = env.step(zero)
        assert d == d_k
        if d[0]:
            raw.append(info[0]["terminal_observation"])
            break
        raw.append(o[0])
    assert np.array_equal(info_k[0]["terminal_observation"], hand_windows(raw, [True] + [False] * (len(raw) - 1), k)[-1])
    assert np.array_equal(window[0, :-raw[0].size], np.zeros((k - 1) * raw[0].size))  # the new run's window


def test_a_single_env_window_is_frame_stack_flattened_and_passes_both_check_envs():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    k = 3
    env = history_env(gym.make("contour_gym/Circle-v2", revolutions=0.05), k)
    plain = gym.make("contour_gym/Circle-v2", revolutions=0.05)
    obs, _ = env.reset(seed=5)
    raw = [plain.reset(seed=5)[0]]
    windows, starts = [obs], [True]
    for t in range(40):
        a = np.full(5, 0.3 * np.sin(t), dtype=np.float32)
        obs, _, term, trunc, _ = env.step(a)
        o, _, term_p, trunc_p, _ = plain.step(a)
        assert (term, trunc) == (term_p, trunc_p)
        windows.append(obs)
        raw.append(o)
        starts.append(False)
        if term or trunc:
            windows.append(env.reset(seed=t)[0])
            raw.append(plain.reset(seed=t)[0])
            starts.append(True)
    assert sum(starts) >= 2
    assert np.array_equal(np.array(windows), hand_windows(raw, starts, k))
    gym_check_env(history_env(gym.make("contour_gym/Circle-v2", revolutions=0.05), k), skip_render_check=True)
    sb3_check_env(history_env(gym.make("contour_gym/Circle-v2", revolutions=0.05), k), warn=False)


def test_a_bad_history_is_refused_naming_it():
    assert check_history(None) == 1
    for bad in (0, -2, 1.5, True, "4", 10_000):
        with pytest.raises(ValueError, match="history = .* must be an integer in"):
            check_history(bad)


def _recurrent_model(n=2, seed=0):
    from stable_baselines3.common.vec_env import VecNormalize

    env = VecNormalize(make_vec_env("contour_gym/Circle-v2", n, seed, SHORT), gamma=0.99)
    hp = dict(load_hyperparams("recurrent_ppo"), n_steps=32, batch_size=32)
    model = build_model("recurrent_ppo", env, hp, seed, None)
    model.learn(64)  # weights off their initialisation, statistics off zero
    env.training = False
    return model, env


def test_the_safe_recurrent_policy_predicts_the_model_s_bits_over_a_run_with_its_state(tmp_path):
    model, env = _recurrent_model()
    safe_agent.save_safe_agent(str(tmp_path), model, env, which="final")
    spec = json.loads((tmp_path / "policy.json").read_text())
    assert spec["policy_class"] == "RecurrentActorCriticPolicy" and spec["algo"] == "recurrent_ppo"
    assert (spec["kwargs"]["lstm_hidden_size"], spec["kwargs"]["n_lstm_layers"]) == (64, 1)
    policy, normalizer = safe_agent.load_safe_agent(str(tmp_path), "final")
    obs, start = env.reset(), np.ones(env.num_envs, dtype=bool)
    ours = theirs = None
    seen = []
    for _ in range(50):
        x = normalizer.normalize_obs(env.get_original_obs())  # the raw observation, normalised from the file
        assert np.array_equal(x, obs)
        a, theirs = model.predict(obs, theirs, start, deterministic=True)
        b, ours = policy.predict(x, ours, start, deterministic=True)
        assert a.dtype == b.dtype and np.array_equal(a, b)
        assert all(np.array_equal(s, t) for s, t in zip(theirs, ours))
        seen.append(a)
        obs, _, start, _ = env.step(a)
    assert len(np.unique(np.array(seen).round(6))) > 10  # the run did move the actions
    # a start in the middle of a run: that stage's state is the fresh one, the other's carried
    a_fresh, s_fresh = policy.predict(obs, None, None, True)
    a_mid, s_mid = policy.predict(obs, ours, np.array([True, False]), True)
    a_kept, s_kept = policy.predict(obs, ours, np.zeros(2, bool), True)
    assert np.array_equal(a_mid[0], a_fresh[0]) and np.array_equal(a_mid[1], a_kept[1])
    assert np.array_equal(s_mid[0][:, 0], s_fresh[0][:, 0]) and np.array_equal(s_mid[0][:, 1], s_kept[0][:, 1])
    assert not np.array_equal(s_kept[0][:, 0], s_fresh[0][:, 0])  # the carried state is not the fresh one


def _tiny_run(tmp_path, name, **kw):
    from agents.train import train

    out = str(tmp_path / name)
    train(timesteps=256, n_envs=2, seed=1, out=out, progress_bar=False, checkpoint_freq=10_000, eval_freq=128,
          env_id="contour_gym/Circle-v2", env_kwargs={"mdp": "v2"}, **kw)
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A tiny recurrent_ppo run and a tiny PPO run with a window of 3 (256 steps, 2 stages)."""
    tmp = tmp_path_factory.mktemp("memory_runs")
    return {"recurrent": _tiny_run(tmp, "rppo", algo="recurrent_ppo"),
            "history": _tiny_run(tmp, "hist", algo="ppo", history=3)}


def test_the_tiny_runs_record_their_memory(runs):
    rec = json.load(open(os.path.join(runs["recurrent"], "config.json")))
    hist = json.load(open(os.path.join(runs["history"], "config.json")))
    assert rec["algo"] == "recurrent_ppo" and "history" not in rec
    assert hist["history"] == 3 and "--history 3" in hist["command"]
    for run in runs.values():  # the validation evaluations ran on the same memory (a best model saved)
        assert os.path.isfile(os.path.join(run, "best_policy.json"))
        status = json.load(open(os.path.join(run, "status.json")))
        assert status["num_timesteps"] >= 256 and status["evaluations"]["timesteps"]
    agent = AgentPolicy(runs["history"])
    assert (agent.history, agent.obs_size, agent.recurrent) == (3, 48, False)
    assert AgentPolicy(runs["recurrent"]).recurrent


def test_the_history_agent_sees_the_windows_training_built(runs):
    """AgentPolicy's window (its state) is the hand-built window of the raw observations, and its
    actions are the policy's on that window normalised; a start mid-run restarts one stage's."""
    agent = AgentPolicy(runs["history"])
    env = make_vec_env("contour_gym/Circle-v2", 2, 11, SHORT)
    raw, starts, state, start = [env.reset()], [np.ones(2, bool)], None, np.ones(2, bool)
    for _ in range(30):
        a, state = agent.predict(raw[-1], state, start)
        expected = np.stack([hand_windows(np.array(raw)[:, i], np.array(starts)[:, i], 3)[-1] for i in range(2)])
        assert np.array_equal(state.window, expected)
        b, _ = agent.model.predict(agent.normalizer.normalize_obs(expected), deterministic=True)
        assert np.array_equal(a, b)
        o, _, start, _ = env.step(a)
        raw.append(o)
        starts.append(start)
    _, mid = agent.predict(raw[-1], state, np.array([True, False]))
    assert np.array_equal(mid.window[0], np.concatenate([np.zeros(96, np.float32), raw[-1][0]]))
    assert np.array_equal(mid.window[1, :96], state.window[1, 48:])


@pytest.mark.parametrize("which", ["recurrent", "history"])
def test_evaluate_runs_an_agent_with_memory_the_same_twice(runs, which):
    from baselines.evaluation import evaluate

    rows, _ = evaluate([f"agent:{runs[which]}"], suite="paper", seeds=1)
    again, _ = evaluate([f"agent:{runs[which]}"], suite="paper", seeds=1)
    assert rows and all(np.isfinite(r["metrics"]["contour_error_ave_um"]) for r in rows)
    assert json.dumps(rows) == json.dumps(again)  # the memory starts afresh at each run's start


def test_the_evaluation_passes_episode_start_at_the_first_step_only(runs):
    from baselines.evaluation import deterministic_actions

    named = make_policy(f"agent:{runs['recurrent']}")
    calls = []
    inner = named.policy.predict
    named.policy.predict = lambda obs, state=None, episode_start=None, deterministic=True: (
        calls.append((state is None, episode_start.copy())) or inner(obs, state, episode_start, deterministic))
    act = deterministic_actions(named, 2)
    obs = np.zeros((2, 48), dtype=np.float32)
    first, second = act(obs), act(obs)
    assert calls[0][0] and calls[0][1].all() and not calls[1][0] and not calls[1][1].any()
    assert first.shape == (2, 5) and not np.array_equal(first, second)  # the state moved on


def test_the_train_command_passes_history_only_when_given(monkeypatch):
    import agents.train
    from agents import commands

    seen = {}
    monkeypatch.setattr(agents.train, "train", lambda *a, **k: seen.update(k) or
                        {"algo": "ppo", "env_id": "e", "num_timesteps": 0, "command": "c"})
    assert commands.main(["train", "--config", "machining_ppo_hist", "--out", "d"]) == 0
    assert seen["history"] is None  # the file's 16 stands
    assert commands.main(["train", "--config", "machining_ppo", "--history", "4", "--out", "d"]) == 0
    assert seen["history"] == 4


def test_a_family_task_is_validated_as_registered_on_its_own_validation_suite():
    """Training on a family id without ``mdp`` in its env_kwargs: the validation env is MDP v2 on the
    family's own validation suite, with the spaces the training env has (it ran MDP v1's 26-entry
    observation against the policy's 48 before), and a v1 id is validated as it always was."""
    from agents.models import make_vec_env, validation_env_kwargs
    from contour_gym.envs.options import evaluation_task

    eval_id, task, suite = evaluation_task("contour_gym/Machining-v0", {})
    assert (eval_id, suite) == ("contour_gym/Contouring-v2", "machining-val")
    assert task["mdp"] == "v2" and task["decision_period"] == 0.01
    train_env = make_vec_env("contour_gym/Machining-v0", 1, 0, {})
    eval_env = make_vec_env(eval_id, 1, 0, validation_env_kwargs(task), suite=suite)
    assert eval_env.observation_space == train_env.observation_space
    assert eval_env.action_space == train_env.action_space
    assert evaluation_task("contour_gym/Randomized-v1", {"plant": "bench"})[0::2] == ("contour_gym/Contouring-v1",
                                                                                      "validation")
    assert evaluation_task("contour_gym/Disturbances-v1", {})[2] == "disturbances-v1-val"


def test_an_id_time_limit_restarts_with_each_episode_of_the_sb3_adapter():
    """Every episode under a time limit of 5 steps lasts 5 steps through the SB3 adapter's own
    resets (before, a stage's limit kept counting across episodes, so after its first 5 steps
    every episode was truncated after one)."""
    import gymnasium as gym

    from agents.sb3_vec_env import SB3VecEnv

    venv = gym.make_vec("contour_gym/Circle-v2", num_envs=2, vectorization_mode="vector_entry_point",
                        max_episode_steps=5)
    env = SB3VecEnv(venv)
    env.reset()
    lengths, current = [], np.zeros(2, dtype=int)
    for _ in range(23):
        _, _, done, infos = env.step(np.zeros((2,) + env.action_space.shape, dtype=np.float32))
        current += 1
        for i in np.flatnonzero(done):
            assert infos[i]["TimeLimit.truncated"]
            lengths.append(int(current[i]))
            current[i] = 0
    assert lengths == [5] * 8
