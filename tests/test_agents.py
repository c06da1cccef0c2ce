"""Training, tuning and evaluation: small runs that must save, load, resume and agree with the core."""
import json
import os

import numpy as np
import pytest

from contour_gym.sim.config import ControllerConfig
from contour_gym.envs import ContouringEnv, RewardConfig
from contour_gym.sim.batch import Batch, StageSpec

pytest.importorskip("stable_baselines3")


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_short_training_saves_loads_and_resumes(tmp_path, algo):
    from agents.train import load_agent, train

    out = str(tmp_path / algo)
    kwargs = dict(timesteps=300, n_envs=2, out=out, checkpoint_freq=100, eval_freq=10_000, progress_bar=False,
                  env_kwargs={"revolutions": 0.2})
    if algo == "sac":
        with open(tmp_path / "sac.toml", "w") as fh:  # a smaller buffer and earlier start keep the test short
            fh.write('algo = "sac"\nbuffer_size = 5000\nlearning_starts = 50\nbatch_size = 32\n'
                     '[policy_kwargs]\nnet_arch = [16, 16]\n')
        kwargs["config"] = str(tmp_path / "sac.toml")
    first = train(algo, **kwargs)
    assert first["num_timesteps"] >= 300
    assert json.load(open(os.path.join(out, "config.json")))["versions"]["stable_baselines3"]
    # the pickles (this run's own); the safe files' actions: tests/test_safe_agent.py
    model, normalizer, _ = load_agent(out, which="final", allow_pickle=True)
    obs = np.random.default_rng(0).uniform(-2, 2, (5, model.observation_space.shape[0])).astype(np.float32)
    a1, _ = model.predict(normalizer.normalize_obs(obs), deterministic=True)
    again, normalizer2, _ = load_agent(out, which="final", allow_pickle=True)
    a2, _ = again.predict(normalizer2.normalize_obs(obs), deterministic=True)
    assert np.array_equal(a1, a2)
    # resume from the newest checkpoint: the step count goes on from there
    resumed = train(algo, resume=out, timesteps=first["num_timesteps"] + 200, progress_bar=False)
    assert resumed["resumed_from_steps"] > 0
    assert 0 < resumed["resumed_from_steps"] <= first["num_timesteps"]
    assert resumed["num_timesteps"] >= first["num_timesteps"] + 200


def test_tuner_is_no_worse_than_its_first_trial_and_resumes(tmp_path):
    pytest.importorskip("optuna")
    from baselines.tune import tune

    out = str(tmp_path / "tune")
    first = tune(3, out_dir=out, n_scenarios=3)
    assert first["objective_cost_per_step"] <= first["first_trial_cost_per_step"]
    assert first["paper"]["cost_per_step"] == pytest.approx(first["first_trial_cost_per_step"], rel=1e-12)
    assert first["trials"] == 3
    second = tune(2, out_dir=out, n_scenarios=3)  # the same default storage: the study continues
    assert second["trials"] == 5
    assert second["objective_cost_per_step"] <= first["objective_cost_per_step"]
    saved = json.load(open(os.path.join(out, "tuned_gains.json")))
    assert set(saved["gains"]) == {"gamma", "a", "b", "kappa", "mu"}


def test_evaluation_of_the_reference_equals_a_direct_core_run():
    from baselines.evaluation import run_suite
    from baselines.policies import make_policy
    from contour_gym.envs.suites import heldout_cases

    rows, _ = run_suite(make_policy("reference"), "heldout", "lab", [4])
    cases = heldout_cases()
    assert [r["contour"] for r in rows] == [c[0] for c in cases]
    # the stage's noise seed comes from the same SeedSequence a ContouringTask uses
    from contour_gym.envs.options import build_task

    task = build_task(num_stages=len(cases), suite="heldout", plant="lab")
    for i in range(len(cases)):
        task.reset_stage(i, 4)
    for i, (name, contour, feed) in enumerate(cases):
        core = Batch([StageSpec(contour, feed, "lab", ControllerConfig(), task.batch.specs[i].seed)])
        core.run()
        m = core.metrics()[0]
        assert rows[i]["metrics"]["contour_error_ave_um"] == 1e3 * m["contour_error_ave"]
        assert rows[i]["metrics"]["contour_error_max_um"] == 1e3 * m["contour_error_max"]
        assert rows[i]["metrics"]["tracking_rms_um"] == 1e3 * m["tracking_rms"]
        assert rows[i]["metrics"]["contour_error_true_ave_um"] == 1e3 * m["contour_error_true_ave"]
        assert rows[i]["metrics"]["chatter_v_per_sample"] == m["chatter"]
        assert rows[i]["metrics"]["saturation_fraction"] == m["saturation_fraction"]
        assert rows[i]["metrics"]["u_peak_v"] == m["u_peak"]


