"""Train stable-baselines3 agents on the native vector env: `contour-gym train`.

A run folder holds:
    config.json           the whole configuration, hyperparameters, package versions, the command
                          line as typed, the date, the host, the git commit and the numba
                          threads of the simulation kernel (written once)
    status.json           the steps done, where a resume started, the best evaluation reward
    checkpoints/          model (and replay buffer, VecNormalize statistics) every checkpoint_freq steps
    best_model.zip        the best model on the validation suite (EvalCallback; the test suite stays unseen)
    model.zip             the final model;  vecnormalize.pkl: its observation statistics
    tb/                   TensorBoard logs
An interrupted run resumes from its newest readable checkpoint (`--resume DIR`), so at most one
checkpoint interval of work is lost; its configuration is never rewritten, its step target is
kept unless a new one is given, and its evaluation history and best reward carry on. A folder
that already holds a run is refused unless ``resume`` or ``force`` says what to do with it,
and every argument (the env and its kwargs included) is checked before anything is written.
The .zip and .pkl files are pickles that can run code when loaded: load only your own.
"""
import datetime
import glob
import json
import os
import platform
import re
import shutil
import socket
import subprocess
import time
import tomllib
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from contour_gym.envs.options import SCENARIO_KWARGS
from contour_gym.envs.suites import validation_cases
from contour_gym.output_folder import write_file_whole

HYPERPARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "hyperparams")
ALGOS = ("ppo", "sac", "td3")


def load_hyperparams(algo: str, path: Optional[str] = None) -> Dict[str, Any]:
    """The algorithm's hyperparameters from its TOML file (or ``path``)."""
    if algo not in ALGOS:
        raise ValueError(f"algo = {algo!r} is not one of {', '.join(ALGOS)}")
    path = path or os.path.join(HYPERPARAMS_DIR, f"{algo}.toml")
    if not os.path.isfile(path):
        raise ValueError(f"config file {path!r} does not exist")
    with open(path, "rb") as fh:
        hp = tomllib.load(fh)
    if hp.pop("algo", algo) != algo:
        raise ValueError(f"config file {path!r} is for another algorithm than {algo!r}")
    return hp


def _kernel_threads() -> int:
    """The numba threads the simulation's parallel kernel may use in this process."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


def versions() -> Dict[str, str]:
    import gymnasium
    import numba
    import stable_baselines3
    import torch

    import contour_gym

    return {"python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
            "gymnasium": gymnasium.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "contour_gym": contour_gym.__version__}


def make_vec_env(env_id: str, n_envs: int, seed: int, env_kwargs: Optional[Dict] = None, suite: Optional[str] = None):
    """The SB3 view of a native ContouringVectorEnv."""
    import gymnasium as gym

    from agents.sb3_vec_env import SB3VecEnv

    kwargs = dict(env_kwargs or {})
    if suite is not None:
        kwargs["suite"] = suite
    # an unknown keyword is the env's own ValueError, naming it (envs.options.task_for_env)
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
    sb3 = SB3VecEnv(venv)
    sb3.seed(seed)
    return sb3


def _model_class(algo: str):
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]


def _build_model(algo: str, env, hp: Dict[str, Any], seed: int, tb_dir: str):
    hp = dict(hp)
    if algo == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        std = float(hp.pop("action_noise_std", 0.1))
        n = env.action_space.shape[0]
        hp["action_noise"] = NormalActionNoise(np.zeros(n), std * np.ones(n))
    return _model_class(algo)("MlpPolicy", env, seed=seed, tensorboard_log=tb_dir, verbose=0, **hp)


RUN_FILES = ("config.json", "status.json", "model.zip", "vecnormalize.pkl", "best_model.zip",
             "best_vecnormalize.pkl")
RUN_DIRS = ("checkpoints", "eval", "tb")
#: one evaluation episode per case of the validation suite
N_EVAL = len(validation_cases())


def _checkpoints(run_dir: str) -> List[Tuple[int, str]]:
    """(steps, path) of the run's checkpoints, newest first."""
    found = []
    for path in glob.glob(os.path.join(run_dir, "checkpoints", "rl_model_*_steps.zip")):
        found.append((int(re.search(r"rl_model_(\d+)_steps", path).group(1)), path))
    return sorted(found, reverse=True)


def _latest_checkpoint(run_dir: str) -> Tuple[Optional[str], int]:
    found = _checkpoints(run_dir)
    return (found[0][1], found[0][0]) if found else (None, -1)


def run_artefacts(run_dir: str) -> List[str]:
    """The files and folders of a training run that already stand in run_dir."""
    names = RUN_FILES + RUN_DIRS
    return [n for n in names if os.path.exists(os.path.join(run_dir, n))]


def _git_commit() -> Optional[str]:
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        out = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def _check_env_id(env_id: str) -> None:
    import gymnasium as gym

    import contour_gym  # noqa: F401  (registers the ids)

    known = sorted(k for k in gym.registry if k.startswith("contour_gym/"))
    if env_id not in gym.registry:
        raise ValueError(f"env = {env_id!r} is not a registered environment; the project's are {', '.join(known)}")


