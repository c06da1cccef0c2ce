"""Agents saved and loaded without pickle: someone else's agent folder can be loaded safely.

SB3's model.zip and VecNormalize's .pkl are pickles: unpickling them runs whatever code was
planted in them, before any check. The safe format keeps only data:

    best_policy.json       what the policy is: {"format": "contour-gym-safe-agent", "version": 1,
                           "algo", "policy_class" (one of POLICY_CLASSES), "kwargs" (net_arch,
                           activation_fn by name from ACTIVATIONS, log_std_init, ...),
                           "observation_space" and "action_space" as plain JSON (Box: shape,
                           dtype, low, high; Discrete: n, start), "files": the names and sha256
                           of the two files below}
    best_policy.pt         the policy's state_dict (torch.save), read by torch.load(weights_only=True);
                           for SAC and TD3 the actor's only (what predicts)
    best_vecnormalize.npz  the observation statistics: mean, var, count, clip_obs, epsilon,
                           norm_obs, read by np.load(allow_pickle=False)

and policy.json, policy.pt, vecnormalize.npz for the final model (model.zip, vecnormalize.pkl).
The policy is rebuilt from the JSON (SB3's ActorCriticPolicy for PPO, the SAC or TD3 actor,
sb3-contrib's RecurrentActorCriticPolicy for RecurrentPPO, with its LSTM's size in the kwargs) and
predicts exactly as the pickled model does (tests/test_safe_agent.py checks bit-identical
actions; tests/test_recurrent.py a recurrent policy's over a run, its state carried: its
``predict(obs, state, episode_start, deterministic)`` is sb3-contrib's own). The JSON is written last and holds the other two files' hashes, so a save cut short,
or files of two saves mixed, is refused with a message rather than loaded.

``save_safe_agent`` writes the files (training calls it at each new best model and at the end);
``load_safe_agent`` reads them; ``convert_agent`` (``contour-gym convert-agent RUN``, ``main``)
writes them for an older run folder that has only the pickles: it unpickles those once, so it
runs any code they hold; convert only your own runs.
"""
import argparse
import hashlib
import io
import json
import math
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from contour_gym.output_folder import sha256_of, write_file_whole

FORMAT = "contour-gym-safe-agent"
VERSION = 1

#: the safe files of the best model and of the final one: (policy JSON, weights, statistics)
SAFE_FILES = {"best": ("best_policy.json", "best_policy.pt", "best_vecnormalize.npz"),
              "final": ("policy.json", "policy.pt", "vecnormalize.npz")}
#: the pickle files the same models are in (SB3's own save and VecNormalize.save)
PICKLE_FILES = {"best": ("best_model.zip", "best_vecnormalize.pkl"),
                "final": ("model.zip", "vecnormalize.pkl")}

#: the policy classes the safe format rebuilds, with the algorithm each belongs to
POLICY_CLASSES = {"ActorCriticPolicy": "ppo", "SACActor": "sac", "TD3Actor": "td3",
                  "RecurrentActorCriticPolicy": "recurrent_ppo"}
_ACTOR_CRITIC_KWARGS = ("net_arch", "activation_fn", "log_std_init", "use_sde", "full_std", "use_expln",
                        "squash_output", "ortho_init", "share_features_extractor", "normalize_images",
                        "features_extractor_class")
#: the LSTM's arguments of a RecurrentActorCriticPolicy (read off its modules: sb3-contrib's
#: constructor parameters leave them out)
LSTM_KWARGS = ("lstm_hidden_size", "n_lstm_layers", "shared_lstm", "enable_critic_lstm", "lstm_kwargs")
#: the torch.nn.LSTM arguments lstm_kwargs may hold (plain values that change no tensor layout)
LSTM_MODULE_KWARGS = ("bias", "dropout")
#: the constructor arguments each class takes from the JSON (every one required)
POLICY_KWARGS = {
    "ActorCriticPolicy": _ACTOR_CRITIC_KWARGS,
    "RecurrentActorCriticPolicy": _ACTOR_CRITIC_KWARGS + LSTM_KWARGS,
    "SACActor": ("net_arch", "features_dim", "activation_fn", "use_sde", "log_std_init", "full_std", "use_expln",
                 "clip_mean", "normalize_images", "features_extractor_class"),
    "TD3Actor": ("net_arch", "features_dim", "activation_fn", "normalize_images", "features_extractor_class"),
}
#: activation functions by their torch.nn name
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Softplus", "Mish", "Identity")
#: features extractors by their SB3 name (the MLP policies' only one)
FEATURES_EXTRACTORS = ("FlattenExtractor",)
#: dtypes of a Box space
BOX_DTYPES = ("float32", "float64")
#: the arrays of the statistics file and their shape (None: the observation's)
STAT_ARRAYS = {"mean": None, "var": None, "count": (), "clip_obs": (), "epsilon": (), "norm_obs": ()}