def test_evaluation_rows_carry_the_feasibility_and_infeasible_cases_are_named(capsys):
    from baselines.evaluation import evaluate, infeasible_warnings, run_suite
    from baselines.policies import make_policy
    from contour_gym.sim.config import bench_plant
    from contour_gym.envs.suites import heldout_cases, paper_cases
    from contour_gym.sim.feasibility import feasibility

    # a weak drive: some held-out cases need more than 90 % of its 6 V
    weak = bench_plant(u_max=6.0)
    rows, _ = run_suite(make_policy("reference"), "heldout", weak, [0])
    want = {name: feasibility(c, f, weak) for name, c, f in heldout_cases()}
    assert {r["contour"] for r in rows if not r["feasible"]} == {n for n, w in want.items() if not w["feasible"]}
    assert 0 < sum(not r["feasible"] for r in rows) < len(rows)
    for r in rows:
        assert r["peak_feedforward_v"] == want[r["contour"]]["peak_feedforward_v"]
    lines = infeasible_warnings(rows + rows)  # one line per case, however many seeds and policies
    assert len(lines) == sum(not w["feasible"] for w in want.values())
    assert all("infeasible" in line for line in lines)
    # evaluate (the bench preset by default) warns on stderr of exactly the infeasible paper cases
    rows, _ = evaluate(["reference"], suite="paper", seeds=1)
    err = capsys.readouterr().err
    assert {r["plant"] for r in rows} == {"bench"}
    bad = [name for name, c, f in paper_cases() if not feasibility(c, f, bench_plant())["feasible"]]
    assert [r["contour"] for r in rows if not r["feasible"]] == bad
    assert err.count("warning:") == len(bad) and all(f"'{name}'" in err for name in bad)


def test_tuner_scenarios_default_to_the_bench_plant_and_are_feasible():
    from baselines.tune import training_scenarios
    from contour_gym.sim.config import bench_plant

    from baselines.tune import TUNE_LOAD_SHARE

    scenarios = training_scenarios(40)
    assert all(s.feasibility["feasible"] for s in scenarios)
    # the bench plant, a share of them with a load within the run and nothing else changed
    load_fields = ("disturbance_level", "disturbance_time", "load_windows", "friction_change_factor",
                   "friction_change_time")
    unchanged = {k: v for k, v in bench_plant().as_dict().items() if k not in load_fields}
    assert all({k: v for k, v in s.plant.as_dict().items() if k not in load_fields} == unchanged for s in scenarios)
    loaded = [s.plant != bench_plant() for s in scenarios]
    assert all(("+" in s.name) == load for s, load in zip(scenarios, loaded))
    assert abs(np.mean(loaded) - TUNE_LOAD_SHARE) < 0.25
    assert all(s.plant == bench_plant() for s in training_scenarios(12, load_share=0.0))
    drawn = training_scenarios(12, plant="randomized")
    assert len({s.plant for s in drawn}) == 12 and all(s.feasibility["feasible"] for s in drawn)
    assert [s.name for s in training_scenarios(5)] == [s.name for s in training_scenarios(5)]
    with pytest.raises(ValueError, match="plant"):
        training_scenarios(3, plant="factory")


