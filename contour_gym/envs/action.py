"""The action's parameterisation in one object: ActionConfig.

What an env's action means (ContouringEnv's card, Action Space) is set by eight of its
keyword arguments: which gains it tunes, the box's span, target or increment mode, the
hold band, the target deadband, preset gains, the gain line and its levels. ActionConfig
holds them, validates them in one place (the same ValueError messages as the env has always
raised: the argument, its value, the allowed range), and is what the task receives; the
task builds from it the gain map (GainMap, around its controller's gains), the gain line
(GainLine) and the action row before_step reads (``packed``, kernels/env_step AC_*).

The centre (the gains of the zero action) is the controller's, not the action's: an
ActionConfig says how the action moves the gains around whatever centre the task has.
Only the gain line's ends are checked against the box around that centre, when the task
builds the line (GainLine).

Units: gamma (-), a and b (1/s), kappa (-), mu (mm/s); the span is a factor (-); the hold
band and the deadband are in action units (an action unit moves ln(gain) by ln(gain_span)).
"""
import math
from dataclasses import dataclass, fields
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from ..kernels import env_step as E
from ..validation import check_choice, check_range
from .gain_line import GainLine, check_ends_shape, checked_levels
from .gains import ACTION_MODES, DEFAULT_HOLD_BAND, DEFAULT_SPAN, GAIN_COLUMNS, GAIN_NAMES, PAPER_GAINS, GainMap, \
    checked_span, checked_tuned

#: the most parameter sets action_mode "sets" takes (a drive's usual 2 to 8)
MAX_SETS = 8

#: the env keyword arguments an ActionConfig holds (its fields, by the same names)
ACTION_KWARGS = ("tuned_gains", "gain_span", "action_mode", "hold_band", "target_deadband", "preset_gains",
                 "gain_line", "gain_line_levels", "parameter_sets")


def default_tuned(controller_kind: str) -> Tuple[str, ...]:
    """The gains an env tunes unless told: all five for MF-ISMC, all but gamma for the others."""
    return GAIN_NAMES if controller_kind == "mf-ismc" else tuple(g for g in GAIN_NAMES if g != "gamma")


