"""Training configurations as files: agents/hyperparams/ALGO.toml, an algorithm's default
hyperparameters (``algo`` and the SB3 keyword arguments, with a [policy_kwargs] table)."""
import os
import tomllib
from typing import Any, Dict, Optional

from agents.models import ALGOS

HERE = os.path.dirname(os.path.abspath(__file__))
HYPERPARAMS_DIR = os.path.join(HERE, "hyperparams")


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