# ---------------------------------------------------------------------------------------------
# spaces as plain JSON

def _floats_to_json(values: np.ndarray) -> List[Any]:
    """A float array as a flat list; inf, -inf and nan as strings (JSON has none of them)."""
    return [float(v) if math.isfinite(v) else str(float(v)) for v in np.asarray(values, dtype=np.float64).ravel()]


def _floats_from_json(values: Any, shape: Tuple[int, ...], dtype: str, where: str) -> np.ndarray:
    if not isinstance(values, list) or not all(
            (isinstance(v, (int, float)) and not isinstance(v, bool)) or v in ("inf", "-inf") for v in values):
        raise ValueError(f"{where} must be a list of numbers (or 'inf', '-inf')")
    if len(values) != int(np.prod(shape, dtype=np.int64)):
        raise ValueError(f"{where} has {len(values)} values; the shape {list(shape)} needs {int(np.prod(shape))}")
    return np.array([float(v) for v in values], dtype=np.float64).reshape(shape).astype(dtype)


def space_to_json(space: Any) -> Dict[str, Any]:
    """A Box or Discrete space as plain JSON (Box bounds exact: float32 values are exact doubles)."""
    from gymnasium import spaces

    if isinstance(space, spaces.Box):
        if str(space.dtype) not in BOX_DTYPES:
            raise ValueError(f"the safe format takes Box spaces of {', '.join(BOX_DTYPES)}, not {space.dtype}")
        return {"type": "Box", "shape": list(space.shape), "dtype": str(space.dtype),
                "low": _floats_to_json(space.low), "high": _floats_to_json(space.high)}
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    raise ValueError(f"the safe format takes Box and Discrete spaces, not {type(space).__name__}")


def space_from_json(data: Any, where: str) -> Any:
    """The space of ``space_to_json``; ``where`` names it in errors (file and key)."""
    from gymnasium import spaces

    if not isinstance(data, dict) or data.get("type") not in ("Box", "Discrete"):
        raise ValueError(f"{where} must be an object with type 'Box' or 'Discrete'")
    if data["type"] == "Discrete":
        n, start = data.get("n"), data.get("start", 0)
        if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1 and isinstance(start, int)):
            raise ValueError(f"{where}: a Discrete space needs an integer n >= 1 and an integer start")
        return spaces.Discrete(n, start=start)
    shape, dtype = data.get("shape"), data.get("dtype")
    if not (isinstance(shape, list) and all(isinstance(s, int) and not isinstance(s, bool) and s >= 1 for s in shape)):
        raise ValueError(f"{where}: shape must be a list of integers >= 1, not {shape!r}")
    if dtype not in BOX_DTYPES:
        raise ValueError(f"{where}: dtype {dtype!r} is not one of {', '.join(BOX_DTYPES)}")
    shape = tuple(shape)
    low = _floats_from_json(data.get("low"), shape, dtype, f"{where}.low")
    high = _floats_from_json(data.get("high"), shape, dtype, f"{where}.high")
    if not np.all(low <= high):
        raise ValueError(f"{where}: low must not exceed high")
    return spaces.Box(low=low, high=high, shape=shape, dtype=dtype)


# ---------------------------------------------------------------------------------------------
# the observation statistics

