"""The stable-baselines3 side of training: the algorithms' classes, building a model, and the SB3
view of the native vector env it trains on."""
import copy
from typing import Any, Dict, Mapping, Optional, Tuple, Type

import numpy as np

#: the algorithms `contour-gym train` runs (recurrent_ppo: sb3-contrib's RecurrentPPO, an LSTM
#: policy whose state is carried through a run; the package `rl` extra's sb3-contrib)
ALGOS = ("ppo", "sac", "td3", "recurrent_ppo")
#: the algorithms that learn from rollouts (no replay buffer to checkpoint)
ON_POLICY = ("ppo", "recurrent_ppo")
#: the SB3 policy each algorithm is built with: MLPs on the flat observation
POLICY_NAMES = {"ppo": "MlpPolicy", "sac": "MlpPolicy", "td3": "MlpPolicy", "recurrent_ppo": "MlpLstmPolicy"}


def model_class(algo: str) -> Type:
    """The SB3 class of ``algo`` (ppo, sac, td3, or recurrent_ppo from sb3-contrib)."""
    if algo == "recurrent_ppo":  # imported only here: the env package, and the other algorithms, need no sb3-contrib
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]


#: the SB3 constructor's arguments that `train` sets itself, never a hyperparameter file
SET_BY_TRAIN = ("policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model")


def hyperparam_names(algo: str) -> Tuple[str, ...]:
    """The hyperparameters ``algo`` takes from a file: its SB3 constructor's arguments but those
    `train` sets (TD3 takes ``action_noise_std`` for its Gaussian action noise instead of ``action_noise``)."""
    import inspect

    names = [n for n in inspect.signature(model_class(algo).__init__).parameters
             if n not in SET_BY_TRAIN and n != "self"]
    if algo == "td3":
        names = [n for n in names if n != "action_noise"] + ["action_noise_std"]
    return tuple(names)


def build_model(algo: str, env: Any, hp: Dict[str, Any], seed: int, tb_dir: Optional[str],
                source: Optional[str] = None) -> Any:
    """A new SB3 model of ``algo`` on ``env`` with hyperparameters ``hp`` (TD3's
    ``action_noise_std`` becomes Gaussian action noise of that standard deviation). Building
    writes nothing (SB3 makes ``tb_dir`` when learning starts), so `train` builds the model before
    it touches the disk. A hyperparameter the algorithm does not take, or a value it refuses, is a
    ValueError naming ``source`` (the file the hyperparameters came from), the key and, for an
    unknown key, what the algorithm takes."""
    where = f"hyperparameters of {source}" if source else "hyperparameters"
    allowed = hyperparam_names(algo)
    unknown = [k for k in hp if k not in allowed]
    if unknown:
        raise ValueError(f"{where}: {unknown[0]!r} is not a hyperparameter of {algo} (it takes "
                         f"{', '.join(allowed)})")
    try:
        return _build(algo, env, hp, seed, tb_dir)
    except Exception as exc:  # a value the algorithm refuses: find the key by building without it
        reason = f"{type(exc).__name__}: {exc}"
        for key in hp:
            try:
                _build(algo, env, {k: v for k, v in hp.items() if k != key}, seed, None)
            except Exception:
                continue
            raise ValueError(f"{where}: {key} = {hp[key]!r} is refused by {algo} ({reason})") from None
        raise ValueError(f"{where}: {algo} cannot be built from them ({reason})") from None


def _build(algo: str, env: Any, hp: Dict[str, Any], seed: int, tb_dir: Optional[str]) -> Any:
    # a deep copy: SAC writes use_sde into the policy_kwargs dict it is given, which would then be
    # recorded in config.json as if the configuration said it (round 10's SAC runs record it)
    hp = copy.deepcopy(hp)
    if algo == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        std = float(hp.pop("action_noise_std", 0.1))
        n = env.action_space.shape[0]
        hp["action_noise"] = NormalActionNoise(np.zeros(n), std * np.ones(n))
    return model_class(algo)(POLICY_NAMES[algo], env, seed=seed, tensorboard_log=tb_dir, verbose=0, **hp)


def make_vec_env(env_id: str, n_envs: int, seed: int, env_kwargs: Optional[Dict[str, Any]] = None,
                 suite: Optional[str] = None, history: Optional[int] = None) -> Any:
    """The SB3 view of a native ContouringVectorEnv; with ``history`` K > 1, of the windows of
    each stage's last K observations (agents/history.py)."""
    import gymnasium as gym

    from agents.sb3_vec_env import SB3VecEnv

    kwargs = dict(env_kwargs or {})
    if suite is not None:
        kwargs["suite"] = suite
    # an unknown keyword is the env's own ValueError, naming it (envs.options.task_for_env)
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
    sb3 = SB3VecEnv(venv, history=1 if history is None else history)
    sb3.seed(seed)
    return sb3


def check_env_id(env_id: str) -> None:
    """Refuse an env id that is not registered, naming the project's."""
    import gymnasium as gym

    import contour_gym  # noqa: F401  (registers the ids)

    from contour_gym.envs import ENV_IDS, FAMILY_ENV_IDS

    # only the project's envs (the families' too): SB3VecEnv wraps a native ContouringVectorEnv, and
    # the evaluation runs the validation suite of contours, which another env (CartPole-v1, ...)
    # has no use for
    ours = set(ENV_IDS) | set(FAMILY_ENV_IDS)
    if env_id not in ours:
        what = "not one of the project's environments" if env_id in gym.registry else "not a registered environment"
        raise ValueError(f"env = {env_id!r} is {what}; the project's are {', '.join(sorted(ours))}")


def validation_env_kwargs(env_kwargs: Optional[Mapping[str, Any]]) -> Dict[str, Any]:
    """The validation env's kwargs from the training env's, by the library's one rule
    (contour_gym.envs.options.validation_env_kwargs: the task kept, the scenario dropped, the
    bench plant); the suite is make_vec_env's argument."""
    from contour_gym.envs.options import validation_env_kwargs as rule

    kwargs = rule(env_kwargs)
    kwargs.pop("suite")
    return kwargs
