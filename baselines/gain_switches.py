"""Gain switches: how often the gains in force start to move during a run, and when.

With g_k the gains in force at decision k (k = 0 .. n-1; each of the controller's gain
columns, ln g), decision k >= 1 is *moving* when max over the gains of |ln g_k - ln g_{k-1}|
> MOVE_TOLERANCE (1e-3 in ln, 0.1 %); a gain that keeps its value does not move, whatever it
is (an ISMC's gamma of 0 included). A *switch* is a moving decision whose predecessor is not
moving: a rate-limited ramp over several decisions counts once.

Decision 0's change from the controller's base gains (g_-1, the gains at rest before the first
decision) is the agent choosing its starting point: it is never a switch, but it is recorded
(``gain_first_moved``), and decision 0 counts as moving for its successor, so the ramp from
the base gains to that starting point is no switch either.

Per run: ``gain_switches`` (a count), ``gain_moving_share`` (the share of decisions 1 .. n-1
that move; 0 for a run of one decision), ``gain_first_moved`` and ``gain_switch_times_s``,
each switch's time (s): decision k's gains take force at k * decision period.
"""
from typing import Dict, List, Union

import numpy as np

#: the change of ln(gain) in one decision above which the gains move (0.1 %)
MOVE_TOLERANCE = 1e-3


def moving_decisions(gains: np.ndarray, base: np.ndarray) -> np.ndarray:
    """(n,) whether each decision's gains moved from the decision before (from ``base``, the
    gains at rest, for decision 0); ``gains`` (n, m) the gains in force at each decision, in
    their units (all >= 0), ``base`` (m,)."""
    g = np.vstack([np.asarray(base, dtype=float).reshape(1, -1), np.asarray(gains, dtype=float)])
    with np.errstate(divide="ignore", invalid="ignore"):
        step = np.abs(np.diff(np.log(g), axis=0))
    step[np.diff(g, axis=0) == 0.0] = 0.0  # a kept value has not moved (a zero's ln is -inf)
    return np.nan_to_num(step, nan=np.inf).max(axis=1, initial=0.0) > MOVE_TOLERANCE


def switch_summary(gains: np.ndarray, base: np.ndarray,
                   decision_period_s: float) -> Dict[str, Union[int, float, bool, List[float]]]:
    """A run's gain_switches, gain_moving_share, gain_first_moved and gain_switch_times_s (s)
    (the module docstring) from its gains in force at each decision (n, m) and the base gains
    (m,); a run of no decision has none of them."""
    moving = moving_decisions(gains, base) if len(gains) else np.zeros(0, dtype=bool)
    switches = np.flatnonzero(moving[1:] & ~moving[:-1]) + 1
    return {"gain_switches": int(len(switches)),
            "gain_moving_share": float(moving[1:].mean()) if len(moving) > 1 else 0.0,
            "gain_first_moved": bool(moving[0]) if len(moving) else False,
            "gain_switch_times_s": [float(k * decision_period_s) for k in switches]}
