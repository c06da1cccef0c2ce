"""Train stable-baselines3 agents on the native vector env: `contour-gym train`.

A run folder holds:
    config.json           the whole configuration, hyperparameters and package versions
    checkpoints/          model (and replay buffer, VecNormalize statistics) every checkpoint_freq steps
    best_model.zip        the best model on the held-out evaluation (EvalCallback)
    model.zip             the final model;  vecnormalize.pkl: its observation statistics
    tb/                   TensorBoard logs
An interrupted run resumes from its newest checkpoint (`--resume DIR`), so at most one
checkpoint interval of work is lost.
"""
import glob
import json
import os
import platform
import re
import tomllib
from typing import Any, Dict, Optional, Tuple

import numpy as np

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


def _latest_checkpoint(run_dir: str) -> Tuple[Optional[str], int]:
    best, steps = None, -1
    for path in glob.glob(os.path.join(run_dir, "checkpoints", "rl_model_*_steps.zip")):
        n = int(re.search(r"rl_model_(\d+)_steps", path).group(1))
        if n > steps:
            best, steps = path, n
    return best, steps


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


def train(algo: str = "ppo", env_id: str = "contour_gym/Randomized-v0", timesteps: int = 100_000, seed: int = 0,
          n_envs: int = 8, out: str = "runs/ppo", config: Optional[str] = None, resume: Optional[str] = None,
          checkpoint_freq: int = 20_000, eval_freq: int = 20_000, progress_bar: bool = True,
          env_kwargs: Optional[Dict] = None, max_minutes: Optional[float] = None) -> Dict[str, Any]:
    """Train (or resume) one agent; returns the run's summary (also in out/config.json)."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    if resume:
        with open(os.path.join(resume, "config.json")) as fh:
            saved = json.load(fh)
        algo, env_id, seed, n_envs = saved["algo"], saved["env_id"], saved["seed"], saved["n_envs"]
        hp, env_kwargs, out = saved["hyperparams"], saved.get("env_kwargs"), resume
        timesteps = max(timesteps, saved["timesteps"])
        checkpoint_freq, eval_freq = saved["checkpoint_freq"], saved["eval_freq"]
    else:
        hp = load_hyperparams(algo, config)
    for name, value in (("timesteps", timesteps), ("n_envs", n_envs), ("checkpoint_freq", checkpoint_freq),
                        ("eval_freq", eval_freq)):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} = {value!r} must be an integer >= 1")
    os.makedirs(os.path.join(out, "checkpoints"), exist_ok=True)
    summary = {"algo": algo, "env_id": env_id, "timesteps": timesteps, "seed": seed, "n_envs": n_envs,
               "hyperparams": hp, "env_kwargs": env_kwargs, "checkpoint_freq": checkpoint_freq,
               "eval_freq": eval_freq, "max_minutes": max_minutes, "versions": versions(),
               "command": (f"contour-gym train --algo {algo} --env {env_id} --timesteps {timesteps} --seed {seed} "
                           f"--n-envs {n_envs} --out {out}")}
    with open(os.path.join(out, "config.json"), "w") as fh:
        json.dump(summary, fh, indent=1)

    env = make_vec_env(env_id, n_envs, seed, env_kwargs)
    eval_kwargs = {"plant": "bench"}
    if env_kwargs and "controller" in env_kwargs:  # the same gains behind the zero action
        eval_kwargs["controller"] = env_kwargs["controller"]
    eval_env = make_vec_env("contour_gym/Contouring-v0", 9, 10_000 + seed, eval_kwargs, suite="heldout")
    checkpoint, done_steps = _latest_checkpoint(out) if resume else (None, 0)
    if checkpoint:
        vecnorm_path = checkpoint.replace("rl_model_", "rl_model_vecnormalize_").replace(".zip", ".pkl")
        env = VecNormalize.load(vecnorm_path, env)
        model = _model_class(algo).load(checkpoint, env=env, tensorboard_log=os.path.join(out, "tb"))
        buffer = checkpoint.replace("rl_model_", "rl_model_replay_buffer_").replace(".zip", ".pkl")
        if os.path.isfile(buffer) and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(buffer)
    else:
        env = VecNormalize(env, norm_obs=True, norm_reward=True, gamma=hp.get("gamma", 0.99))
        model = _build_model(algo, env, hp, seed, os.path.join(out, "tb"))
    eval_env = VecNormalize(eval_env, training=False, norm_obs=True, norm_reward=False)
    extra = [_stop_after(max_minutes)] if max_minutes else []
    callbacks = CallbackList(extra + [
        CheckpointCallback(save_freq=max(checkpoint_freq // n_envs, 1), save_path=os.path.join(out, "checkpoints"),
                           save_replay_buffer=algo != "ppo", save_vecnormalize=True),
        EvalCallback(eval_env, n_eval_episodes=9, eval_freq=max(eval_freq // n_envs, 1),
                     best_model_save_path=out, log_path=os.path.join(out, "eval"), deterministic=True,
                     callback_on_new_best=_save_best_statistics(out)),
    ])
    remaining = max(timesteps - model.num_timesteps, 0)
    model.learn(total_timesteps=remaining, callback=callbacks, progress_bar=progress_bar,
                reset_num_timesteps=not checkpoint, tb_log_name=algo)
    model.save(os.path.join(out, "model"))
    env.save(os.path.join(out, "vecnormalize.pkl"))
    summary["num_timesteps"] = int(model.num_timesteps)
    summary["resumed_from_steps"] = int(done_steps) if checkpoint else 0
    with open(os.path.join(out, "config.json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    env.close()
    eval_env.close()
    return summary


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
    normalizer = None
    stats = os.path.join(run_dir, "best_vecnormalize.pkl" if model_path.endswith("best_model.zip")
                         else "vecnormalize.pkl")
    if os.path.isfile(stats):
        import pickle

        with open(stats, "rb") as fh:
            normalizer = pickle.load(fh)
        normalizer.training = False
        normalizer.norm_reward = False
        assert isinstance(normalizer, VecNormalize)
    return model, normalizer, config