@pytest.mark.parametrize("spec, message", [
    ("greedy", "not one of"),
    ("tuned:/no/such/file.json", "does not exist"),
    ("agent:/no/such/run", "does not exist"),
])
def test_unknown_policy_or_path_gets_a_clear_error(spec, message):
    from baselines.policies import make_policy

    with pytest.raises(ValueError, match=message):
        make_policy(spec)


def test_unknown_suite_or_plant_gets_a_clear_error():
    from baselines.evaluation import evaluate

    with pytest.raises(ValueError, match="suite"):
        evaluate(["reference"], suite="everything")
    with pytest.raises(ValueError, match="plant"):
        evaluate(["reference"], plant="factory")


def test_tuned_gains_file_is_usable_as_a_policy(tmp_path):
    from baselines.policies import make_policy

    path = tmp_path / "g.json"
    path.write_text(json.dumps({"gains": {"gamma": 40.0, "a": 10.0, "b": 20.0, "kappa": 8.0, "mu": 0.25}}))
    pol = make_policy(f"tuned:{path}")
    action, _ = pol.policy.predict(np.zeros(26, np.float32))
    assert np.array_equal(action, np.zeros(5))  # fixed gains: the zero action of an env centred on them
    env = ContouringEnv(controller=pol.controller, tuned_gains=pol.tuned_gains)
    env.reset(seed=0)
    info = env.step(action.astype(np.float32))[4]
    assert info["gains"] == pytest.approx({"gamma": 40.0, "a": 10.0, "b": 20.0, "kappa": 8.0, "mu": 0.25}, rel=1e-15)


def test_shipped_policies_load_and_act():
    from baselines.policies import SHIPPED_DIR, make_policy
    from contour_gym.envs.gains import GAIN_NAMES as GAIN_NAMES_ALL

    if not os.path.isfile(os.path.join(SHIPPED_DIR, "tuned_gains.json")):
        pytest.skip("no tuned gains shipped")
    tuned = make_policy("tuned")
    assert np.all(np.abs(tuned.policy.action) <= 1.0)
    agent_dir = os.path.join(SHIPPED_DIR, "agent")
    if not os.path.isdir(agent_dir):
        pytest.skip("no agent shipped")
    size = sum(os.path.getsize(os.path.join(agent_dir, f)) for f in os.listdir(agent_dir))
    assert size <= 2 * 1024 * 1024
    agent = make_policy("pretrained")
    obs = np.zeros((3,) + agent.policy.model.observation_space.shape, np.float32)
    a1, _ = agent.policy.predict(obs, deterministic=True)
    a2, _ = agent.policy.predict(obs, deterministic=True)
    config = json.load(open(os.path.join(agent_dir, "config.json")))
    kwargs = config.get("env_kwargs") or {}
    size = 1 if kwargs.get("gain_line") else len(kwargs.get("tuned_gains", GAIN_NAMES_ALL))
    assert a1.shape == (3, size) and np.array_equal(a1, a2) and np.all(np.abs(a1) <= 1.0)
    assert "command" in config


def _tiny(out, **extra):
    kwargs = dict(timesteps=200, n_envs=2, out=out, checkpoint_freq=100, eval_freq=100, progress_bar=False,
                  env_kwargs={"revolutions": 0.2})
    kwargs.update(extra)
    return kwargs


def _snapshot(folder):
    """Every file under folder with its size and modification time."""
    out = {}
    for root, _, files in os.walk(folder):
        for name in files:
            path = os.path.join(root, name)
            st = os.stat(path)
            out[os.path.relpath(path, folder)] = (st.st_size, st.st_mtime_ns)
    return out


