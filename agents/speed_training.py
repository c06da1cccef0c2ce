"""End-to-end training throughput: stable-baselines3 PPO and SAC on the native vector env.

The env figures alone say how fast the simulation is; a reader deciding where to spend
effort needs to know whether training waits on the env or on the learner. For each
algorithm this builds what `contour-gym train` builds (Randomized-v1, 8 stages, VecMonitor,
VecNormalize, the shipped hyperparameters; no evaluation or checkpoints), lets it warm up
(PPO: one rollout and update; SAC: its random-action start, learning_starts steps), then
times ``learn`` over a further stretch, and times the same wrapped env stepped alone with
random actions. The env's share of the training time is their ratio. Units: env-steps/s
(one step is one 10 ms decision of one stage).
"""
import time
from typing import Any, Dict

import numpy as np

ENV_ID = "contour_gym/Randomized-v1"
N_ENVS = 8


def _wrapped_env(seed: int, gamma: float):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.train import make_vec_env

    return VecNormalize(VecMonitor(make_vec_env(ENV_ID, N_ENVS, seed)), norm_obs=True, norm_reward=True, gamma=gamma)


def _env_only_rate(env, steps: int) -> float:
    rng = np.random.default_rng(0)
    env.reset()
    t0 = time.perf_counter()
    for _ in range(steps // N_ENVS):
        env.step(rng.uniform(-1.0, 1.0, (N_ENVS,) + env.action_space.shape).astype(np.float32))
    return (steps // N_ENVS) * N_ENVS / (time.perf_counter() - t0)


def training_rate(algo: str, steps: int, seed: int = 0) -> Dict[str, float]:
    """{algo}_train_env_steps_per_s, {algo}_env_only_env_steps_per_s and {algo}_env_share."""
    from agents.train import build_model, load_hyperparams

    hp = load_hyperparams(algo)
    env = _wrapped_env(seed, hp.get("gamma", 0.99))
    model = build_model(algo, env, hp, seed, tb_dir=None)
    warmup = hp["n_steps"] * N_ENVS if algo == "ppo" else int(hp.get("learning_starts", 100)) + 8 * N_ENVS
    model.learn(total_timesteps=warmup)
    start = model.num_timesteps
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    train = (model.num_timesteps - start) / (time.perf_counter() - t0)
    env_only = _env_only_rate(env, steps)
    env.close()
    return {f"{algo}_train_env_steps_per_s": train, f"{algo}_env_only_env_steps_per_s": env_only,
            f"{algo}_env_share": train / env_only}


def run_training_benchmarks(quick: bool = False) -> Dict[str, Any]:
    """Both algorithms' figures, or {"training_skipped": reason} without stable-baselines3 and torch."""
    try:
        import stable_baselines3  # noqa: F401
        import torch
    except ImportError as exc:
        return {"training_skipped": f"stable-baselines3 and torch are needed ({exc})"}
    torch.set_num_threads(1)  # as `contour-gym train` is run beside other work (OMP_NUM_THREADS=1)
    out: Dict[str, Any] = {}
    for algo in ("ppo", "sac"):
        out.update(training_rate(algo, (2048 if quick else 8192) if algo == "ppo" else (400 if quick else 2000)))
    return out
