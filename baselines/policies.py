"""Named policies for evaluation: the paper's baselines, tuned fixed gains, trained agents.

A policy spec is a string:
    reference       the paper's MF-ISMC gains (the zero action)
    random          uniform random actions on the MF-ISMC task (seeded: reproducible), the floor
    ismc            plain ISMC (gamma = 0), the paper's a, b, kappa, mu
    vg-ccc          variable-gain cross-coupling control with the paper's gains
    tuned:PATH      fixed gains found by `contour-gym tune-gains` (a JSON file)
    tuned           the tuned gains shipped with the package
    agent:PATH      a stable-baselines3 agent trained by `contour-gym train` (its output folder), loaded
                    from its safe files (no pickle: agents/safe_agent.py), so someone else's folder runs
                    none of its code
    agent-pickle:PATH  the same from its pickle files (model.zip, .pkl): they run any code planted in
                    them, so only for your own runs (older runs: `contour-gym convert-agent RUN` once)
    pretrained      the agent shipped with the package (its safe files)
"""
import json
import os
from dataclasses import dataclass, field
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

from contour_gym.envs.gains import GAIN_NAMES
from contour_gym.envs.options import split_env_kwargs
from contour_gym.envs.policies import ConstantPolicy, RandomPolicy

SHIPPED_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "contour_gym", "shipped")
POLICY_NAMES = ("reference", "random", "ismc", "vg-ccc", "tuned", "tuned:PATH", "agent:PATH", "agent-pickle:PATH",
                "pretrained")


@dataclass
class NamedPolicy:
    """A policy with the controller it drives: ``policy.predict(obs)`` gives the actions."""

    name: str
    controller: Any  # a name, or a dict of ControllerConfig fields
    tuned_gains: tuple
    policy: Any
    #: the rest of the task it was made for (action mode, span, reward, decision period, ...)
    task_kwargs: dict = field(default_factory=dict)


def load_tuned_gains(path: str) -> dict:
    """The gains (gamma, a, b, kappa, mu) saved by the tuner."""
    if not os.path.isfile(path):
        raise ValueError(f"tuned gains file {path!r} does not exist")
    with open(path) as fh:
        data = json.load(fh)
    gains = data.get("gains", data)
    missing = [g for g in GAIN_NAMES if g not in gains]
    if missing:
        raise ValueError(f"tuned gains file {path!r} lacks {missing}")
    return {g: float(gains[g]) for g in GAIN_NAMES}


class AgentPolicy:
    """A trained SB3 model with its observation normalisation (VecNormalize statistics), from the
    folder's safe files, or from its pickles with ``allow_pickle`` (only for your own runs)."""

    def __init__(self, run_dir: str, allow_pickle: bool = False) -> None:
        from agents.train import load_agent

        self.model, self.normalizer, self.config = load_agent(run_dir, allow_pickle=allow_pickle)

    def predict(self, observation: np.ndarray, state: Optional[Any] = None, episode_start: Optional[Any] = None,
                deterministic: bool = True) -> Tuple[np.ndarray, Optional[Any]]:
        obs = np.asarray(observation, dtype=np.float32)
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs)
        return self.model.predict(obs, deterministic=deterministic)


def agent_task_kwargs(env_kwargs: dict) -> dict:
    """The task kwargs an agent was trained with (envs.options.split_env_kwargs), but its
    controller and tuned gains (NamedPolicy's own fields): everything of its task but the
    scenario, so its actions mean what they meant. The scenario kwargs (a program, its
    blend_tolerance and feedrate_override, toolpath_share, a contour, the plant) are dropped:
    the suite or the program it is run on chooses them."""
    return {k: v for k, v in split_env_kwargs(env_kwargs)[1].items() if k not in ("controller", "tuned_gains")}


def make_policy(spec: str) -> NamedPolicy:
    """A NamedPolicy from a spec string (see the module docstring)."""
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"policy = {spec!r} must be one of {', '.join(POLICY_NAMES)}")
    mf = ("gamma", "a", "b", "kappa", "mu")
    if spec == "reference":
        return NamedPolicy(spec, "mf-ismc", mf, ConstantPolicy(np.zeros(5)))
    if spec == "random":
        return NamedPolicy(spec, "mf-ismc", mf, RandomPolicy(5, seed=0))
    if spec in ("ismc", "vg-ccc"):
        return NamedPolicy(spec, spec, mf[1:], ConstantPolicy(np.zeros(4)))
    if spec == "tuned" or spec.startswith("tuned:"):
        path = spec[len("tuned:"):] if spec.startswith("tuned:") else os.path.join(SHIPPED_DIR, "tuned_gains.json")
        if spec == "tuned" and not os.path.isfile(path):
            raise ValueError("policy = 'tuned': no tuned gains are shipped with this version yet; "
                             "run `contour-gym tune-gains` and use tuned:PATH")
        # fixed from the first sample: the zero action of an env centred on the tuned gains
        return NamedPolicy(spec, load_tuned_gains(path), mf, ConstantPolicy(np.zeros(5)))
    if spec == "pretrained" or spec.startswith("agent:") or spec.startswith("agent-pickle:"):
        allow_pickle = spec.startswith("agent-pickle:")
        path = spec.split(":", 1)[1] if ":" in spec else os.path.join(SHIPPED_DIR, "agent")
        if not os.path.exists(path):
            if spec == "pretrained":
                raise ValueError("policy = 'pretrained': no agent is shipped with this version yet; "
                                 "train one with `contour-gym train` and use agent:PATH")
            raise ValueError(f"agent folder {path!r} does not exist")
        agent = AgentPolicy(path, allow_pickle=allow_pickle)
        # the controller the agent was trained on: its gains are what the zero action means
        env_kwargs = agent.config.get("env_kwargs") or {}
        controller = env_kwargs.get("controller", "mf-ismc")
        return NamedPolicy(spec, controller, tuple(env_kwargs.get("tuned_gains", mf)), agent,
                           agent_task_kwargs(env_kwargs))
    raise ValueError(f"policy = {spec!r} is not one of {', '.join(POLICY_NAMES)}")


def policy_inputs(specs: Sequence[str]) -> List[str]:
    """The files and folders the policies named by ``specs`` read (tuned:PATH, agent:PATH,
    agent-pickle:PATH), so a command's output folder can be kept off them."""
    paths = []
    for spec in specs:
        for prefix in ("tuned:", "agent:", "agent-pickle:"):
            if isinstance(spec, str) and spec.startswith(prefix) and spec[len(prefix):]:
                paths.append(spec[len(prefix):])
    return paths