def test_train_refuses_a_standing_run_and_bad_arguments_before_writing(tmp_path):
    from agents.train import train

    out = str(tmp_path / "run")
    first = train("ppo", **_tiny(out))
    before = _snapshot(out)
    with pytest.raises(ValueError, match="already holds a run"):
        train("sac", **_tiny(out))  # without --resume or --force: refused
    assert _snapshot(out) == before  # and nothing touched
    fresh = str(tmp_path / "fresh")
    with pytest.raises(ValueError, match="env argument 'foo' is not one of"):
        train("ppo", **_tiny(fresh, env_kwargs={"foo": 1}))  # a bad env kwarg, named
    with pytest.raises(ValueError, match="not a registered environment"):
        train("ppo", **_tiny(fresh, env_id="contour_gym/Nope-v0"))
    with pytest.raises(ValueError, match="max_minutes"):
        train("ppo", **_tiny(fresh, max_minutes=-1))
    assert not os.path.exists(fresh)  # no folder left behind
    # --force replaces the run whole: no checkpoint of the old one survives
    replaced = train("ppo", **_tiny(out, seed=7, force=True))
    assert replaced["seed"] == 7 and json.load(open(os.path.join(out, "config.json")))["seed"] == 7
    assert first["num_timesteps"] == replaced["num_timesteps"]


def test_resume_keeps_the_configuration_target_and_history(tmp_path):
    from agents.train import train

    out = str(tmp_path / "run")
    first = train("ppo", **_tiny(out, command_line="contour-gym train --algo ppo --out run --timesteps 200"))
    config = open(os.path.join(out, "config.json")).read()
    saved = json.loads(config)
    assert saved["command"] == "contour-gym train --algo ppo --out run --timesteps 200"
    assert saved["date"] and saved["host"] and "git_commit" in saved
    history = np.load(os.path.join(out, "eval", "evaluations.npz"))["timesteps"]
    assert len(history) >= 1
    # a resume with no new target keeps the saved one (200 steps: already done, so it stops at once)
    again = train("ppo", resume=out, progress_bar=False)
    assert again["timesteps"] == 200 and again["num_timesteps"] == first["num_timesteps"]
    # a new target runs on; the configuration file is never rewritten; the evaluations carry on
    more = train("ppo", resume=out, timesteps=first["num_timesteps"] + 200, progress_bar=False)
    assert more["num_timesteps"] >= first["num_timesteps"] + 200
    assert open(os.path.join(out, "config.json")).read() == config
    status = json.load(open(os.path.join(out, "status.json")))
    assert status["timesteps_target"] == first["num_timesteps"] + 200 and status["resumed_from_steps"] > 0
    resumed_history = np.load(os.path.join(out, "eval", "evaluations.npz"))["timesteps"]
    assert list(resumed_history[:len(history)]) == list(history) and len(resumed_history) > len(history)
    assert status["best_mean_reward"] >= first["best_mean_reward"]


def test_resume_falls_back_past_a_broken_checkpoint_and_refuses_without_one(tmp_path):
    from agents.train import _checkpoints, train

    out = str(tmp_path / "run")
    first = train("ppo", **_tiny(out))
    (_, newest), (before_steps, _) = _checkpoints(out)[:2]
    with open(newest, "wb") as fh:
        fh.write(b"PK\x03\x04 interrupted")  # a write cut short
    resumed = train("ppo", resume=out, timesteps=first["num_timesteps"] + 100, progress_bar=False)
    assert resumed["resumed_from_steps"] == before_steps  # the one before the broken checkpoint
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="holds no config.json"):
        train("ppo", resume=str(empty), progress_bar=False)
    bare = str(tmp_path / "bare")
    os.makedirs(bare)
    with open(os.path.join(bare, "config.json"), "w") as fh:
        json.dump(json.load(open(os.path.join(out, "config.json"))), fh)
    with pytest.raises(ValueError, match="no checkpoint yet"):
        train("ppo", resume=bare, progress_bar=False)


def test_an_agent_without_its_normaliser_is_refused(tmp_path):
    import shutil

    from agents.train import load_agent
    from baselines.policies import SHIPPED_DIR

    agent = tmp_path / "agent"
    shutil.copytree(os.path.join(SHIPPED_DIR, "agent"), agent)
    load_agent(str(agent), allow_pickle=True)  # whole: loads
    os.remove(agent / "best_vecnormalize.pkl")
    with pytest.raises(ValueError, match="best_vecnormalize.pkl"):
        load_agent(str(agent), allow_pickle=True)  # the safe files' own: tests/test_safe_agent.py


