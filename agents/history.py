"""A window of past observations, the simpler memory beside a recurrent policy.

``history = K`` (a training configuration's key, agents/configs.py) gives the agent the last K
observations side by side, oldest first and the present one last: an observation of d entries
becomes one of K * d. Before a run's start the window holds zeros, and a reset (a new run, or a
stage's autoreset inside the vector env) zeroes it again, so nothing of one run leaks into the
next. This is gymnasium's FrameStackObservation(env, K, padding_type="zero") flattened, the
form a single env takes (``history_env``); that wrapper works on a gymnasium Env only, not on
the native vector env (a VectorEnv, whose stages reset one by one inside it), so the vector env
adapter (agents/sb3_vec_env.py) and the evaluation's agent (baselines/policies.py) stack with
:class:`HistoryWindow` instead. tests/test_recurrent.py checks the two give the same windows.

K = 1 is no window: the observation as it is (the default, and what every run before had).
"""
from typing import Any, Optional

import numpy as np

#: the longest window a configuration may ask for (decisions of 10 ms: 2.56 s of past)
MAX_HISTORY = 256


def check_history(history: Any) -> int:
    """``history`` as an int in [1, MAX_HISTORY]; None is 1 (no window). ValueError otherwise."""
    if history is None:
        return 1
    if isinstance(history, bool) or not isinstance(history, int) or not 1 <= history <= MAX_HISTORY:
        raise ValueError(f"history = {history!r} must be an integer in [1, {MAX_HISTORY}] (observations in the "
                         "window; 1: none)")
    return history


def history_space(space: Any, history: int) -> Any:
    """The Box of a window of ``history`` observations of the 1-D Box ``space`` (its bounds
    repeated; zero, the padding, lies inside every bound the envs have)."""
    from gymnasium import spaces

    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"history = {history} stacks 1-D Box observations, not {space}")
    if history == 1:
        return space
    return spaces.Box(low=np.tile(space.low, history), high=np.tile(space.high, history), dtype=space.dtype)


class HistoryWindow:
    """The windows of ``n`` runs side by side: (n, K * d) rows, oldest observation first."""

    def __init__(self, n: int, size: int, history: int, dtype: Any = np.float32) -> None:
        self.size, self.history = int(size), check_history(history)
        self.windows = np.zeros((int(n), self.history * self.size), dtype=dtype)

    def start(self, rows: np.ndarray, obs: np.ndarray) -> None:
        """Runs ``rows`` (a bool mask) begin with ``obs`` (their rows of it): zeros before it."""
        self.windows[rows] = 0
        self.windows[rows, -self.size:] = obs[rows]

    def push(self, obs: np.ndarray, rows: Optional[np.ndarray] = None) -> np.ndarray:
        """Each run (of ``rows``, default all) moves on by one observation; returns the windows (a copy)."""
        rows = np.ones(len(self.windows), dtype=bool) if rows is None else rows
        if self.history > 1:
            self.windows[rows, :-self.size] = self.windows[rows, self.size:]
        self.windows[rows, -self.size:] = obs[rows]
        return self.windows.copy()


def history_env(env: Any, history: int) -> Any:
    """A single gymnasium env seeing the window of ``history`` observations (K = 1: ``env`` itself):
    FrameStackObservation with zero padding, flattened to one row, oldest first."""
    from gymnasium.wrappers import FlattenObservation, FrameStackObservation

    history = check_history(history)
    if history == 1:
        return env
    return FlattenObservation(FrameStackObservation(env, history, padding_type="zero"))