class SafeNormalizer:
    """VecNormalize's observation normalisation, from its statistics alone (no env, no pickle):
    ``normalize_obs`` is VecNormalize.normalize_obs (SB3 2.x) for a Box observation."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, count: float, clip_obs: float, epsilon: float,
                 norm_obs: bool) -> None:
        self.mean, self.var, self.count = mean, var, count
        self.clip_obs, self.epsilon, self.norm_obs = clip_obs, epsilon, norm_obs
        self.training = False
        self.norm_reward = False

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        if not self.norm_obs:
            return np.array(obs, copy=True)
        return np.clip((obs - self.mean) / np.sqrt(self.var + self.epsilon), -self.clip_obs, self.clip_obs
                       ).astype(np.float32)


def _statistics_of(vecnormalize: Any) -> Dict[str, np.ndarray]:
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    rms = vecnormalize.obs_rms
    if not isinstance(rms, RunningMeanStd):
        raise ValueError("the safe format takes the statistics of a Box observation, not of a dict of them")
    return {"mean": np.asarray(rms.mean, dtype=np.float64), "var": np.asarray(rms.var, dtype=np.float64),
            "count": np.asarray(float(rms.count), dtype=np.float64),
            "clip_obs": np.asarray(float(vecnormalize.clip_obs), dtype=np.float64),
            "epsilon": np.asarray(float(vecnormalize.epsilon), dtype=np.float64),
            "norm_obs": np.asarray(bool(vecnormalize.norm_obs))}


def _load_statistics(path: str, obs_shape: Tuple[int, ...]) -> SafeNormalizer:
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:
        raise ValueError(f"{path}: not a readable .npz of plain arrays ({_first_line(exc)})") from None
    missing = [k for k in STAT_ARRAYS if k not in arrays]
    extra = [k for k in arrays if k not in STAT_ARRAYS]
    if missing or extra:
        raise ValueError(f"{path}: " + "; ".join(
            part for part in (f"lacks {', '.join(missing)}" if missing else "",
                              f"holds unknown arrays {', '.join(extra)}" if extra else "") if part)
            + f" (a statistics file holds {', '.join(STAT_ARRAYS)})")
    for key, shape in STAT_ARRAYS.items():
        want = obs_shape if shape is None else shape
        a = arrays[key]
        if a.shape != want:
            raise ValueError(f"{path}: {key} has shape {list(a.shape)}; the observation space needs {list(want)}")
        kind = "b" if key == "norm_obs" else "f"
        if a.dtype.kind != kind:
            raise ValueError(f"{path}: {key} has dtype {a.dtype}, not {'bool' if kind == 'b' else 'a float'}")
    if not (np.all(np.isfinite(arrays["mean"])) and np.all(np.isfinite(arrays["var"])) and np.all(arrays["var"] >= 0)):
        raise ValueError(f"{path}: mean must be finite and var finite and >= 0")
    for key in ("count", "clip_obs", "epsilon"):
        if not (np.isfinite(arrays[key]) and arrays[key] > 0):
            raise ValueError(f"{path}: {key} = {float(arrays[key])!r} must be a finite number > 0")
    return SafeNormalizer(arrays["mean"].astype(np.float64), arrays["var"].astype(np.float64),
                          float(arrays["count"]), float(arrays["clip_obs"]), float(arrays["epsilon"]),
                          bool(arrays["norm_obs"]))


# ---------------------------------------------------------------------------------------------
# the policy

def _algo_of(model: Any) -> str:
    from stable_baselines3 import PPO, SAC, TD3

    for algo, cls in (("ppo", PPO), ("sac", SAC), ("td3", TD3)):
        if isinstance(model, cls):
            return algo
    if type(model).__module__.startswith("sb3_contrib."):  # imported only for its own models
        from sb3_contrib import RecurrentPPO

        if isinstance(model, RecurrentPPO):
            return "recurrent_ppo"
    raise ValueError(f"the safe format takes PPO, SAC, TD3 and RecurrentPPO models, not {type(model).__name__}")


def _recurrent_policy_class() -> Any:
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

    return RecurrentActorCriticPolicy


def _predicting_policy(model: Any) -> Tuple[str, Any]:
    """(class name, the torch module that predicts) of a model: PPO's policy, SAC's and TD3's actor."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import Actor as SACActor
    from stable_baselines3.td3.policies import Actor as TD3Actor

    algo = _algo_of(model)
    name, module = {"ppo": ("ActorCriticPolicy", model.policy), "sac": ("SACActor", getattr(model, "actor", None)),
                    "td3": ("TD3Actor", getattr(model, "actor", None)),
                    "recurrent_ppo": ("RecurrentActorCriticPolicy", model.policy)}[algo]
    cls = (_recurrent_policy_class() if algo == "recurrent_ppo" else
           {"ActorCriticPolicy": ActorCriticPolicy, "SACActor": SACActor, "TD3Actor": TD3Actor}[name])
    if type(module) is not cls:  # a subclass could predict otherwise: refuse rather than save what would differ
        raise ValueError(f"the safe format takes SB3's {cls.__name__} for {algo}, not {type(module).__name__}")
    return name, module