def test_training_logs_episode_returns_and_contour_metrics_to_tensorboard(tmp_path):
    import glob

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from agents.train import train

    out = str(tmp_path / "run")
    summary = train("ppo", **_tiny(out, timesteps=600))
    last = summary["last_evaluation"]
    assert last["contour_error_ave_um"] > 0 and 0 <= last["saturation_fraction"] <= 1 and last["chatter_v_per_sample"] > 0
    tags = set()
    for path in glob.glob(os.path.join(out, "tb", "**", "events.*"), recursive=True):
        acc = EventAccumulator(path)
        acc.Reload()
        tags |= set(acc.Tags()["scalars"])
    assert {"rollout/ep_rew_mean", "eval/contour_error_ave_um", "eval/chatter_v_per_sample",
            "eval/saturation_fraction", "eval/contour_error_true_ave_um"} <= tags


def test_policy_aggregates_are_means_over_contours_and_seeds():
    from baselines.evaluation import AGGREGATE_KEYS, policy_aggregates

    def row(policy, value, diverged=False):
        return {"policy": policy, "metrics": dict({k: value for k in AGGREGATE_KEYS}, diverged=diverged)}

    rows = [row("a", 1.0), row("a", 3.0, True), row("b", 5.0)]
    agg = {a["policy"]: a for a in policy_aggregates(rows)}
    assert agg["a"]["contour_error_ave_um"] == 2.0 and agg["a"]["runs"] == 2 and agg["a"]["diverged"] == 1
    assert agg["b"]["chatter_v_per_sample"] == 5.0 and agg["b"]["diverged"] == 0


