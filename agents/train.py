"""Train stable-baselines3 agents on the native vector env (`contour-gym train`), and load a
trained agent back.

An interrupted run resumes from its newest readable checkpoint (`--resume DIR`), so at most one
checkpoint interval of work is lost; its configuration is never rewritten, its step target is
kept unless a new one is given, and its evaluation history and best reward carry on. A folder
that already holds a run is refused unless ``resume`` or ``force`` says what to do with it,
and every argument (the env and its kwargs included) is checked before anything is written.
What a run folder holds: agents/run_folder.py. The .zip and .pkl files are pickles that can run
code when loaded: load only your own.

The parts, one idea each: agents/configs.py (training configurations and hyperparameter files),
agents/models.py (the SB3 algorithms and the env they train on), agents/run_folder.py (a run's
files, checkpoints and record), agents/callbacks.py (evaluation, best-model statistics, time
limit). Their public names used by baselines, benchmarks and tests are re-exported here.
"""
import datetime
import json
import os
import shlex
import shutil
import socket
import time
from typing import Any, Dict, Optional, Tuple

import numpy as np

from agents.callbacks import N_EVAL, evaluation_callback, restore_eval_history, stop_after
from agents.configs import CONFIGS_DIR, HYPERPARAMS_DIR, OPTIONS, load_hyperparams, resolve_config
from agents.models import ALGOS, build_model, check_env_id, make_vec_env, model_class
from agents.run_folder import (
    RUN_DIRS,
    RUN_FILES,
    checkpoints,
    git_commit,
    kernel_threads,
    load_checkpoint,
    run_artefacts,
    versions,
)
from contour_gym.envs.options import SCENARIO_KWARGS
from contour_gym.output_folder import write_file_whole

__all__ = ["train", "load_agent", "make_vec_env", "load_hyperparams", "versions", "run_artefacts", "build_model",
           "ALGOS", "CONFIGS_DIR", "HYPERPARAMS_DIR", "N_EVAL", "RUN_FILES", "RUN_DIRS"]

# the old private names (contour_gym/bench_training.py imports _build_model until it moves to agents/)
_build_model = build_model
_model_class = model_class
_checkpoints = checkpoints


def _default_command(config_record: Optional[Dict[str, Any]], summary: Dict[str, Any], out: str) -> str:
    """The command line that trains this run, for a run started from Python (not the command line)."""
    s = summary
    if config_record is None:
        return (f"contour-gym train --algo {s['algo']} --env {s['env_id']} --timesteps {s['timesteps']} "
                f"--seed {s['seed']} --n-envs {s['n_envs']} --out {out}")
    words = ["contour-gym", "train", "--config", config_record["name"], "--seed", str(s["seed"])]
    overridden = [k for k in config_record["overrides"] if not k.startswith("env_kwargs.")]
    for key in overridden:
        words += [OPTIONS[key], f"{s[key]:g}" if isinstance(s[key], float) else str(s[key])]
    changed = [k.split(".", 1)[1] for k in config_record["overrides"] if k.startswith("env_kwargs.")]
    if changed:
        words += ["--env-kwargs", json.dumps({k: s["env_kwargs"][k] for k in changed})]
    return shlex.join(words + ["--out", out])


