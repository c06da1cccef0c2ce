"""MDP versions: what an env's episode end, reward and observation mean ("v1" or "v2").

v1 is every id's MDP up to Randomized-v3 and Toolpath-v0, unchanged bit for bit. v2
(ContouringEnv's card, "MDP v2") differs in four places, each for a reason measured on the
training draws:

- episode end: a run whose program is finished is ``terminated`` (the MDP has ended: there is
  no state after the last window), not ``truncated``; only an artificial limit (a
  ``max_episode_steps``) truncates. v1 reported the program's end as a truncation, so a
  learner bootstrapped gamma V(s_T) past the end of the run.
- divergence: a crash ends the run (terminated) and is charged CRASH_WINDOWS windows at the
  per-step clip (``step_cost_max``), once, not the clip for every step left; see
  ``crash_charge_v2`` for why crashing still does not pay.
- the gains' moves: no flat price per move (``gain_rate_weight`` 0); a move is priced by what
  it does to the machine, through the chatter, saturation, lag and contour-error terms.
- the observation (kernels/observe_v2.py): every entry scaled from measured distributions,
  no duplicated entries, a time-to-go and a 200 ms preview with the tool's engagement.
"""
from typing import Any, Dict, Mapping

from ..validation import check_choice

MDPS = ("v1", "v2")

#: a crash's one-off charge in windows at the per-step clip (see crash_charge_v2)
CRASH_WINDOWS = 5.0
#: v2's per-step clip (units of 10 um of mean contour error): 10 windows of 100 um
STEP_COST_MAX_V2 = 10.0

#: the reward fields v2 changes from RewardConfig's defaults (a given reward= overrides them)
V2_REWARD = {"gain_rate_weight": 0.0, "step_cost_max": STEP_COST_MAX_V2}


def checked_mdp(mdp: Any) -> str:
    """``mdp`` as given if it is one of MDPS, else a ValueError naming it."""
    check_choice("mdp", mdp, MDPS)
    return mdp


def reward_fields(mdp: str, given: Mapping[str, Any]) -> Dict[str, Any]:
    """The RewardConfig fields of an env: v2's defaults under the given ones (v1: the given ones)."""
    return dict(given) if mdp == "v1" else {**V2_REWARD, **dict(given)}


def crash_charge_v2(step_cost_max: float) -> float:
    """The reward (negative) of the step a v2 stage diverges in: CRASH_WINDOWS windows at the clip.

    Why crashing does not pay in expectation: a crash is charged CRASH_WINDOWS x step_cost_max
    = 50 units, 50 windows at 10 um of mean contour error. Finishing instead costs the rest of
    the run's windows; on the Randomized training draws a window costs a median of 0.17 units
    with the zero action and with random actions alike (benchmarks/studies/reward_scale.py), so
    the expected discounted rest of a run at SB3's discount 0.99 costs about 0.17 / (1 - 0.99)
    = 17 < 50, and undiscounted, on the 213-step default circle, 213 x 0.17 = 36 < 50. Crashing
    would pay only from a state whose expected rest costs 3 times the median window, all run
    long; the windows in which the error grows to the 1 mm limit are priced up to the clip
    besides. v1's charge (20 per step left) made a crash's return the largest number in the
    batch, setting VecNormalize's scale by the crashes alone."""
    return -CRASH_WINDOWS * step_cost_max


__all__ = ["CRASH_WINDOWS", "MDPS", "STEP_COST_MAX_V2", "V2_REWARD", "checked_mdp", "crash_charge_v2",
           "reward_fields"]