def _kwargs_of(name: str, module: Any) -> Dict[str, Any]:
    from stable_baselines3.common.torch_layers import FlattenExtractor

    params = module._get_constructor_parameters()
    kwargs: Dict[str, Any] = {}
    for key in POLICY_KWARGS[name]:
        if key == "features_extractor_class":
            extractor = params.get("features_extractor_class", type(params.get("features_extractor")))
            if extractor is not FlattenExtractor or params.get("features_extractor_kwargs"):
                raise ValueError(f"the safe format takes the FlattenExtractor without arguments, not {extractor}")
            kwargs[key] = "FlattenExtractor"
        elif key == "activation_fn":
            act = params["activation_fn"]
            if act.__name__ not in ACTIVATIONS or act.__module__ != "torch.nn.modules.activation":
                raise ValueError(f"the safe format takes the activations {', '.join(ACTIVATIONS)}, not {act}")
            kwargs[key] = act.__name__
        elif key == "share_features_extractor":
            kwargs[key] = bool(module.share_features_extractor)
        elif key in LSTM_KWARGS:
            kwargs[key] = _lstm_kwarg(module, key)
        else:
            kwargs[key] = params[key]
    json.dumps(kwargs, allow_nan=False)  # plain JSON, or refuse now
    return kwargs


def _lstm_kwarg(module: Any, key: str) -> Any:
    """An LSTM argument of a RecurrentActorCriticPolicy, from its actor LSTM and its flags."""
    if key == "lstm_hidden_size":
        return int(module.lstm_actor.hidden_size)
    if key == "n_lstm_layers":
        return int(module.lstm_actor.num_layers)
    if key == "lstm_kwargs":
        extra = dict(module.lstm_kwargs)
        if not set(extra) <= set(LSTM_MODULE_KWARGS):
            raise ValueError(f"the safe format takes lstm_kwargs of {', '.join(LSTM_MODULE_KWARGS)} only, not {extra}")
        return extra
    return bool(getattr(module, key))


def _constant_schedule(_: float) -> float:
    return 0.0


def build_policy(spec: Dict[str, Any], where: str) -> Any:
    """The policy module a safe policy JSON describes, with fresh weights (``where`` names the
    file in errors). Only the classes of POLICY_CLASSES, with the arguments of POLICY_KWARGS."""
    import torch.nn as nn
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.preprocessing import get_flattened_obs_dim
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from stable_baselines3.sac.policies import Actor as SACActor
    from stable_baselines3.td3.policies import Actor as TD3Actor

    if not isinstance(spec, dict) or spec.get("format") != FORMAT:
        raise ValueError(f"{where}: not a safe policy file (its 'format' must be {FORMAT!r})")
    if spec.get("version") != VERSION:
        raise ValueError(f"{where}: version {spec.get('version')!r}; this contour-gym reads version {VERSION}")
    name = spec.get("policy_class")
    if name not in POLICY_CLASSES:
        raise ValueError(f"{where}: policy_class {name!r} is not one of the classes the safe format rebuilds "
                         f"({', '.join(POLICY_CLASSES)})")
    if spec.get("algo") != POLICY_CLASSES[name]:
        raise ValueError(f"{where}: algo {spec.get('algo')!r} does not go with policy_class {name!r} "
                         f"({POLICY_CLASSES[name]!r} does)")
    obs_space = space_from_json(spec.get("observation_space"), f"{where}: observation_space")
    act_space = space_from_json(spec.get("action_space"), f"{where}: action_space")
    if name in ("SACActor", "TD3Actor") and act_space.__class__.__name__ != "Box":
        raise ValueError(f"{where}: {name} needs a Box action_space")
    if obs_space.__class__.__name__ != "Box":
        raise ValueError(f"{where}: the observation_space must be a Box")
    given = spec.get("kwargs")
    if not isinstance(given, dict):
        raise ValueError(f"{where}: kwargs must be an object")
    missing = [k for k in POLICY_KWARGS[name] if k not in given]
    extra = [k for k in given if k not in POLICY_KWARGS[name]]
    if missing or extra:
        raise ValueError(f"{where}: kwargs " + "; ".join(p for p in (
            f"lack {', '.join(missing)}" if missing else "", f"hold unknown {', '.join(extra)}" if extra else "") if p)
            + f" ({name} takes {', '.join(POLICY_KWARGS[name])})")
    kwargs = dict(given)
    if kwargs["activation_fn"] not in ACTIVATIONS:
        raise ValueError(f"{where}: activation_fn {kwargs['activation_fn']!r} is not one of {', '.join(ACTIVATIONS)}")
    kwargs["activation_fn"] = getattr(nn, kwargs["activation_fn"])
    if kwargs.pop("features_extractor_class") not in FEATURES_EXTRACTORS:
        raise ValueError(f"{where}: features_extractor_class is not one of {', '.join(FEATURES_EXTRACTORS)}")
    _check_net_arch(kwargs["net_arch"], name, where)
    if name == "RecurrentActorCriticPolicy":
        _check_lstm_kwargs(kwargs, where)
    try:
        if name in ("ActorCriticPolicy", "RecurrentActorCriticPolicy"):
            share = kwargs.pop("share_features_extractor")
            cls = ActorCriticPolicy if name == "ActorCriticPolicy" else _recurrent_policy_class()
            policy = cls(obs_space, act_space, _constant_schedule, features_extractor_class=FlattenExtractor,
                         share_features_extractor=share, **kwargs)
        else:
            if kwargs["features_dim"] != get_flattened_obs_dim(obs_space):
                raise ValueError(f"features_dim {kwargs['features_dim']!r} is not the observation's size "
                                 f"{get_flattened_obs_dim(obs_space)}")
            cls = SACActor if name == "SACActor" else TD3Actor
            policy = cls(obs_space, act_space, features_extractor=FlattenExtractor(obs_space), **kwargs)
    except (TypeError, ValueError, AssertionError, RuntimeError) as exc:
        raise ValueError(f"{where}: {name} cannot be built from its kwargs ({_first_line(exc)})") from None
    return policy.to("cpu")


