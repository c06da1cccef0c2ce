"""Named policies for evaluation: the paper's baselines, tuned fixed gains, trained agents.

A policy spec is a string:
    reference       the paper's MF-ISMC gains (the zero action)
    random          uniform random actions on the MF-ISMC task (seeded: reproducible), the floor
    ismc            plain ISMC (gamma = 0), the paper's a, b, kappa, mu
    vg-ccc          variable-gain cross-coupling control with the paper's gains
    tuned:PATH      fixed gains found by `contour-gym tune-gains` (a JSON file)
    tuned           the tuned gains shipped with the package (tuned on Randomized-like training scenarios)
    family-tuned:FAMILY  the gains tuned on a scenario family's training draws (machining,
                    disturbances, disturbances-v1, unknown-plant; shipped/tuned_family/FAMILY.json,
                    copies of benchmarks/results/tuned_family/FAMILY/tuned_gains.json): the
                    leaderboard's tuned-gains row of that family
    agent:PATH      a stable-baselines3 agent trained by `contour-gym train` (its output folder), loaded
                    from its safe files (no pickle: agents/safe_agent.py), so someone else's folder runs
                    none of its code
    agent-pickle:PATH  the same from its pickle files (model.zip, .pkl): they run any code planted in
                    them, so only for your own runs (older runs: `contour-gym convert-agent RUN` once)
    pretrained      the agent shipped with the package (its safe files)
    frozen:PATH     the freeze-after-first ablation of agent:PATH (the same safe files): each run's
                    first decision is the agent's, every later one repeats it until the stage's next
                    run starts (FrozenPolicy), so what moving the gains during a run is worth is
                    agent:PATH's figures against these

An agent with memory, a recurrent one (algo recurrent_ppo) or one trained on a window of past
observations (config.json's history K > 1, agents/history.py), keeps it in the state that
``predict(obs, state, episode_start, deterministic)`` takes and returns, as SB3's recurrent
policies do: the caller carries it from step to step of a run, and episode_start (one flag per
stage) marks the steps that begin a run, where the LSTM state and the window start afresh
(evaluation.deterministic_actions does this for every evaluation). FrozenPolicy (frozen:PATH)
carries its agent's state and each stage's first action in a FrozenState. Every other policy
ignores both and returns the state it was given.
"""
import json
import os
from dataclasses import dataclass, field, replace
from typing import Any, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from contour_gym.envs.gains import GAIN_NAMES
from contour_gym.envs.options import evaluation_task, split_env_kwargs
from contour_gym.envs.policies import ConstantPolicy, RandomPolicy

from .frozen_policy import FrozenPolicy

SHIPPED_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "contour_gym", "shipped")
POLICY_NAMES = ("reference", "random", "ismc", "vg-ccc", "tuned", "tuned:PATH", "family-tuned:FAMILY", "agent:PATH", "agent-pickle:PATH",
                "pretrained", "frozen:PATH")

#: the gains an MF-ISMC policy tunes, in action order
MF_TUNED = ("gamma", "a", "b", "kappa", "mu")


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


class AgentState(NamedTuple):
    """What an agent with memory carries from step to step of its runs (one row per stage)."""

    #: the recurrent policy's (hidden, cell) LSTM state, each (layers, stages, size); None without one
    lstm: Optional[Tuple[np.ndarray, np.ndarray]]
    #: the windows of past observations, (stages, K * d) raw (before normalisation); None without one
    window: Optional[np.ndarray]


