"""Training configurations as files, as rl-baselines3-zoo keeps them.

Two forms of TOML file:

agents/configs/NAME.toml, a named training configuration: everything a run needs but its seed
and its folder, so that ``contour-gym train --config NAME --seed 1 --out DIR`` trains it::

    algo = "ppo"                          # ppo, sac, td3 or recurrent_ppo (required)
    env_id = "contour_gym/Randomized-v1"  # the registered env id
    history = 4                           # optional: the agent sees its last 4 observations
                                          #   (agents/history.py; default 1, the present one)
    n_envs = 8                            # the training budget and its bookkeeping, each optional:
    timesteps = 20_000_000                #   stages of the vector env, env steps in all,
    max_minutes = 8.0                     #   the wall-clock limit,
    checkpoint_freq = 400                 #   env steps between checkpoints and between
    eval_freq = 400                       #   validation-suite evaluations
    [hyperparams]                         # the SB3 keyword arguments (default: the algorithm's
    learning_rate = 3e-4                  #   agents/hyperparams/ALGO.toml)
    [hyperparams.policy_kwargs]
    net_arch = [64, 64]
    [env_kwargs]                          # the env's keyword arguments (default: none)
    plant = "bench"
    [env_kwargs.controller]               # nested tables for dict arguments,
    gamma = 19.1
    [[env_kwargs.gain_line]]              # lists of tables for lists of dicts
    gamma = 19.1

Every configuration the results pages report is one of these files (the probes' as
probe_NAME.toml); tests/test_agent_configs.py checks each against the recorded runs'
summary.json under benchmarks/results (those not yet trained are listed there). Options given
with it (``--algo``, ``--env``, ``--history``,
``--env-kwargs``, ``--n-envs``, ``--timesteps``, ``--max-minutes``, ``--checkpoint-freq``,
``--eval-freq``; keyword arguments of ``agents.train.train``) override the file: the top-level
keys of ``--env-kwargs`` replace the file's (as the zoo's ``--env-kwargs``), and ``--algo``
naming another algorithm than the file's runs that algorithm's default hyperparameters. A run's
config.json records the resolved values and, under ``config_file``, the file's name, path,
sha256 and the options that overrode it.

agents/hyperparams/ALGO.toml, the hyperparameter-only form: ``algo`` and the SB3 keyword
arguments at the top level (with a [policy_kwargs] table), no env. These are the algorithms'
defaults (``--algo ALGO`` without ``--config``) and the variants the reported rounds started
from; ``--config path/to/file.toml`` of this form sets the hyperparameters only, as before.
A file is a training configuration when it has any of ``env_id``, ``hyperparams`` or
``env_kwargs``.
"""
import dataclasses
import hashlib
import os
import tomllib
from typing import Any, Dict, List, Optional, Tuple

from agents.history import check_history
from agents.models import ALGOS

HERE = os.path.dirname(os.path.abspath(__file__))
HYPERPARAMS_DIR = os.path.join(HERE, "hyperparams")
CONFIGS_DIR = os.path.join(HERE, "configs")

#: what `train` runs when neither a configuration file nor an option says otherwise (timesteps:
#: 100,000 for a new run, set in agents.train.train; history: None, no window, the present
#: observation only, and config.json then has no history key, as before the key existed)
DEFAULTS: Dict[str, Any] = {"algo": "ppo", "env_id": "contour_gym/Randomized-v1", "history": None, "n_envs": 8,
                            "timesteps": None, "max_minutes": None, "checkpoint_freq": 20_000, "eval_freq": 20_000}
#: the keys of a named training configuration
CONFIG_KEYS = ("algo", "env_id", "history", "hyperparams", "env_kwargs", "n_envs", "timesteps", "max_minutes",
               "checkpoint_freq", "eval_freq")
#: the command-line option of each overridable key
OPTIONS = {"algo": "--algo", "env_id": "--env", "history": "--history", "env_kwargs": "--env-kwargs",
           "n_envs": "--n-envs",
           "timesteps": "--timesteps", "max_minutes": "--max-minutes", "checkpoint_freq": "--checkpoint-freq",
           "eval_freq": "--eval-freq"}


def load_hyperparams(algo: str, path: Optional[str] = None) -> Dict[str, Any]:
    """The algorithm's hyperparameters from its TOML file (or ``path``, of the hyperparameter-only form)."""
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


def config_names() -> List[str]:
    """The named training configurations in agents/configs/."""
    return sorted(f[:-len(".toml")] for f in os.listdir(CONFIGS_DIR) if f.endswith(".toml"))


def config_path(config: str) -> str:
    """The file of ``config``: a name in agents/configs/ (without .toml), or a path to a TOML file
    (anything ending in .toml or holding a path separator)."""
    if config.endswith(".toml") or "/" in config or os.sep in config:
        if not os.path.isfile(config):
            raise ValueError(f"config file {config!r} does not exist")
        return config
    path = os.path.join(CONFIGS_DIR, f"{config}.toml")
    if not os.path.isfile(path):
        raise ValueError(f"config = {config!r} is neither a TOML file nor a named configuration in agents/configs/ "
                         f"({', '.join(config_names())})")
    return path


def is_training_config(data: Dict[str, Any]) -> bool:
    """Whether a parsed TOML file is a training configuration (not the hyperparameter-only form)."""
    return any(key in data for key in ("env_id", "hyperparams", "env_kwargs"))


@dataclasses.dataclass(frozen=True)
class TrainingConfig:
    """A named training configuration as read from its file (``settings``: the budget keys it sets)."""
    name: str
    path: str
    sha256: str
    algo: str
    env_id: Optional[str]
    hyperparams: Optional[Dict[str, Any]]
    env_kwargs: Optional[Dict[str, Any]]
    settings: Dict[str, Any]
    history: Optional[int] = None