def _check_lstm_kwargs(kwargs: Dict[str, Any], where: str) -> None:
    for key in ("lstm_hidden_size", "n_lstm_layers"):
        n = kwargs[key]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 65536:
            raise ValueError(f"{where}: {key} {n!r} must be an integer in [1, 65536]")
    for key in ("shared_lstm", "enable_critic_lstm"):
        if not isinstance(kwargs[key], bool):
            raise ValueError(f"{where}: {key} {kwargs[key]!r} must be true or false")
    extra = kwargs["lstm_kwargs"]
    if not isinstance(extra, dict) or not set(extra) <= set(LSTM_MODULE_KWARGS) or not all(
            isinstance(v, (bool, int, float)) for v in extra.values()):
        raise ValueError(f"{where}: lstm_kwargs {extra!r} must be an object of {', '.join(LSTM_MODULE_KWARGS)} "
                         "(plain values)")


def _check_net_arch(net_arch: Any, name: str, where: str) -> None:
    def sizes(x: Any) -> bool:
        return isinstance(x, list) and all(isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 65536 for n in x)

    actor_critic = name in ("ActorCriticPolicy", "RecurrentActorCriticPolicy")
    ok = sizes(net_arch) or (actor_critic and isinstance(net_arch, dict)
                             and set(net_arch) <= {"pi", "vf"} and all(sizes(v) for v in net_arch.values()))
    if not ok:
        raise ValueError(f"{where}: net_arch {net_arch!r} must be a list of layer sizes"
                         + (" (or {'pi': [...], 'vf': [...]})" if actor_critic else ""))


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0][:300]


# ---------------------------------------------------------------------------------------------
# save and load