def train(algo: Optional[str] = None, env_id: Optional[str] = None, timesteps: Optional[int] = None,
          seed: int = 0, n_envs: Optional[int] = None, out: str = "runs/ppo", config: Optional[str] = None,
          resume: Optional[str] = None, checkpoint_freq: Optional[int] = None, eval_freq: Optional[int] = None,
          progress_bar: bool = True, env_kwargs: Optional[Dict] = None, max_minutes: Optional[float] = None,
          force: bool = False, command_line: Optional[str] = None) -> Dict[str, Any]:
    """Train (or resume) one agent; returns the run's configuration and status (config.json,
    status.json). ``timesteps`` defaults to 100,000 for a new run and to the saved target on a
    resume; ``force`` replaces a run that stands in ``out``.

    ``config``: a named training configuration (a name in agents/configs/, or a path to a TOML
    file of that form), whose values the arguments given here (not None) override, or a
    hyperparameter-only TOML file (agents/hyperparams/ALGO.toml's form); agents/configs.py
    describes both. Without a file, or for what it leaves out: algo ppo on
    contour_gym/Randomized-v1, 8 envs, checkpoints and evaluations every 20,000 steps, no time
    limit (agents.configs.DEFAULTS). A resume takes all of these from the run's config.json."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    status: Dict[str, Any] = {}
    if resume:
        cfg_path = os.path.join(resume, "config.json")
        if not os.path.isfile(cfg_path):
            raise ValueError(f"resume = {resume!r} holds no config.json: not a `contour-gym train` run folder")
        with open(cfg_path) as fh:
            saved = json.load(fh)
        if not checkpoints(resume):
            raise ValueError(f"resume = {resume!r}: the run has no checkpoint yet, so there is nothing to resume; "
                             "start it anew with --force")
        algo, env_id, seed, n_envs = saved["algo"], saved["env_id"], saved["seed"], saved["n_envs"]
        hp, env_kwargs, out = saved["hyperparams"], saved.get("env_kwargs"), resume
        timesteps = saved["timesteps"] if timesteps is None else timesteps
        checkpoint_freq, eval_freq = saved["checkpoint_freq"], saved["eval_freq"]
        status_path = os.path.join(resume, "status.json")
        if os.path.isfile(status_path):
            with open(status_path) as fh:
                status = json.load(fh)
        if status.get("num_timesteps", 0) >= timesteps:  # the run has reached its target: nothing to do
            return dict(saved, timesteps=timesteps, **{k: v for k, v in status.items() if k != "timesteps"})
    else:
        values, config_record = resolve_config(config, {
            "algo": algo, "env_id": env_id, "env_kwargs": env_kwargs, "n_envs": n_envs, "timesteps": timesteps,
            "max_minutes": max_minutes, "checkpoint_freq": checkpoint_freq, "eval_freq": eval_freq})
        algo, env_id, env_kwargs, hp = values["algo"], values["env_id"], values["env_kwargs"], values["hyperparams"]
        n_envs, max_minutes = values["n_envs"], values["max_minutes"]
        checkpoint_freq, eval_freq = values["checkpoint_freq"], values["eval_freq"]
        timesteps = 100_000 if values["timesteps"] is None else values["timesteps"]
        standing = run_artefacts(out)
        if standing and not force:
            raise ValueError(f"out = {out!r} already holds a run ({', '.join(standing)}): continue it with "
                             f"--resume {out}, or replace it with --force")
    for name, value in (("timesteps", timesteps), ("n_envs", n_envs), ("checkpoint_freq", checkpoint_freq),
                        ("eval_freq", eval_freq)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} = {value!r} must be an integer >= 1")
    if max_minutes is not None and not (isinstance(max_minutes, (int, float)) and 0 < max_minutes < 1e6):
        raise ValueError(f"max_minutes = {max_minutes!r} must be a number in (0, 1e6)")
    check_env_id(env_id)
    # build the envs before writing anything: a bad env kwarg fails here, with the folder untouched
    env = make_vec_env(env_id, n_envs, seed, env_kwargs)
    # the evaluation runs the training's controller, gains, reward and decision period (everything
    # but the scenario), so its best model is the best by the objective trained on
    eval_kwargs = {k: v for k, v in (env_kwargs or {}).items() if k not in SCENARIO_KWARGS}
    eval_kwargs["plant"] = "bench"
    # the validation suite chooses the best model; the test suite (heldout) stays unseen until evaluate
    eval_env = make_vec_env("contour_gym/Contouring-v1", N_EVAL, 10_000 + seed, eval_kwargs, suite="validation")

    summary = {"algo": algo, "env_id": env_id, "timesteps": timesteps, "seed": seed, "n_envs": n_envs,
               "hyperparams": hp, "env_kwargs": env_kwargs, "checkpoint_freq": checkpoint_freq,
               "eval_freq": eval_freq, "max_minutes": max_minutes}
    if not resume and config_record is not None:
        summary["config_file"] = config_record
    if resume:
        summary = dict(saved, timesteps=timesteps)
    else:
        if force:
            for name in run_artefacts(out):
                path = os.path.join(out, name)
                shutil.rmtree(path) if os.path.isdir(path) else os.remove(path)
        summary.update({
            "versions": versions(),
            "command": command_line or _default_command(config_record, summary, out),
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "host": socket.gethostname(), "git_commit": git_commit(),
            "kernel_threads": kernel_threads()})
        os.makedirs(os.path.join(out, "checkpoints"), exist_ok=True)
        write_file_whole(os.path.join(out, "config.json"), json.dumps(summary, indent=1))

    # episode returns and lengths for TensorBoard (rollout/ep_rew_mean) and the evaluation
    env = VecMonitor(env)
    eval_env = VecMonitor(eval_env)
    tb_dir = os.path.join(out, "tb")
    done_steps = 0
    if resume:
        model, env, done_steps = load_checkpoint(algo, out, env, tb_dir)
    else:
        env = VecNormalize(env, norm_obs=True, norm_reward=True, gamma=hp.get("gamma", 0.99))
        model = build_model(algo, env, hp, seed, tb_dir)
    eval_env = VecNormalize(eval_env, training=False, norm_obs=True, norm_reward=False)
    extra = [stop_after(max_minutes)] if max_minutes else []
    evaluation = evaluation_callback(eval_env, n_envs, eval_freq, out)
    if resume:
        restore_eval_history(evaluation, out, status)
    callbacks = CallbackList(extra + [
        CheckpointCallback(save_freq=max(checkpoint_freq // n_envs, 1), save_path=os.path.join(out, "checkpoints"),
                           save_replay_buffer=algo != "ppo", save_vecnormalize=True),
        evaluation,
    ])
    remaining = max(timesteps - model.num_timesteps, 0)
    started = time.perf_counter()
    model.learn(total_timesteps=remaining, callback=callbacks, progress_bar=progress_bar,
                reset_num_timesteps=not resume, tb_log_name=algo)
    model.save(os.path.join(out, "model"))
    env.save(os.path.join(out, "vecnormalize.pkl"))
    from agents.safe_agent import save_safe_agent
    save_safe_agent(out, model, model.get_vec_normalize_env(), which="final")
    best = evaluation.best_mean_reward
    status = {"num_timesteps": int(model.num_timesteps), "timesteps_target": int(timesteps),
              "resumed_from_steps": int(done_steps), "last_evaluation": evaluation.last_metrics,
              "best_mean_reward": None if not np.isfinite(best) else float(best),
              # wall time of learn() over this run and the runs it resumed (the training budget)
              "train_minutes": float((status or {}).get("train_minutes", 0.0)) + (time.perf_counter() - started) / 60.0,
              "finished": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    write_file_whole(os.path.join(out, "status.json"), json.dumps(status, indent=1))
    env.close()
    eval_env.close()
    return dict(summary, **status)


def load_agent(run_dir: str, which: str = "best", allow_pickle: bool = False) -> Tuple[Any, Any, Dict[str, Any]]:
    """(model, observation normaliser, config) of a run folder; ``which`` best or final (the
    final model when the best was never saved).

    By default from the safe files (agents/safe_agent.py: the policy's weights through
    torch.load(weights_only=True), its classes from an allow-list, the statistics through
    np.load(allow_pickle=False)), so loading someone else's folder runs none of its code; the
    model is then the rebuilt SB3 policy (its ``predict`` is the model's). ``allow_pickle``: SB3's
    model.zip and VecNormalize's .pkl instead, pickles that run any code planted in them: only
    for your own runs."""
    from agents import safe_agent

    if which not in ("best", "final"):
        raise ValueError(f"which = {which!r} must be best or final")
    cfg_path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(cfg_path):
        raise ValueError(f"agent folder {run_dir!r} has no config.json (not a `contour-gym train` run)")
    try:
        with open(cfg_path) as fh:
            config = json.load(fh)
    except ValueError as exc:
        raise ValueError(f"{cfg_path}: not readable JSON ({exc})") from None
    if not isinstance(config, dict) or config.get("algo") not in ALGOS:
        raise ValueError(f"{cfg_path}: algo must be one of {', '.join(ALGOS)}")
    if not allow_pickle:
        chosen = which
        if which == "best" and not safe_agent.safe_files_present(run_dir, "best"):
            chosen = "final"  # no best model saved (no evaluation ran): the final one, as the pickle path does
        if not safe_agent.safe_files_present(run_dir, chosen):
            pickles = [n for w in ("best", "final") for n in safe_agent.PICKLE_FILES[w]
                       if os.path.isfile(os.path.join(run_dir, n))]
            if pickles:
                raise ValueError(safe_agent.pickle_only_message(run_dir))
            raise ValueError(f"agent folder {run_dir!r} holds no agent: none of "
                             f"{', '.join(safe_agent.SAFE_FILES['best'] + safe_agent.SAFE_FILES['final'])}")
        policy, normalizer = safe_agent.load_safe_agent(run_dir, chosen)
        return policy, normalizer, config
    chosen = "best" if which == "best" and os.path.isfile(os.path.join(run_dir, "best_model.zip")) else "final"
    model_name, stats_name = safe_agent.PICKLE_FILES[chosen]
    if not os.path.isfile(os.path.join(run_dir, model_name)):
        raise ValueError(f"agent folder {run_dir!r} holds no model.zip")
    # every run trains behind VecNormalize: without its statistics the policy would see raw observations
    if not os.path.isfile(os.path.join(run_dir, stats_name)):
        raise ValueError(f"agent folder {run_dir!r} has {model_name} but not "
                         f"{stats_name}, the observation statistics it was trained with")
    model, normalizer = safe_agent.load_pickled(run_dir, chosen, config["algo"])
    return model, normalizer, config