def _load_checkpoint(algo: str, run_dir: str, env, tb_dir: str):
    """The newest checkpoint that loads whole (model and its VecNormalize statistics), with the env
    wrapped in those statistics; an incomplete newest one (an interrupted write) falls back to the
    one before. Returns (model, env, steps)."""
    from stable_baselines3.common.vec_env import VecNormalize

    problems = []
    for steps, path in _checkpoints(run_dir):
        vecnorm_path = path.replace("rl_model_", "rl_model_vecnormalize_").replace(".zip", ".pkl")
        try:
            wrapped = VecNormalize.load(vecnorm_path, env)
            model = _model_class(algo).load(path, env=wrapped, tensorboard_log=tb_dir)
        except Exception as exc:  # a truncated zip or pickle: try the one before
            problems.append(f"{os.path.basename(path)}: {type(exc).__name__}")
            continue
        buffer = path.replace("rl_model_", "rl_model_replay_buffer_").replace(".zip", ".pkl")
        if os.path.isfile(buffer) and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(buffer)
        return model, wrapped, steps
    raise ValueError(f"resume = {run_dir!r}: no checkpoint could be loaded ({'; '.join(problems) or 'none saved yet'}); "
                     "nothing to resume")


def _restore_eval_history(callback, run_dir: str, status: Dict[str, Any]) -> None:
    """Give a new EvalCallback the run's earlier evaluations and best reward, so a resume neither
    forgets them (evaluations.npz is rewritten whole) nor saves a worse model as the best."""
    path = os.path.join(run_dir, "eval", "evaluations.npz")
    if os.path.isfile(path):
        data = np.load(path)
        callback.evaluations_timesteps = [int(x) for x in data["timesteps"]]
        callback.evaluations_results = [list(r) for r in data["results"]]
        callback.evaluations_length = [list(r) for r in data["ep_lengths"]]
    if status.get("best_mean_reward") is not None:
        callback.best_mean_reward = float(status["best_mean_reward"])


def _save_best_statistics(out: str):
    """A callback for EvalCallback's new best: the observation statistics that go with best_model.zip."""
    from stable_baselines3.common.callbacks import BaseCallback

    class SaveStatistics(BaseCallback):
        def _on_step(self) -> bool:
            vecnorm = self.model.get_vec_normalize_env()
            if vecnorm is not None:
                vecnorm.save(os.path.join(out, "best_vecnormalize.pkl"))
            return True

    return SaveStatistics()


