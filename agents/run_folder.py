"""A training run's folder: which files make a run, its checkpoints (finding and loading them),
and what config.json records of the machine (package versions, git commit, kernel threads).

A run folder holds:
    .contour-gym.json     the marker of a folder contour-gym wrote (contour_gym.output_folder): only
                          a folder holding it is replaced by --force; runs of earlier versions lack
                          it and still resume (a resume adds it)
    config.json           the whole configuration, hyperparameters, package versions, the command
                          line as typed, the date, the host, the git commit and the numba
                          threads of the simulation kernel (written once)
    status.json           the steps done, where a resume started, the best evaluation reward, the
                          evaluation history and the training minutes, rewritten whole at every
                          evaluation and checkpoint and at the end (``finished``, or ``interrupted``
                          naming the signal)
    checkpoints/          model (and replay buffer, VecNormalize statistics) every checkpoint_freq steps
    best_model.zip        the best model on the validation suite (EvalCallback; the test suite stays unseen)
    best_vecnormalize.pkl its observation statistics
    model.zip             the final model;  vecnormalize.pkl: its observation statistics
    eval/                 the evaluation history (evaluations.npz)
    tb/                   TensorBoard logs
The .zip and .pkl files are pickles that can run code when loaded: load only your own.
"""
import glob
import os
import platform
import re
import subprocess
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from agents.models import model_class

RUN_FILES = ("config.json", "status.json", "model.zip", "vecnormalize.pkl", "best_model.zip",
             "best_vecnormalize.pkl",
             # the same models without pickle (agents/safe_agent.py), what agent:PATH loads
             "policy.json", "policy.pt", "vecnormalize.npz", "best_policy.json", "best_policy.pt",
             "best_vecnormalize.npz")
RUN_DIRS = ("checkpoints", "eval", "tb")


def checkpoints(run_dir: str) -> List[Tuple[int, str]]:
    """(steps, path) of the run's checkpoints, newest first."""
    found = []
    for path in glob.glob(os.path.join(run_dir, "checkpoints", "rl_model_*_steps.zip")):
        found.append((int(re.search(r"rl_model_(\d+)_steps", path).group(1)), path))
    return sorted(found, reverse=True)


def latest_checkpoint(run_dir: str) -> Tuple[Optional[str], int]:
    """(path, steps) of the newest checkpoint, or (None, -1) when there is none."""
    found = checkpoints(run_dir)
    return (found[0][1], found[0][0]) if found else (None, -1)


def run_artefacts(run_dir: str) -> List[str]:
    """The files and folders of a training run that already stand in run_dir."""
    names = RUN_FILES + RUN_DIRS
    return [n for n in names if os.path.exists(os.path.join(run_dir, n))]


def checkpoint_paths(run_dir: str, steps: int) -> Dict[str, str]:
    """The files of the checkpoint at ``steps`` (SB3 CheckpointCallback's names)."""
    stem = os.path.join(run_dir, "checkpoints", "rl_model_")
    return {"model": f"{stem}{steps}_steps.zip", "vecnormalize": f"{stem}vecnormalize_{steps}_steps.pkl",
            "replay_buffer": f"{stem}replay_buffer_{steps}_steps.pkl"}


def save_checkpoint(model: Any, run_dir: str) -> int:
    """A checkpoint of ``model`` now (as CheckpointCallback writes them: the model, then the
    replay buffer, then the observation statistics, so a checkpoint with its statistics is
    whole), unless one of these steps stands; returns its steps."""
    steps = int(model.num_timesteps)
    paths = checkpoint_paths(run_dir, steps)
    if os.path.isfile(paths["model"]) and os.path.isfile(paths["vecnormalize"]):
        return steps
    os.makedirs(os.path.dirname(paths["model"]), exist_ok=True)
    model.save(paths["model"])
    if hasattr(model, "save_replay_buffer") and getattr(model, "replay_buffer", None) is not None:
        model.save_replay_buffer(paths["replay_buffer"])
    vecnorm = model.get_vec_normalize_env()
    if vecnorm is not None:
        vecnorm.save(paths["vecnormalize"])
    return steps


def load_checkpoint(algo: str, run_dir: str, env: Any, tb_dir: str) -> Tuple[Any, Any, int]:
    """The newest checkpoint that loads whole (model and its VecNormalize statistics), with the env
    wrapped in those statistics; an incomplete newest one (an interrupted write) falls back to the
    one before. Returns (model, env, steps)."""
    from stable_baselines3.common.vec_env import VecNormalize

    problems = []
    for steps, path in checkpoints(run_dir):
        vecnorm_path = path.replace("rl_model_", "rl_model_vecnormalize_").replace(".zip", ".pkl")
        try:
            wrapped = VecNormalize.load(vecnorm_path, env)
            model = model_class(algo).load(path, env=wrapped, tensorboard_log=tb_dir)
        except Exception as exc:  # a truncated zip or pickle: try the one before
            problems.append(f"{os.path.basename(path)}: {type(exc).__name__}")
            continue
        buffer = path.replace("rl_model_", "rl_model_replay_buffer_").replace(".zip", ".pkl")
        if os.path.isfile(buffer) and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(buffer)
        return model, wrapped, steps
    raise ValueError(f"resume = {run_dir!r}: no checkpoint could be loaded "
                     f"({'; '.join(problems) or 'none saved yet'}); nothing to resume")


def kernel_threads() -> int:
    """The numba threads the simulation's parallel kernel may use in this process."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


def versions() -> Dict[str, str]:
    """The versions of python and the packages a run depends on."""
    import gymnasium
    import numba
    import stable_baselines3
    import torch

    import contour_gym

    return {"python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
            "gymnasium": gymnasium.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "contour_gym": contour_gym.__version__}


def git_commit() -> Optional[str]:
    """The commit of the checkout this package runs from, or None outside a git checkout."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        out = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None