def _read(path: str) -> Tuple[Dict[str, Any], str]:
    with open(path, "rb") as fh:
        raw = fh.read()
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"config file {path!r} is not valid TOML: {exc}") from None
    return data, hashlib.sha256(raw).hexdigest()


def load_config(config: str) -> TrainingConfig:
    """The named training configuration ``config`` (a name in agents/configs/ or a path), checked:
    its algo is known, it has no key beyond CONFIG_KEYS, its tables are tables."""
    path = config_path(config)
    data, sha = _read(path)
    if not is_training_config(data):
        raise ValueError(f"config file {path!r} holds hyperparameters only (no env_id, hyperparams or env_kwargs), "
                         "not a training configuration")
    unknown = sorted(set(data) - set(CONFIG_KEYS))
    if unknown:
        raise ValueError(f"config file {path!r}: {', '.join(map(repr, unknown))} is not one of "
                         f"{', '.join(CONFIG_KEYS)}")
    algo = data.get("algo")
    if algo not in ALGOS:
        raise ValueError(f"config file {path!r}: algo = {algo!r} is not one of {', '.join(ALGOS)}")
    for key in ("hyperparams", "env_kwargs"):
        if key in data and not isinstance(data[key], dict):
            raise ValueError(f"config file {path!r}: {key} must be a table")
    if "history" in data:
        try:
            check_history(data["history"])
        except ValueError as exc:
            raise ValueError(f"config file {path!r}: {exc}") from None
    name = os.path.basename(path)[:-len(".toml")] if path.endswith(".toml") else os.path.basename(path)
    budget = ("n_envs", "timesteps", "max_minutes", "checkpoint_freq", "eval_freq")
    settings = {k: data[k] for k in budget if k in data}
    return TrainingConfig(name=name, path=path, sha256=sha, algo=algo, env_id=data.get("env_id"),
                          hyperparams=data.get("hyperparams"), env_kwargs=data.get("env_kwargs"), settings=settings,
                          history=data.get("history"))


def _shown_path(path: str) -> str:
    """A configuration's path as config.json records it: agents/configs/NAME.toml for the package's own."""
    full = os.path.abspath(path)
    parent = os.path.dirname(HERE)
    return os.path.relpath(full, parent) if full.startswith(CONFIGS_DIR + os.sep) else full


def resolve_config(config: Optional[str], given: Dict[str, Any]) -> Tuple[Dict[str, Any], Optional[Dict[str, Any]]]:
    """(values, record) of a new run. ``given``: the options set by the caller (None: not given),
    keys among OPTIONS. ``values``: algo, env_id, history, hyperparams, env_kwargs and the budget keys,
    each from ``given``, else the configuration file, else DEFAULTS. ``record``: what config.json
    keeps of a named configuration (name, path, sha256, overrides: the options that changed a
    value of the file), or None without one; ``values`` also names the file the hyperparameters
    came from (``hyperparams_file``) and the configuration file read (``config_path``, or None) (no file, or one of the hyperparameter-only form,
    which sets the hyperparameters only)."""
    unknown = sorted(set(given) - set(OPTIONS))
    if unknown:
        raise ValueError(f"{', '.join(unknown)} cannot be given with a configuration (only {', '.join(OPTIONS)})")
    given = {k: v for k, v in given.items() if v is not None}
    named = None
    if config is not None:
        path = config_path(config)
        if is_training_config(_read(path)[0]):
            named = load_config(path)
    if named is None:
        values = dict(DEFAULTS)
        values.update({k: v for k, v in given.items() if k != "env_kwargs"})
        values["env_kwargs"] = given.get("env_kwargs")
        values["hyperparams"] = load_hyperparams(values["algo"], config)
        values["hyperparams_file"] = config or os.path.join(HYPERPARAMS_DIR, f"{values['algo']}.toml")
        values["config_path"] = config and path
        return values, None

    from_file = dict(DEFAULTS, algo=named.algo, **named.settings)
    if named.env_id is not None:
        from_file["env_id"] = named.env_id
    if named.history is not None:
        from_file["history"] = named.history
    values = dict(from_file)
    overrides = []
    for key in OPTIONS:  # in the options' order, whatever the caller's
        if key == "env_kwargs" or key not in given:
            continue
        value = given[key]
        if value != from_file[key]:
            overrides.append(key)
        values[key] = value
    own_file = os.path.join(HYPERPARAMS_DIR, f"{values['algo']}.toml")
    if values["algo"] == named.algo:
        values["hyperparams"] = (dict(named.hyperparams) if named.hyperparams is not None
                                 else load_hyperparams(named.algo))
        values["hyperparams_file"] = named.path if named.hyperparams is not None else own_file
    else:  # another algorithm than the file's: its own defaults, not the file's hyperparameters
        values["hyperparams"] = load_hyperparams(values["algo"])
        values["hyperparams_file"] = own_file
    values["config_path"] = named.path
    env_kwargs = dict(named.env_kwargs) if named.env_kwargs is not None else None
    if "env_kwargs" in given:
        if not isinstance(given["env_kwargs"], dict):
            raise ValueError(f"env_kwargs = {given['env_kwargs']!r} must be a dict")
        env_kwargs = dict(env_kwargs or {})
        for key, value in given["env_kwargs"].items():
            if key not in env_kwargs or env_kwargs[key] != value:
                overrides.append(f"env_kwargs.{key}")
            env_kwargs[key] = value
    values["env_kwargs"] = env_kwargs
    record = {"name": named.name, "path": _shown_path(named.path), "sha256": named.sha256, "overrides": overrides}
    return values, record
