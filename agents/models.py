"""The stable-baselines3 side of training: the algorithms' classes, building a model, and the SB3
view of the native vector env it trains on."""
from typing import Any, Dict, Optional, Type

import numpy as np

#: the algorithms `contour-gym train` runs
ALGOS = ("ppo", "sac", "td3")


def model_class(algo: str) -> Type:
    """The SB3 class of ``algo`` (ppo, sac or td3)."""
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]


def build_model(algo: str, env: Any, hp: Dict[str, Any], seed: int, tb_dir: Optional[str]) -> Any:
    """A new SB3 model of ``algo`` on ``env`` with hyperparameters ``hp`` (TD3's
    ``action_noise_std`` becomes Gaussian action noise of that standard deviation)."""
    hp = dict(hp)
    if algo == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        std = float(hp.pop("action_noise_std", 0.1))
        n = env.action_space.shape[0]
        hp["action_noise"] = NormalActionNoise(np.zeros(n), std * np.ones(n))
    return model_class(algo)("MlpPolicy", env, seed=seed, tensorboard_log=tb_dir, verbose=0, **hp)


def make_vec_env(env_id: str, n_envs: int, seed: int, env_kwargs: Optional[Dict[str, Any]] = None,
                 suite: Optional[str] = None) -> Any:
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


def check_env_id(env_id: str) -> None:
    """Refuse an env id that is not registered, naming the project's."""
    import gymnasium as gym

    import contour_gym  # noqa: F401  (registers the ids)

    known = sorted(k for k in gym.registry if k.startswith("contour_gym/"))
    if env_id not in gym.registry:
        raise ValueError(f"env = {env_id!r} is not a registered environment; the project's are {', '.join(known)}")