class AgentPolicy:
    """A trained SB3 model with its observation normalisation (VecNormalize statistics), from the
    folder's safe files, or from its pickles with ``allow_pickle`` (only for your own runs).
    ``recurrent`` and ``history`` say what memory it has (the module docstring: its state)."""

    def __init__(self, run_dir: str, allow_pickle: bool = False) -> None:
        from agents.history import check_history
        from agents.train import load_agent

        self.model, self.normalizer, self.config = load_agent(run_dir, allow_pickle=allow_pickle)
        self.recurrent = self.config.get("algo") == "recurrent_ppo"
        try:
            self.history = check_history(self.config.get("history"))
        except ValueError as exc:
            raise ValueError(f"agent folder {run_dir!r}: config.json's {exc}") from None
        size = int(np.prod(self.model.observation_space.shape))
        if size % self.history:
            raise ValueError(f"agent folder {run_dir!r}: its policy's observation of {size} entries is no window of "
                             f"history = {self.history} observations")
        self.obs_size = size // self.history

    def predict(self, observation: np.ndarray, state: Optional[Any] = None, episode_start: Optional[Any] = None,
                deterministic: bool = True) -> Tuple[np.ndarray, Optional[Any]]:
        """The actions for ``observation`` (one stage's, or (stages, d)); with memory, and the
        AgentState after this step (``state`` None, or episode_start True for a stage, starts
        that stage's memory afresh: a zero LSTM state, a window of zeros before ``observation``)."""
        obs = np.asarray(observation, dtype=np.float32)
        if not (self.recurrent or self.history > 1):  # no memory: as before, the state passed through
            if self.normalizer is not None:
                obs = self.normalizer.normalize_obs(obs)
            return self.model.predict(obs, deterministic=deterministic)
        from agents.history import HistoryWindow

        batch = obs.reshape(1, -1) if obs.ndim == 1 else obs
        n = len(batch)
        if episode_start is None or state is None:
            starts = np.full(n, state is None)
        else:
            starts = np.asarray(episode_start, dtype=bool).reshape(n)
        window = None
        if self.history > 1:
            window = HistoryWindow(n, self.obs_size, self.history)
            if state is not None and state.window is not None:
                window.windows[:] = state.window
            window.push(batch, ~starts)
            window.start(starts, batch)
            batch = window.windows.copy()
        if self.normalizer is not None:
            batch = self.normalizer.normalize_obs(batch)
        if self.recurrent:
            actions, lstm = self.model.predict(batch, state=None if state is None else state.lstm,
                                               episode_start=starts, deterministic=deterministic)
        else:
            actions, lstm = self.model.predict(batch, deterministic=deterministic)
        actions = actions[0] if obs.ndim == 1 else actions
        return actions, AgentState(lstm if self.recurrent else None, None if window is None else window.windows.copy())


def agent_task_kwargs(env_kwargs: dict) -> dict:
    """The task kwargs an agent was trained with (envs.options.split_env_kwargs), but its
    controller and tuned gains (NamedPolicy's own fields): everything of its task but the
    scenario, so its actions mean what they meant. The scenario kwargs (a program, its
    blend_tolerance and feedrate_override, toolpath_share, a contour, the plant) are dropped:
    the suite or the program it is run on chooses them."""
    return {k: v for k, v in split_env_kwargs(env_kwargs)[1].items() if k not in ("controller", "tuned_gains")}


def family_tuned_path(family: str) -> str:
    """The shipped gains tuned on ``family``'s training draws (a JSON file)."""
    from contour_gym.envs.families import FAMILIES

    if family not in FAMILIES:
        raise ValueError(f"policy = 'family-tuned:{family}': the family must be one of {', '.join(FAMILIES)}")
    return os.path.join(SHIPPED_DIR, "tuned_family", f"{family}.json")


def make_policy(spec: str) -> NamedPolicy:
    """A NamedPolicy from a spec string (see the module docstring)."""
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"policy = {spec!r} must be one of {', '.join(POLICY_NAMES)}")
    mf = MF_TUNED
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
    if spec.startswith("family-tuned:"):
        return NamedPolicy(spec, load_tuned_gains(family_tuned_path(spec[len("family-tuned:"):])), mf,
                           ConstantPolicy(np.zeros(5)))
    if spec == "pretrained" or spec.startswith("agent:") or spec.startswith("agent-pickle:"):
        return _agent_policy(spec)
    if spec.startswith("frozen:") and spec[len("frozen:"):]:
        # the agent's own NamedPolicy (controller, tuned gains, task), its policy frozen after each run's first action
        agent = _agent_policy("agent:" + spec[len("frozen:"):])
        return replace(agent, name=spec, policy=FrozenPolicy(agent.policy))
    raise ValueError(f"policy = {spec!r} is not one of {', '.join(POLICY_NAMES)}")


def _agent_policy(spec: str) -> NamedPolicy:
    """The NamedPolicy of ``pretrained``, ``agent:PATH`` or ``agent-pickle:PATH``."""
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
    # the task as trained: its env id's registered kwargs (an MDP v2 or family id's mdp and
    # decision period) under its env_kwargs
    env_id = agent.config.get("env_id")
    trained = evaluation_task(env_id, env_kwargs)[1] if env_id else env_kwargs
    return NamedPolicy(spec, controller, tuple(env_kwargs.get("tuned_gains", MF_TUNED)), agent,
                       agent_task_kwargs(trained))


def policy_inputs(specs: Sequence[str]) -> List[str]:
    """The files and folders the policies named by ``specs`` read (tuned:PATH, agent:PATH,
    agent-pickle:PATH, frozen:PATH), so a command's output folder can be kept off them."""
    paths = []
    for spec in specs:
        for prefix in ("tuned:", "agent:", "agent-pickle:", "frozen:"):
            if isinstance(spec, str) and spec.startswith(prefix) and spec[len(prefix):]:
                paths.append(spec[len(prefix):])
    return paths
