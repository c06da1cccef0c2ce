"""The freeze-after-first ablation (policy spec frozen:PATH): an agent that decides once per run.

FrozenPolicy wraps a policy with SB3's ``predict(obs, state, episode_start, deterministic)``
(policies.AgentPolicy, with or without memory). On the decision that starts a stage's run
(episode_start True for it, or state None) it asks the inner policy, as agent:PATH would be
asked there, and keeps that action; on every later decision of the run it repeats the kept
action, so the gains head for the first target and stay (target mode; in increment mode the
repeated move keeps moving them, as the repeated action means). Against agent:PATH's figures
this says what moving the gains during a run is worth.

The inner policy is asked only on decisions where some stage starts a run: between starts its
state would only feed actions that are thrown away, and at a start it begins afresh anyway.
"""
from typing import Any, NamedTuple, Optional, Tuple

import numpy as np


class FrozenState(NamedTuple):
    """What FrozenPolicy carries from step to step of its runs (one row per stage)."""

    #: the inner policy's state after the last decision it was asked (an AgentState, or None)
    inner: Any
    #: each stage's first action of its current run, (stages, entries) in action units
    first: np.ndarray


class FrozenPolicy:
    """``inner``'s first action of each run, repeated to the run's end (the module docstring)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def predict(self, observation: np.ndarray, state: Optional[FrozenState] = None,
                episode_start: Optional[Any] = None,
                deterministic: bool = True) -> Tuple[np.ndarray, FrozenState]:
        """The actions for ``observation`` (one stage's, or (stages, d)) and the FrozenState after
        this step: the inner policy's for the stages that start a run (episode_start True, or
        every stage with ``state`` None), each other stage's kept first action."""
        obs = np.asarray(observation)
        n = 1 if obs.ndim == 1 else len(obs)
        if state is None:
            starts = np.ones(n, dtype=bool)
        elif episode_start is None:
            starts = np.zeros(n, dtype=bool)
        else:
            starts = np.asarray(episode_start, dtype=bool).reshape(n)
        inner_state = None if state is None else state.inner
        if state is None:
            actions, inner_state = self.inner.predict(observation, None, starts, deterministic)
            first = np.array(actions).reshape(n, -1)
        else:
            first = state.first.copy()
            if starts.any():
                actions, inner_state = self.inner.predict(observation, state.inner, starts, deterministic)
                first[starts] = np.asarray(actions).reshape(n, -1)[starts]
        out = first[0].copy() if obs.ndim == 1 else first.copy()
        return out, FrozenState(inner_state, first)