def save_safe_agent(out: str, model: Any, vecnormalize: Any, which: str = "best") -> List[str]:
    """Write the safe files of ``model`` and its VecNormalize into the folder ``out``: the best
    model's (best_policy.json, best_policy.pt, best_vecnormalize.npz) or, with which="final", the
    final one's (policy.json, policy.pt, vecnormalize.npz). Each file is written whole, the JSON
    last (it holds the others' hashes). Returns the paths written. Raises ValueError for a model
    the format does not cover (another class, extractor or activation), before writing."""
    import torch

    if which not in SAFE_FILES:
        raise ValueError(f"which = {which!r} must be one of {', '.join(SAFE_FILES)}")
    if vecnormalize is None:
        raise ValueError("an agent is saved with its observation statistics (VecNormalize); got None")
    name, module = _predicting_policy(model)
    spec: Dict[str, Any] = {"format": FORMAT, "version": VERSION, "algo": POLICY_CLASSES[name], "policy_class": name,
                            "kwargs": _kwargs_of(name, module),
                            "observation_space": space_to_json(module.observation_space),
                            "action_space": space_to_json(module.action_space)}
    stats = _statistics_of(vecnormalize)
    if stats["mean"].shape != module.observation_space.shape:
        raise ValueError(f"the statistics' shape {list(stats['mean'].shape)} is not the observation's "
                         f"{list(module.observation_space.shape)}")
    json_name, weights_name, stats_name = SAFE_FILES[which]
    buffer = io.BytesIO()
    torch.save({k: v.detach().cpu().clone() for k, v in module.state_dict().items()}, buffer)
    weights = buffer.getvalue()
    buffer = io.BytesIO()
    np.savez(buffer, **stats)
    statistics = buffer.getvalue()
    spec["files"] = {"weights": weights_name, "weights_sha256": hashlib.sha256(weights).hexdigest(),
                     "statistics": stats_name, "statistics_sha256": hashlib.sha256(statistics).hexdigest()}
    text = json.dumps(spec, indent=1, allow_nan=False)
    paths = [os.path.join(out, n) for n in (weights_name, stats_name, json_name)]
    write_file_whole(paths[0], weights)
    write_file_whole(paths[1], statistics)
    write_file_whole(paths[2], text.encode())
    return paths


def safe_files_present(run_dir: str, which: str) -> List[str]:
    """The safe files of ``which`` (best or final) that stand in ``run_dir``."""
    return [n for n in SAFE_FILES[which] if os.path.isfile(os.path.join(run_dir, n))]


def load_safe_agent(run_dir: str, which: str = "best") -> Tuple[Any, SafeNormalizer]:
    """(policy, normaliser) from the safe files of ``which`` in ``run_dir``, never unpickling
    anything: ``policy.predict(normaliser.normalize_obs(obs), deterministic=True)`` gives the
    actions the pickled model gives. ValueError, naming the file and what is wrong, for a file
    missing, unreadable, of the wrong shape or of another save, or a class not allowed."""
    import torch

    json_name, weights_name, stats_name = SAFE_FILES[which]
    json_path = os.path.join(run_dir, json_name)
    present = safe_files_present(run_dir, which)
    missing = [n for n in SAFE_FILES[which] if n not in present]
    if missing:
        raise ValueError(f"agent folder {run_dir!r} lacks {', '.join(missing)} of the safe format "
                         f"({', '.join(SAFE_FILES[which])})")
    try:
        with open(json_path) as fh:
            spec = json.load(fh)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{json_path}: not readable JSON ({_first_line(exc)})") from None
    policy = build_policy(spec, json_path)
    files = spec.get("files")
    if not isinstance(files, dict) or files.get("weights") != weights_name or files.get("statistics") != stats_name:
        raise ValueError(f"{json_path}: 'files' must name {weights_name} and {stats_name} with their sha256")
    for key, name in (("weights_sha256", weights_name), ("statistics_sha256", stats_name)):
        if sha256_of(os.path.join(run_dir, name)) != files.get(key):
            raise ValueError(f"{os.path.join(run_dir, name)} is not the file {json_name} was saved with "
                             f"(its sha256 differs): the two come from different saves, or one was cut short")
    weights_path = os.path.join(run_dir, weights_name)
    try:
        state = torch.load(weights_path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise ValueError(f"{weights_path}: not a weights-only state_dict ({_first_line(exc)})") from None
    expected = policy.state_dict()
    if not isinstance(state, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor)
                                              for k, v in state.items()):
        raise ValueError(f"{weights_path}: not a state_dict (a mapping of names to tensors)")
    missing = [k for k in expected if k not in state]
    extra = [k for k in state if k not in expected]
    if missing or extra:
        raise ValueError(f"{weights_path}: " + "; ".join(p for p in (
            f"lacks {', '.join(missing)}" if missing else "", f"holds unknown {', '.join(extra)}" if extra else "") if p)
            + f" for the {spec['policy_class']} of {json_name}")
    for key, want in expected.items():
        got = state[key]
        if tuple(got.shape) != tuple(want.shape):
            raise ValueError(f"{weights_path}: {key} has shape {list(got.shape)}; the {spec['policy_class']} of "
                             f"{json_name} needs {list(want.shape)}")
        if got.dtype != want.dtype:
            raise ValueError(f"{weights_path}: {key} has dtype {got.dtype}, not {want.dtype}")
    policy.load_state_dict(state, strict=True)
    policy.set_training_mode(False)
    normalizer = _load_statistics(os.path.join(run_dir, stats_name), tuple(policy.observation_space.shape))
    return policy, normalizer