def _evaluation_callback(eval_env, n_envs: int, eval_freq: int, out: str):
    """SB3's EvalCallback that also records what a control engineer reads: eps*_ave and eps*_max in
    um (measured and true position), the tracking RMS, chatter and saturation of each evaluation,
    from the env's end-of-episode metrics, in TensorBoard (eval/...) and in the printed line."""
    from stable_baselines3.common.callbacks import EvalCallback

    class ContourEvalCallback(EvalCallback):
        def _log_success_callback(self, locals_, globals_) -> None:
            super()._log_success_callback(locals_, globals_)
            metrics = locals_["info"].get("metrics") if locals_["done"] else None
            if metrics is not None:
                self._episode_metrics.append(metrics)

        def _on_step(self) -> bool:
            evaluating = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            self._episode_metrics = []
            go_on = super()._on_step()
            if evaluating and self._episode_metrics:
                ms = self._episode_metrics
                means = {name: float(np.mean([m[key] for m in ms])) * scale for name, key, scale in (
                    ("contour_error_ave_um", "contour_error_ave", 1e3), ("contour_error_max_um", "contour_error_max", 1e3),
                    ("contour_error_true_ave_um", "contour_error_true_ave", 1e3),
                    ("tracking_rms_um", "tracking_rms", 1e3), ("chatter_v", "chatter", 1.0),
                    ("saturation_fraction", "saturation_fraction", 1.0))}
                for name, value in means.items():
                    self.logger.record(f"eval/{name}", value)
                self.last_metrics = means
                print(f"Eval num_timesteps={self.num_timesteps}: eps*_ave {means['contour_error_ave_um']:.3g} um "
                      f"(true {means['contour_error_true_ave_um']:.3g} um), eps*_max {means['contour_error_max_um']:.3g} um, "
                      f"tracking RMS {means['tracking_rms_um']:.3g} um, chatter {means['chatter_v']:.3g} V, "
                      f"saturation {100 * means['saturation_fraction']:.2g} %")
            return go_on

    callback = ContourEvalCallback(eval_env, n_eval_episodes=N_EVAL, eval_freq=max(eval_freq // n_envs, 1),
                                   best_model_save_path=out, log_path=os.path.join(out, "eval"), deterministic=True,
                                   callback_on_new_best=_save_best_statistics(out))
    callback._episode_metrics = []
    callback.last_metrics = None
    return callback


def _stop_after(minutes: float):
    """A callback that ends training once the wall-clock budget is spent (checked every step)."""
    import time

    from stable_baselines3.common.callbacks import BaseCallback

    class StopAfter(BaseCallback):
        def _on_training_start(self) -> None:
            self.deadline = time.monotonic() + 60.0 * minutes

        def _on_step(self) -> bool:
            return time.monotonic() < self.deadline

    return StopAfter()


def train(algo: str = "ppo", env_id: str = "contour_gym/Randomized-v1", timesteps: Optional[int] = None,
          seed: int = 0, n_envs: int = 8, out: str = "runs/ppo", config: Optional[str] = None,
          resume: Optional[str] = None, checkpoint_freq: int = 20_000, eval_freq: int = 20_000,
          progress_bar: bool = True, env_kwargs: Optional[Dict] = None, max_minutes: Optional[float] = None,
          force: bool = False, command_line: Optional[str] = None) -> Dict[str, Any]:
    """Train (or resume) one agent; returns the run's configuration and status (config.json,
    status.json). ``timesteps`` defaults to 100,000 for a new run and to the saved target on a
    resume; ``force`` replaces a run that stands in ``out``."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    status: Dict[str, Any] = {}
    if resume:
        cfg_path = os.path.join(resume, "config.json")
        if not os.path.isfile(cfg_path):
            raise ValueError(f"resume = {resume!r} holds no config.json: not a `contour-gym train` run folder")
        with open(cfg_path) as fh:
            saved = json.load(fh)
        if not _checkpoints(resume):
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
        timesteps = 100_000 if timesteps is None else timesteps
        hp = load_hyperparams(algo, config)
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
    _check_env_id(env_id)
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
    if resume:
        summary = dict(saved, timesteps=timesteps)
    else:
        if force:
            for name in run_artefacts(out):
                path = os.path.join(out, name)
                shutil.rmtree(path) if os.path.isdir(path) else os.remove(path)
        summary.update({
            "versions": versions(),
            "command": command_line or (f"contour-gym train --algo {algo} --env {env_id} --timesteps {timesteps} "
                                        f"--seed {seed} --n-envs {n_envs} --out {out}"),
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "host": socket.gethostname(), "git_commit": _git_commit(),
            "kernel_threads": _kernel_threads()})
        os.makedirs(os.path.join(out, "checkpoints"), exist_ok=True)
        write_file_whole(os.path.join(out, "config.json"), json.dumps(summary, indent=1))

    # episode returns and lengths for TensorBoard (rollout/ep_rew_mean) and the evaluation
    env = VecMonitor(env)
    eval_env = VecMonitor(eval_env)
    tb_dir = os.path.join(out, "tb")
    done_steps = 0
    if resume:
        model, env, done_steps = _load_checkpoint(algo, out, env, tb_dir)
    else:
        env = VecNormalize(env, norm_obs=True, norm_reward=True, gamma=hp.get("gamma", 0.99))
        model = _build_model(algo, env, hp, seed, tb_dir)
    eval_env = VecNormalize(eval_env, training=False, norm_obs=True, norm_reward=False)
    extra = [_stop_after(max_minutes)] if max_minutes else []
    evaluation = _evaluation_callback(eval_env, n_envs, eval_freq, out)
    if resume:
        _restore_eval_history(evaluation, out, status)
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


def load_agent(run_dir: str, which: str = "best"):
    """(model, VecNormalize statistics or None, config) of a run folder; ``which`` best or final."""
    from stable_baselines3.common.vec_env import VecNormalize

    cfg_path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(cfg_path):
        raise ValueError(f"agent folder {run_dir!r} has no config.json (not a `contour-gym train` run)")
    with open(cfg_path) as fh:
        config = json.load(fh)
    model_path = os.path.join(run_dir, "best_model.zip" if which == "best" else "model.zip")
    if not os.path.isfile(model_path):
        model_path = os.path.join(run_dir, "model.zip")
    if not os.path.isfile(model_path):
        raise ValueError(f"agent folder {run_dir!r} holds no model.zip")
    model = _model_class(config["algo"]).load(model_path, device="cpu")
    stats = os.path.join(run_dir, "best_vecnormalize.pkl" if model_path.endswith("best_model.zip")
                         else "vecnormalize.pkl")
    # every run trains behind VecNormalize: without its statistics the policy would see raw observations
    if not os.path.isfile(stats):
        raise ValueError(f"agent folder {run_dir!r} has {os.path.basename(model_path)} but not "
                         f"{os.path.basename(stats)}, the observation statistics it was trained with")
    import pickle

    try:
        with open(stats, "rb") as fh:
            normalizer = pickle.load(fh)  # a pickle can run code: load only your own runs
    except Exception as exc:
        raise ValueError(f"agent folder {run_dir!r}: {os.path.basename(stats)} cannot be read ({exc})") from None
    if not isinstance(normalizer, VecNormalize):
        raise ValueError(f"agent folder {run_dir!r}: {os.path.basename(stats)} holds no VecNormalize statistics")
    normalizer.training = False
    normalizer.norm_reward = False
    return model, normalizer, config