def test_gain_rate_against_hand_computed_switching():
    """gain_rate is the mean |change of ln gain| per decision and tuned gain: 0 for constant gains,
    and for actions flipping between +1 and -1 every decision exactly the rate limit (0.1 in ln
    gain): each decision the gains head for the other end and get 0.1 of the way."""
    from baselines.evaluation import run_suite
    from baselines.policies import NamedPolicy, make_policy
    from contour_gym.envs.gains import GAIN_NAMES

    class Flipping:
        def __init__(self):
            self.sign = 1.0

        def predict(self, obs, deterministic=True):
            self.sign = -self.sign
            return np.full((obs.shape[0], len(GAIN_NAMES)), -self.sign), None

    still, _ = run_suite(make_policy("reference"), "heldout", "bench", [0])
    assert all(r["metrics"]["gain_rate"] == 0.0 for r in still)
    flip, _ = run_suite(NamedPolicy("flip", "mf-ismc", tuple(GAIN_NAMES), Flipping()), "heldout", "bench", [0])
    from contour_gym.envs.suites import heldout_cases

    steps = {name: -(-feed.n_samples // 100) for name, _, feed in heldout_cases()}  # 10 ms decisions
    checked = 0
    for r in flip:
        if r["metrics"]["diverged"]:
            continue
        assert steps[r["contour"]] > 1
        assert r["metrics"]["gain_rate"] == pytest.approx(RewardConfig().gain_rate_limit, rel=1e-12)
        checked += 1
    assert checked > 0


def test_the_evaluation_env_runs_the_trained_objective_and_action_space(tmp_path):
    """env kwargs beyond the scenario (tuned gains, reward, controller) reach the evaluation env:
    with two tuned gains and a re-priced reward it evaluates a 2-entry action under that reward."""
    from agents.train import train

    kwargs = {"revolutions": 0.2, "tuned_gains": ["gamma", "a"], "reward": {"gain_rate_weight": 0.0},
              "action_mode": "increment", "hold_band": 0.9}
    out = str(tmp_path / "run")
    result = train("ppo", **_tiny(out, env_kwargs=kwargs))
    assert result["num_timesteps"] >= 200
    evaluations = np.load(os.path.join(out, "eval", "evaluations.npz"))
    assert len(evaluations["timesteps"]) >= 1
    from baselines.policies import make_policy

    agent = make_policy(f"agent:{out}")
    assert agent.tuned_gains == ("gamma", "a")
    # everything but the scenario reaches evaluation, so the actions mean what they meant in training
    assert agent.task_kwargs == {"reward": {"gain_rate_weight": 0.0}, "action_mode": "increment", "hold_band": 0.9}
    action, _ = agent.policy.predict(np.zeros((1, 23), np.float32))
    assert action.shape == (1, 2)
    from baselines.evaluation import run_suite

    rows, _ = run_suite(agent, "validation", "bench", [0])  # evaluate runs it with its own action space
    assert len(rows) == 8 and all(np.isfinite(r["metrics"]["contour_error_ave_um"]) for r in rows)


def test_evaluation_runs_a_policy_in_its_own_action_mode():
    """A constant action of 0.5 holds the gains in increment mode with a hold band of 0.9, and
    moves them (at the rate limit, toward the target) in target mode."""
    from baselines.evaluation import run_suite
    from baselines.policies import NamedPolicy
    from contour_gym.envs.gains import GAIN_NAMES
    from contour_gym.envs.policies import ConstantPolicy

    half = ConstantPolicy(np.full(5, 0.5))
    held, _ = run_suite(NamedPolicy("held", "mf-ismc", tuple(GAIN_NAMES), half,
                                    {"action_mode": "increment", "hold_band": 0.9}), "validation", "bench", [0])
    moved, _ = run_suite(NamedPolicy("moved", "mf-ismc", tuple(GAIN_NAMES), half), "validation", "bench", [0])
    assert all(r["metrics"]["gain_rate"] == 0.0 for r in held)
    assert all(r["metrics"]["gain_rate"] > 0.0 for r in moved)


def test_tuner_workers_started_together_share_one_local_study(tmp_path):
    """Two tune-gains processes started at once on a new --out: neither fails, no trial is
    lost, no two trials propose the same gains, and the paper's gains run once."""
    pytest.importorskip("optuna")
    import subprocess
    import sys

    import optuna

    out = tmp_path / "tune"
    cmd = [sys.executable, "-m", "contour_gym", "tune-gains", "--trials", "4", "--scenarios", "1", "--no-progress",
           "--out", str(out)]
    workers = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [w.communicate(timeout=600) for w in workers]
    assert [w.returncode for w in workers] == [0, 0], [err for _, err in results]
    from baselines.tune import local_storage

    study = optuna.load_study(study_name="contour-gym-fixed-gains", storage=local_storage(str(out)))
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(done) == len(study.trials) == 8
    params = [tuple(round(t.params[g], 12) for g in ("gamma", "a", "b", "kappa", "mu")) for t in done]
    assert len(set(params)) == 8
    assert params.count((0.0, 0.0, 0.0, 0.0, 0.0)) == 1
    saved = json.load(open(out / "tuned_gains.json"))
    assert saved["trials"] >= 4 and saved["objective_cost_per_step"] >= study.best_value


def test_a_gain_line_agent_trains_and_evaluates_on_its_one_entry_action(tmp_path):
    """ppo_line.toml on a gain_line env: its exploration stays inside the deadband it is meant
    for (under 1 % of Gaussian draws leave 1.0), the policy acts on one entry, and evaluation
    runs it on the line it trained on."""
    import math

    from agents.train import load_hyperparams, train
    from baselines.evaluation import run_suite
    from baselines.policies import make_policy

    toml = os.path.join(os.path.dirname(__file__), "..", "agents", "hyperparams", "ppo_line.toml")
    hp = load_hyperparams("ppo", toml)
    std = math.exp(hp["policy_kwargs"]["log_std_init"])
    assert math.erfc(1.0 / (std * math.sqrt(2))) < 0.01
    soft = {"gamma": 19.0, "a": 28.5, "b": 7.9, "kappa": 0.81, "mu": 0.0148}
    stiff = {"gamma": 4.4, "a": 90.7, "b": 35.1, "kappa": 0.52, "mu": 0.0183}
    kwargs = {"revolutions": 0.2, "controller": soft, "preset_gains": True, "target_deadband": 1.0,
              "gain_line": [soft, stiff]}
    out = str(tmp_path / "run")
    train("ppo", **_tiny(out, env_kwargs=kwargs, config=toml))
    agent = make_policy(f"agent:{out}")
    assert agent.task_kwargs["gain_line"] == [soft, stiff]
    action, _ = agent.policy.predict(np.zeros((1, agent.policy.model.observation_space.shape[0]), np.float32))
    assert action.shape == (1, 1)
    rows, _ = run_suite(agent, "validation", "bench", [0])
    assert len(rows) == 8 and all(np.isfinite(r["metrics"]["contour_error_ave_um"]) for r in rows)


def test_a_preset_agent_chooses_one_setting_per_run(tmp_path):
    """ppo_preset.toml on the two-setting line with one decision per run: nothing follows the
    decision to bootstrap from (gamma 0), each episode is one step, and on every validation
    case the agent runs exactly one of the two settings, set at rest (no gain change)."""
    from agents.train import load_hyperparams, train
    from baselines.evaluation import run_suite
    from baselines.policies import make_policy
    from contour_gym.envs.options import build_task

    toml = os.path.join(os.path.dirname(__file__), "..", "agents", "hyperparams", "ppo_preset.toml")
    assert load_hyperparams("ppo", toml)["gamma"] == 0.0
    soft = {"gamma": 19.0, "a": 28.5, "b": 7.9, "kappa": 0.81, "mu": 0.0148}
    stiff = {"gamma": 4.4, "a": 90.7, "b": 35.1, "kappa": 0.52, "mu": 0.0183}
    kwargs = {"revolutions": 0.2, "controller": soft, "preset_gains": True, "target_deadband": 1.0,
              "program_preview": True, "decision_period": 10.0, "gain_line": [soft, stiff], "gain_line_levels": 2}
    task = build_task(num_stages=4, suite="randomized", **kwargs)
    for i in range(4):
        task.reset_stage(i, i)
        assert task.episode_steps(i) == 1
    out = str(tmp_path / "run")
    train("ppo", **_tiny(out, timesteps=32, checkpoint_freq=16, eval_freq=16, env_kwargs=kwargs, config=toml))
    rows, traces = run_suite(make_policy(f"agent:{out}"), "validation", "bench", [0], record=True)
    assert len(rows) == 8
    settings = [np.array([setting[g] for g in traces[0]["gain_names"]]) for setting in (soft, stiff)]
    for row, trace in zip(rows, traces):
        assert np.isfinite(row["metrics"]["contour_error_ave_um"]) and row["metrics"]["gain_rate"] == 0.0
        assert len(trace["gains"]) == 1
        assert any(np.allclose(trace["gains"][0], setting, rtol=1e-9, atol=0) for setting in settings)


def test_kernel_threads_runs_the_training_with_that_many_numba_threads(tmp_path, capsys, monkeypatch):
    """`train --kernel-threads 1` trains in a child started with NUMBA_NUM_THREADS=1; the run's
    config.json records the threads numba had there (read from numba, not from the option)."""
    import numba

    from contour_gym.cli import main

    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    common = ["train", "--algo", "ppo", "--timesteps", "64", "--n-envs", "2", "--checkpoint-freq", "64",
              "--eval-freq", "100000", "--no-progress", "--env-kwargs", '{"revolutions": 0.2}']
    own = numba.config.NUMBA_NUM_THREADS  # this process's pool, fixed when numba was imported
    other = 1 if own != 1 else 2  # a count this process does not have, so only the child can report it
    out = tmp_path / "other"
    assert main(common + ["--out", str(out), "--kernel-threads", str(other)]) == 0
    config = json.load(open(out / "config.json"))
    assert config["kernel_threads"] == other
    assert f"--kernel-threads {other}" in config["command"]
    plain = tmp_path / "plain"  # without the option the run stays in this process
    assert main(common + ["--out", str(plain)]) == 0
    assert json.load(open(plain / "config.json"))["kernel_threads"] == own
    capsys.readouterr()
    bad = tmp_path / "bad"
    assert main(common + ["--out", str(bad), "--kernel-threads", "0"]) == 2
    assert "--kernel-threads = 0 must be in [1, 256]" in capsys.readouterr().err
    assert not bad.exists()
