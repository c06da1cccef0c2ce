"""The action: one entry in [-1, 1] per tuned gain, log-scaled around the paper's value.

gain = centre * span ** action, so action 0 is exactly the centre's gain (the paper's,
unless the env's controller names others) and the ends of the box are centre / span and
centre * span (span = DEFAULT_SPAN, 8).
Gains apply to both axes alike. Units: gamma (-), a and b (1/s), kappa (-), mu (mm/s).
"""
import math
from typing import Dict, Sequence, Tuple

import numpy as np

from ..kernels import layout as K
from ..validation import check_range

#: the paper's gains (Section IV) and the kernel columns each one sets
PAPER_GAINS: Dict[str, float] = {"gamma": 20.0, "a": 20.0, "b": 20.0, "kappa": 4.0, "mu": 0.125}
GAIN_COLUMNS: Dict[str, Tuple[int, ...]] = {
    "gamma": (K.C_GAMMA,),
    "a": (K.C_A, K.C_A + 1),
    "b": (K.C_B, K.C_B + 1),
    "kappa": (K.C_KAPPA, K.C_KAPPA + 1),
    "mu": (K.C_MU, K.C_MU + 1),
}
GAIN_NAMES = tuple(PAPER_GAINS)
#: the action box's factor each way from the centre gains (see ContouringEnv's card)
DEFAULT_SPAN = 8.0
#: what an action means: where the gains head ("target"), a move of them ("increment"), or which of
#: K named parameter sets is in force ("sets", a Discrete(K) action, switched bumplessly)
ACTION_MODES = ("target", "increment", "sets")
#: increment mode's band around 0 that holds a gain exactly (see ContouringEnv's card)
DEFAULT_HOLD_BAND = 0.5


def checked_tuned(tuned: Sequence[str]) -> Tuple[str, ...]:
    """The tuned gains as a tuple: at least one, each of GAIN_NAMES, none twice (else ValueError)."""
    tuned = tuple(tuned)
    if len(tuned) == 0:
        raise ValueError("tuned_gains = () must name at least one of " + ", ".join(GAIN_NAMES))
    for name in tuned:
        if name not in PAPER_GAINS:
            raise ValueError(f"tuned_gains entry {name!r} is not one of {', '.join(GAIN_NAMES)}")
    if len(set(tuned)) != len(tuned):
        raise ValueError(f"tuned_gains = {tuned!r} names a gain twice")
    return tuned


def checked_span(span: float) -> float:
    """The action box's factor each way from the centre, in (1, 1000] (else ValueError)."""
    return check_range("gain_span", span, 1.0, 1e3, low_open=True)


class GainMap:
    """Maps actions to gains for the tuned subset of GAIN_NAMES, and writes them into C rows.

    ``paper`` is the centre, the gains of the zero action (the paper's by default; the task
    passes its controller's). ActionConfig.gain_map builds one from the env's action."""

    def __init__(self, tuned: Sequence[str], span: float = DEFAULT_SPAN, paper: Dict[str, float] = None) -> None:
        self.tuned = checked_tuned(tuned)
        self.span = checked_span(span)
        self.paper = dict(PAPER_GAINS if paper is None else paper)
        self.base = np.array([self.paper[n] for n in tuned])
        self.log_span = math.log(self.span)
        # flat column list and, per column, which action entry feeds it
        self.columns = np.array([c for n in tuned for c in GAIN_COLUMNS[n]], dtype=np.int64)
        self.column_source = np.array([i for i, n in enumerate(tuned) for _ in GAIN_COLUMNS[n]], dtype=np.int64)

    @property
    def size(self) -> int:
        return len(self.tuned)

    def bounds(self) -> Dict[str, Tuple[float, float]]:
        """Each tuned gain's range (low, high)."""
        return {n: (b / self.span, b * self.span) for n, b in zip(self.tuned, self.base)}

    def gains(self, action: np.ndarray) -> np.ndarray:
        """Gains for an action (clipped to [-1, 1]); shape (..., size)."""
        return self.base * np.exp(self.log_span * np.clip(action, -1.0, 1.0))

    def action(self, gains: np.ndarray) -> np.ndarray:
        """The action that gives these gains (inverse of gains())."""
        return np.log(np.asarray(gains) / self.base) / self.log_span