@dataclass(frozen=True)
class ActionConfig:
    """What an action means: the env's action arguments, validated (module docstring).

    | field | default | meaning |
    |-------|---------|---------|
    | tuned_gains | all five | the gains the action sets, a subset of gamma, a, b, kappa, mu, in action order |
    | gain_span | 8 | factor (-) from the centre's gain to an end of the box, in (1, 1000]: centre * span ** action |
    | action_mode | "target" | "target": the gains head for the action; "increment": the action moves them |
    | hold_band | 0.5 | increment mode: entries within this (action units) of 0 hold their gain, in [0, 0.95] |
    | target_deadband | 0 | target mode: a target within this (action units) of the gains holds them, in [0, 1] |
    | preset_gains | False | target mode: the episode's first action sets the gains at once, at no rate cost |
    | gain_line | None | two gain settings (dicts of the tuned gains, their units), a line's ends; needs preset_gains |
    | gain_line_levels | 0 | with gain_line: 0 a continuous line, K in [2, 101] that many settings along it |
    | parameter_sets | None | action_mode "sets": K in [2, 8] gain settings (dicts of the tuned gains); None: the paper's and the tuned |

    The gains move at most the reward's ``gain_rate_limit`` in ln(gain) per decision (``max_move``
    converts it to action units). ``from_env_kwargs`` builds one from an env's keyword arguments,
    ``env_kwargs`` gives them back."""

    tuned_gains: Tuple[str, ...] = GAIN_NAMES
    gain_span: float = DEFAULT_SPAN
    action_mode: str = "target"
    hold_band: float = DEFAULT_HOLD_BAND
    target_deadband: float = 0.0
    preset_gains: bool = False
    gain_line: Optional[Tuple[Dict[str, float], Dict[str, float]]] = None
    gain_line_levels: int = 0
    parameter_sets: Optional[Tuple[Dict[str, float], ...]] = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: the checked values replace the given ones
        if not isinstance(self.tuned_gains, (list, tuple)):
            raise ValueError(f"tuned_gains = {self.tuned_gains!r} must be a list of gain names from "
                             f"{', '.join(GAIN_NAMES)}")
        set_(self, "tuned_gains", checked_tuned(self.tuned_gains))
        set_(self, "gain_span", checked_span(self.gain_span))
        check_choice("action_mode", self.action_mode, ACTION_MODES)
        set_(self, "hold_band", check_range("hold_band", self.hold_band, 0.0, 0.95))
        set_(self, "target_deadband", check_range("target_deadband", self.target_deadband, 0.0, 1.0))
        if not isinstance(self.preset_gains, bool):
            raise ValueError(f"preset_gains = {self.preset_gains!r} must be True or False")
        if self.preset_gains and self.action_mode != "target":
            raise ValueError(f"preset_gains = True needs action_mode = 'target' (the first action is where the gains "
                             f"start), not {self.action_mode!r}")
        if self.gain_line is not None:
            if not self.preset_gains:
                raise ValueError("gain_line needs preset_gains = True: the drive starts on the line, configured "
                                 "before the program runs (preset_gains = False starts at the controller's gains)")
            set_(self, "gain_line_levels", checked_levels(self.gain_line_levels))
            check_ends_shape(self.gain_line, self.tuned_gains)
            set_(self, "gain_line", tuple(dict(end) for end in self.gain_line))
        elif self.gain_line_levels != 0:
            raise ValueError(f"gain_line_levels = {self.gain_line_levels!r} needs a gain_line: the levels are "
                             f"settings on it")
        else:
            set_(self, "gain_line_levels", 0)
        if self.action_mode == "sets":
            if self.preset_gains or self.gain_line is not None:
                raise ValueError("action_mode = 'sets' takes neither preset_gains nor gain_line: every switch, the "
                                 "first included, is instant and bumpless")
            set_(self, "parameter_sets", checked_sets(self.parameter_sets, self.tuned_gains))
        elif self.parameter_sets is not None:
            raise ValueError(f"parameter_sets = {self.parameter_sets!r} needs action_mode = 'sets', not "
                             f"{self.action_mode!r}")

    # ------------------------------------------------------------------ the env's arguments
    @classmethod
    def from_env_kwargs(cls, kwargs: Mapping[str, Any], controller_kind: str = "mf-ismc") -> "ActionConfig":
        """The action of an env's keyword arguments: the ACTION_KWARGS among ``kwargs`` (the
        others, which choose the scenario, the controller or the reward, are left to the env),
        each missing one at its default; tuned_gains None or missing is the controller's
        default (default_tuned)."""
        given = {k: kwargs[k] for k in ACTION_KWARGS if k in kwargs}
        if given.get("tuned_gains") is None:
            given["tuned_gains"] = default_tuned(controller_kind)
        return cls(**given)

    def env_kwargs(self) -> Dict[str, Any]:
        """The env keyword arguments of this action (JSON-friendly: lists, dicts, numbers);
        ``from_env_kwargs(c.env_kwargs()) == c``."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["tuned_gains"] = list(self.tuned_gains)
        out["gain_line"] = None if self.gain_line is None else [dict(end) for end in self.gain_line]
        out["parameter_sets"] = None if self.parameter_sets is None else [dict(s) for s in self.parameter_sets]
        return out

    def check_controller(self, controller_kind: str) -> None:
        """A ValueError if the tuned gains include one the controller does not use (gamma is
        MF-ISMC's only)."""
        if controller_kind != "mf-ismc" and "gamma" in self.tuned_gains:
            raise ValueError(f"tuned_gains = {self.tuned_gains!r} includes gamma, which controller = "
                             f"{controller_kind!r} does not use; tune it with 'mf-ismc' only")

    # ------------------------------------------------------------------ derived
    @property
    def log_span(self) -> float:
        """ln(gain) per unit of action."""
        return math.log(self.gain_span)

    @property
    def size(self) -> int:
        """Entries of the env's action: one on a gain line or with parameter sets (the set's index),
        else one per tuned gain."""
        return 1 if (self.gain_line is not None or self.parameter_sets is not None) else len(self.tuned_gains)

    @property
    def n_sets(self) -> int:
        """K, the parameter sets of action_mode "sets" (0 otherwise)."""
        return 0 if self.parameter_sets is None else len(self.parameter_sets)

    def max_move(self, gain_rate_limit: float) -> float:
        """The gain-rate limit (ln(gain) per decision, RewardConfig.gain_rate_limit) in action
        units per decision."""
        return gain_rate_limit / self.log_span

    def gain_map(self, centre: Optional[Mapping[str, float]] = None) -> GainMap:
        """The map from actions to gains around ``centre`` (the zero action's gains, a dict of
        all five; the paper's by default)."""
        return GainMap(self.tuned_gains, self.gain_span, paper=None if centre is None else dict(centre))

    def line(self, gain_map: GainMap, gain_rate_limit: float) -> Optional[GainLine]:
        """The gain line on ``gain_map`` (None without one); its ends must lie in the map's box
        (a ValueError naming the end, the gain and the box otherwise)."""
        if self.gain_line is None:
            return None
        return GainLine(list(self.gain_line), gain_map, self.max_move(gain_rate_limit), self.gain_line_levels)

    def columns(self) -> Tuple[np.ndarray, np.ndarray]:
        """The columns of C the tuned gains set and, per column, the action entry that feeds it."""
        columns = np.array([c for n in self.tuned_gains for c in GAIN_COLUMNS[n]], dtype=np.int64)
        source = np.array([i for i, n in enumerate(self.tuned_gains) for _ in GAIN_COLUMNS[n]], dtype=np.int64)
        return columns, source

    def packed(self, gain_rate_limit: float) -> np.ndarray:
        """The action row before_step reads (kernels/env_step AC_*), float64. With a gain line its
        deadband is 0: the task applies target_deadband to the line's coordinate (GainLine.move),
        and the kernel then moves every gain exactly where the line puts it."""
        columns, source = self.columns()
        row = np.zeros(E.action_row_size(len(columns)))
        row[E.AC_LOG_SPAN] = self.log_span
        # parameter sets switch at once (the box is 2 action units wide): bumpless by re-initialising
        # the controller's integral states (kernels/bumpless.py), not by a rate limit
        row[E.AC_MAX_MOVE] = 2.0 if self.action_mode == "sets" else self.max_move(gain_rate_limit)
        row[E.AC_INCREMENT] = 1.0 if self.action_mode == "increment" else 0.0
        row[E.AC_HOLD_BAND] = self.hold_band
        row[E.AC_DEADBAND] = 0.0 if self.gain_line is not None else self.target_deadband
        row[E.AC_N_COLUMNS] = len(columns)
        row[E.AC_COLUMNS::E.AC_FIELDS] = columns
        row[E.AC_COLUMNS + 1::E.AC_FIELDS] = source
        return row


def default_parameter_sets(tuned: Tuple[str, ...]) -> Tuple[Dict[str, float], ...]:
    """Action mode "sets"'s default K = 2: the paper's gains and the fixed-gain tuner's
    (contour_gym/shipped/tuned_gains.json), restricted to the tuned gains."""
    import json
    import os

    path = os.path.join(os.path.dirname(os.path.dirname(__file__)), "shipped", "tuned_gains.json")
    with open(path) as f:
        tuned_gains = json.load(f)["gains"]
    return tuple({g: float(src[g]) for g in tuned} for src in (PAPER_GAINS, tuned_gains))


def checked_sets(sets: Any, tuned: Tuple[str, ...]) -> Tuple[Dict[str, float], ...]:
    """The parameter sets as a tuple of dicts: K in [2, 8] dicts naming exactly the tuned gains, each
    value finite and > 0 (else ValueError); None is default_parameter_sets. The box is checked
    by the task, around its centre (check_sets_in_box)."""
    if sets is None:
        return default_parameter_sets(tuned)
    if not isinstance(sets, (list, tuple)) or not 2 <= len(sets) <= MAX_SETS:
        raise ValueError(f"parameter_sets = {sets!r} must be a list of 2 to {MAX_SETS} gain settings (dicts of "
                         f"{', '.join(tuned)})")
    out = []
    for i, s in enumerate(sets):
        if not isinstance(s, Mapping) or sorted(s) != sorted(tuned):
            raise ValueError(f"parameter_sets[{i}] = {s!r} must be a dict of exactly the tuned gains "
                             f"{', '.join(tuned)}")
        for g, v in s.items():
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0.0:
                raise ValueError(f"parameter_sets[{i}][{g!r}] = {v!r} must be a finite gain > 0")
        out.append({g: float(s[g]) for g in tuned})
    return tuple(out)


def check_sets_in_box(sets: Tuple[Dict[str, float], ...], gain_map: GainMap) -> np.ndarray:
    """The sets in action units (K, n) around the map's centre; a set outside the box is a
    ValueError naming it, the gain and the box."""
    bounds = gain_map.bounds()
    for i, s in enumerate(sets):
        for g, v in s.items():
            lo, hi = bounds[g]
            if not lo * (1.0 - 1e-12) <= v <= hi * (1.0 + 1e-12):
                raise ValueError(f"parameter_sets[{i}][{g!r}] = {v!r} lies outside the gain box [{lo:g}, {hi:g}] "
                                 f"around the controller's gains (gain_span {gain_map.span:g})")
    acts = np.array([[s[g] for g in gain_map.tuned] for s in sets])
    return np.clip(gain_map.action(acts), -1.0, 1.0)


def as_action(action: Any) -> ActionConfig:
    """An ActionConfig as given, or the default one tuning the named gains (a list or tuple of
    names, as ContouringTask took before there was an ActionConfig)."""
    if isinstance(action, ActionConfig):
        return action
    if isinstance(action, (list, tuple)):
        return ActionConfig(tuned_gains=tuple(action))
    raise ValueError(f"action = {action!r} must be an ActionConfig (or a list of the gain names to tune, "
                     f"from {', '.join(GAIN_NAMES)})")


__all__ = ["ACTION_KWARGS", "ActionConfig", "MAX_SETS", "as_action", "check_sets_in_box", "checked_sets",
           "default_parameter_sets", "default_tuned"]
