"""A one-entry action: where the gains sit on a line in log-gain space between two settings.

Gain scheduling between two tuned operating points, as drives do it: one setting for smooth
paths, one stiff enough for cusps and fast feeds. Action -1 is the first setting, +1 the
second, and x between them gives each gain the log-space blend

    ln g(x) = ln g0 + (x + 1) / 2 * (ln g1 - ln g0),

which is a straight line in the gain map's action units too (they are affine in ln g).

Why: on the bench the stable region couples the gains (the modified feedback puts gamma in
front of the contour loop's a and b, so raising a or b alone at a high gamma destabilises
it, e.g. a 28.5 -> 91 /s at gamma 19), and an agent exploring five gains independently
walks off that ridge. The line between two settings that both finish every case keeps every
point a plausible setting and leaves the agent one thing to learn: how stiff, when.

The rate limit and the deadband act on x, so the gains stay on the line in transit: x moves
by at most the amount that moves the gain with the longest way by ``gain_rate_limit`` in
ln(gain) per decision.

With ``levels`` K >= 2 the line is a set of K gain settings, as a drive's parameter sets are:
the agent's target snaps to the nearest of K evenly spaced points of [-1, 1] (a tie goes to
the stiffer), and the gains still move there along the line at the rate limit. K = 2 is a
choice between the two settings. Why: a Gaussian policy unsure between the ends hedges in
the interior, and on a cusped program the interior can saturate more than either end (9 of
49 cusped training draws at the midpoint, `benchmarks/studies/line_levels.py`).

Units: gamma (-), a and b (1/s), kappa (-), mu (mm/s).
"""
from typing import Dict, Mapping, Sequence

import numpy as np

from .gains import GainMap

#: keeps the kernel's own per-gain rate limit from ever binding on a move along the line
_RATE_MARGIN = 1.0 - 1e-9
#: the most settings a quantised line may have (beyond that it is a continuous line in all but name)
MAX_LEVELS = 101


def checked_levels(levels: int) -> int:
    """gain_line_levels: 0 (a continuous line) or a whole number in [2, MAX_LEVELS] (else ValueError)."""
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or not (
            levels == 0 or 2 <= levels <= MAX_LEVELS):
        raise ValueError(f"gain_line_levels = {levels!r} must be 0 (a continuous line) or a whole number "
                         f"of settings in [2, {MAX_LEVELS}]")
    return int(levels)


def check_ends_shape(ends: Sequence[Mapping[str, float]], tuned: Sequence[str]) -> None:
    """gain_line is a list (or tuple) of two settings, each naming exactly the tuned gains (else
    ValueError); whether each value lies in the action box needs the centre (GainLine)."""
    if not isinstance(ends, (list, tuple)) or len(ends) != 2:
        raise ValueError(f"gain_line = {ends!r} must be a list of two gain settings (dicts of "
                         f"{', '.join(tuned)}), the ends of the line")
    for index, end in enumerate(ends):
        _check_end_names(index, end, tuned)


def _check_end_names(index: int, end: Mapping[str, float], tuned: Sequence[str]) -> None:
    if not isinstance(end, Mapping) or sorted(end) != sorted(tuned):
        names = sorted(end) if isinstance(end, Mapping) else end
        raise ValueError(f"gain_line[{index}] = {names!r} must give exactly the tuned gains {', '.join(tuned)}")


class GainLine:
    """Two gain settings (``ends``) of the tuned gains and the line between them.

    ``max_move`` is the gain-rate limit in the gain map's action units per decision;
    ActionConfig.line builds one from the env's action."""

    def __init__(self, ends: Sequence[Mapping[str, float]], gain_map: GainMap, max_move: float,
                 levels: int = 0) -> None:
        self.levels = checked_levels(levels)
        if not isinstance(ends, (list, tuple)) or len(ends) != 2:
            check_ends_shape(ends, gain_map.tuned)
        self.ends = tuple(self._checked_end(i, end, gain_map) for i, end in enumerate(ends))
        self.gain_map = gain_map
        low, high = (gain_map.action(np.array([end[g] for g in gain_map.tuned])) for end in self.ends)
        self.mid = (low + high) / 2.0
        self.half = (high - low) / 2.0
        longest = float(np.abs(self.half).max())
        if longest == 0.0:
            raise ValueError(f"gain_line = {list(ends)!r} has two equal ends: the line must have a length")
        # x's largest move per decision: the gain with the longest way moves by max_move (action units)
        self.max_move = max_move / longest * _RATE_MARGIN

    @staticmethod
    def _checked_end(index: int, end: Mapping[str, float], gain_map: GainMap) -> Dict[str, float]:
        _check_end_names(index, end, gain_map.tuned)
        bounds = gain_map.bounds()
        out = {}
        for name in gain_map.tuned:
            value = end[name]
            low, high = bounds[name]
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)
            if not ok or not low * (1 - 1e-9) <= value <= high * (1 + 1e-9):
                raise ValueError(f"gain_line[{index}][{name!r}] = {value!r} must lie in the action box "
                                 f"[{low:.6g}, {high:.6g}] around the controller's gains")
            out[name] = float(value)
        return out

    @property
    def size(self) -> int:
        return 1

    def actions(self, x: np.ndarray) -> np.ndarray:
        """The gain map's actions (..., n_tuned) of line coordinates x (..., 1), clipped to [-1, 1]."""
        return self.mid + np.clip(x, -1.0, 1.0) * self.half

    def gains(self, x: np.ndarray) -> np.ndarray:
        """The tuned gains at line coordinates x (..., 1); shape (..., n_tuned)."""
        return self.gain_map.gains(self.actions(x))

    def action(self, gains: np.ndarray) -> np.ndarray:
        """The line coordinate (..., 1) nearest these gains in action units (exact on the line)."""
        a = self.gain_map.action(np.asarray(gains, dtype=float))
        x = ((a - self.mid) @ self.half) / float(self.half @ self.half)
        return np.clip(np.asarray(x)[..., None], -1.0, 1.0)

    def snapped(self, target: np.ndarray) -> np.ndarray:
        """Targets clipped to [-1, 1] and, with levels, snapped to the nearest setting (ties stiffer)."""
        target = np.clip(target, -1.0, 1.0)
        if self.levels:
            span = self.levels - 1
            target = np.floor((target + 1.0) / 2.0 * span + 0.5) / span * 2.0 - 1.0
        return target

    def move(self, x: np.ndarray, target: np.ndarray, preset: np.ndarray, active: np.ndarray,
             deadband: float) -> None:
        """Move coordinates x (B,) in place toward ``target`` (B,), snapped to a setting when the
        line has levels: a preset row takes it at once; otherwise a move within ``deadband``
        holds, and a move is at most max_move."""
        target = self.snapped(target)
        step = target - x
        step = np.where(np.abs(step) <= deadband, 0.0, np.clip(step, -self.max_move, self.max_move))
        new = np.where(preset, target, x + step)
        x[:] = np.where(active, new, x)
