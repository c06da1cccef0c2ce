"""The reward: contour error first, priced against what a machine would not accept.

Each decision (10 ms by default) pays minus the cost of the window it ran, every term
made dimensionless by its scale so the weights say what one unit is worth against 10 um
of mean contour error (one unit of the first term). Units: mm, V.

    cost = mean eps* / contour_scale                                       (contour error)
         + tracking_weight * RMS axis error / tracking_scale                (axis tracking)
         + chatter_weight * mean |du| per axis-sample / chatter_scale      (command chatter)
         + saturation_weight * share of axis-samples at the rail |u| = u_max
         + lag_weight * max(0, RMS |r - p| - lag_tolerance) / lag_scale     (lag beyond tolerance)
         + gain_rate_weight * sum over tuned gains |change of ln gain| / gain_rate_scale
    reward = -min(cost, step_cost_max)

and each gain moves by at most ``gain_rate_limit`` in ln(gain) per decision toward the
action (a rate limit in log-gain space: what the agent asks for is where the gains head).

A stage that diverges (the exact contour error passes the 1 mm limit) or turns non-finite
ends the episode (terminated) and is charged step_cost_max for every step the episode had
left, this one included, plus one: no finishing continuation of the same start can
return less, so crashing never pays.

Why these defaults (measured on the bench preset with the paper's gains, and on the
settings the reward must not pay for; ``benchmarks/studies/reward_exploits.py`` prints them):

- contour_scale 10 um: one unit of cost is 10 um of mean contour error, the scale of the
  paper's Fig. 13 errors.
- tracking 0.1 per 0.1 mm: a mild pull toward following the reference in time.
- chatter 0.2 per V: the paper's gains move the command by about 0.4 V per sample on the
  bench (the switching term against encoder noise). Rail-to-rail switching (a = b = 80,
  kappa = 16, mu = 0.03 on the lab astroid) adds about 0.9 V per sample for 0.4 um less
  mean error; at 0.2 per V it costs four times what it gains. Chatter is current ripple:
  motor heating, audible noise and excitation of the table's modes.
- saturation 2 per unit share: a command at the rail all window long costs as much as
  20 um of mean contour error. At the rail the loop has no authority left, the integral
  winds up and the drive runs at its current limit.
- lag: the tracking error's magnitude (the lag along the path, plus the much smaller
  contour error) beyond 0.1 mm costs 1 per 20 um. The paper's gains lag 10-40 um on the
  paper's contours; a stage far behind its reference is late at every corner and
  overshoots when the program stops.
- gain rate: each gain moves at most 0.1 in ln(gain) (about 10 %) per decision, so the
  whole default box (ln 8^2 = 4.2) takes 42 decisions (0.42 s), and what remains costs
  0.5 per 0.1 moved (a move at the limit costs as much as 5 um of mean contour error). A
  drive's gain scheduling is bumpless and rate-limited.
- step_cost_max 20: a window's cost is clipped at 20 (200 um of mean contour error,
  well above any run that finishes), and a crash is charged 20 per step left.
"""
from dataclasses import dataclass, fields
from typing import Dict, Tuple

import numpy as np

from ..kernels import env_step as E
from ..validation import check_range


#: the fields the kernel reads, and their column of its reward row (the rate limit acts in before_step)
ROW_COLUMNS = {"contour_scale": E.R_CONTOUR_SCALE, "tracking_weight": E.R_TRACK_WEIGHT,
               "tracking_scale": E.R_TRACK_SCALE, "chatter_weight": E.R_CHATTER_WEIGHT,
               "chatter_scale": E.R_CHATTER_SCALE, "saturation_weight": E.R_SAT_WEIGHT,
               "lag_tolerance": E.R_LAG_TOLERANCE, "lag_weight": E.R_LAG_WEIGHT, "lag_scale": E.R_LAG_SCALE,
               "gain_rate_weight": E.R_RATE_WEIGHT, "gain_rate_scale": E.R_RATE_SCALE,
               "step_cost_max": E.R_STEP_COST_MAX}


@dataclass(frozen=True)
class RewardConfig:
    """The reward's weights, scales and limits (module docstring). mm, V."""

    contour_scale: float = 0.01  # mm
    tracking_weight: float = 0.1
    tracking_scale: float = 0.1  # mm
    chatter_weight: float = 0.2
    chatter_scale: float = 1.0  # V (mean |du| per axis-sample)
    saturation_weight: float = 2.0  # per unit share of axis-samples at the rail
    lag_tolerance: float = 0.1  # mm
    lag_weight: float = 1.0
    lag_scale: float = 0.02  # mm
    gain_rate_limit: float = 0.1  # largest |change of ln gain| per decision, per gain
    gain_rate_weight: float = 0.5
    gain_rate_scale: float = 0.1  # ln gain
    step_cost_max: float = 20.0

    def __post_init__(self) -> None:
        for name in ("contour_scale", "tracking_scale", "chatter_scale", "lag_scale", "gain_rate_scale",
                     "gain_rate_limit", "step_cost_max"):
            check_range(name, getattr(self, name), 0.0, 1e6, low_open=True)
        for name in ("tracking_weight", "chatter_weight", "saturation_weight", "lag_tolerance", "lag_weight",
                     "gain_rate_weight"):
            check_range(name, getattr(self, name), 0.0, 1e6)

    @classmethod
    def field_names(cls) -> Tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def row(self) -> np.ndarray:
        """The kernel's reward row (kernels/env_step R_*)."""
        r = np.zeros(E.NR)
        for name, column in ROW_COLUMNS.items():
            r[column] = getattr(self, name)
        return r

    def terms(self, window: Dict[str, float]) -> Dict[str, float]:
        """Each cost term of a window (a ContouringTask.window_info dict), in plain Python: the
        reward is -min(sum, step_cost_max) for a stage that is still running."""
        return {
            "contour": window["window_contour_error_ave"] / self.contour_scale,
            "tracking": self.tracking_weight * window["window_tracking_rms"] / self.tracking_scale,
            "chatter": self.chatter_weight * window["window_chatter"] / self.chatter_scale,
            "saturation": self.saturation_weight * window["window_saturation_fraction"],
            "lag": self.lag_weight * max(window["window_lag_rms"] - self.lag_tolerance, 0.0) / self.lag_scale,
            "gain_rate": self.gain_rate_weight * window["gain_change"] / self.gain_rate_scale,
        }

    def crash_charge(self, steps_left: int) -> float:
        """The reward of the step a stage stops in, ``steps_left`` counting that step."""
        return -self.step_cost_max * (max(steps_left, 1) + 1)