def load_pickled(run_dir: str, which: str, algo: str) -> Tuple[Any, Any]:
    """(model, VecNormalize) from the pickle files of ``which``: this RUNS any code they hold."""
    import pickle

    from stable_baselines3.common.vec_env import VecNormalize

    from agents.models import model_class

    model_name, stats_name = PICKLE_FILES[which]
    model = model_class(algo).load(os.path.join(run_dir, model_name), device="cpu")
    try:
        with open(os.path.join(run_dir, stats_name), "rb") as fh:
            normalizer = pickle.load(fh)  # a pickle can run code: only on the explicit pickle path
    except Exception as exc:
        raise ValueError(f"agent folder {run_dir!r}: {stats_name} cannot be read ({_first_line(exc)})") from None
    if not isinstance(normalizer, VecNormalize):
        raise ValueError(f"agent folder {run_dir!r}: {stats_name} holds no VecNormalize statistics")
    normalizer.training = False
    normalizer.norm_reward = False
    return model, normalizer


def pickle_only_message(run_dir: str) -> str:
    """What to do with a run folder that has only the pickle files (a run of an older version)."""
    return (f"agent folder {run_dir!r} holds only the pickle files (.zip, .pkl) of an older run, not the safe "
            f"files ({', '.join(SAFE_FILES['best'])}); convert it once with `contour-gym convert-agent {run_dir}` "
            "(python -m agents.safe_agent), or load it as agent-pickle:PATH. Both unpickle its files, which runs "
            "any code planted in them: do either only for your own runs")


def convert_agent(run_dir: str, which: Sequence[str] = ("best", "final")) -> List[str]:
    """Write the safe files beside the pickle files of ``run_dir``, for each of ``which`` whose
    pickles stand (the pickles stay). This unpickles them, which runs any code they hold:
    convert only your own runs. Returns the paths written."""
    cfg_path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(cfg_path):
        raise ValueError(f"agent folder {run_dir!r} has no config.json (not a `contour-gym train` run)")
    with open(cfg_path) as fh:
        algo = json.load(fh).get("algo")
    written: List[str] = []
    for w in which:
        if w not in PICKLE_FILES:
            raise ValueError(f"which = {w!r} must be best or final")
        names = PICKLE_FILES[w]
        standing = [n for n in names if os.path.isfile(os.path.join(run_dir, n))]
        if not standing:
            continue
        if len(standing) < len(names):
            raise ValueError(f"agent folder {run_dir!r} has {standing[0]} but not "
                             f"{[n for n in names if n not in standing][0]}: nothing to convert it with")
        model, normalizer = load_pickled(run_dir, w, algo)
        written += save_safe_agent(run_dir, model, normalizer, which=w)
    if not written:
        raise ValueError(f"agent folder {run_dir!r} holds none of {', '.join(sum(PICKLE_FILES.values(), ()))}")
    return written


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", nargs="+", help="run folders of `contour-gym train` (your own: their pickles are loaded)")
    p.add_argument("--which", choices=("best", "final", "both"), default="both",
                   help="the best model's files, the final model's, or both (default; each whose pickles stand)")


def _run(args: argparse.Namespace) -> int:
    which = ("best", "final") if args.which == "both" else (args.which,)
    for run in args.run:
        for path in convert_agent(run, which):
            print(f"wrote {path}")
    print("converting unpickled the .zip and .pkl files (this runs any code in them): convert only your own runs; "
          "agent:PATH now loads the safe files")
    return 0


def register(subparsers: Any) -> None:
    """Add `contour-gym convert-agent` (through the entry-point group contour_gym.commands)."""
    p = subparsers.add_parser("convert-agent", help="write an older run folder's agent in the safe format "
                              "(no pickle) beside its pickles; this unpickles them once: only for your own runs")
    add_arguments(p)
    p.set_defaults(func=_run)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m agents.safe_agent RUN ...``: the same as `contour-gym convert-agent RUN ...`."""
    p = argparse.ArgumentParser(prog="contour-gym convert-agent", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    args = p.parse_args(argv)
    try:
        return _run(args)
    except ValueError as exc:
        p.exit(2, f"contour-gym convert-agent: {exc}\n")
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
