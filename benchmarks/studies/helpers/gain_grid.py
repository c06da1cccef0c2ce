"""Gain grids around a setting, and the margin floor a setting must clear to be a candidate.

A setting is a dict of the five MF-ISMC gains (gamma, a, b, kappa, mu; the kernel's units: 1/s
for a, b, gamma dimensionless, kappa V s/mm, mu mm/s). ``rich_grid`` scales each gain of a
base setting by a factor from a set, separately and jointly (the full product). The margins
are those of contour_gym.sim.margins: the worst linearised axis loop (gain margin dB, phase
margin deg) of the setting on a plant.

Why a floor: the sliding mode's switching keeps a setting with negative linearised margins
bounded in a run (the bench's stiff settings run with command lines under 0.15 V), so the run
metrics alone let settings through that a control engineer would not accept; the floor drops
them before anything is chosen.
"""
import itertools
import math
from typing import Dict, Iterable, List, Sequence, Tuple

from contour_gym.sim.config import ControllerConfig, PlantConfig
from contour_gym.sim.margins import axis_margins, margin_summary

GAINS = ("gamma", "a", "b", "kappa", "mu")
#: the rich grid's factors on each gain of the base setting
RICH_FACTORS = (0.5, 1.0, 2.0, 3.0)
#: the default floor: 3 dB of gain margin (the loop gain may rise x1.41, more than the
#: families' k draw around the bench, x0.8-1.2, 1.6 dB, moves it) and 15 deg of phase margin
#: (a closed loop whose step overshoots about 60 %; the shipped tuned gains have 7.5 dB, 32 deg)
MIN_GAIN_MARGIN_DB = 3.0
MIN_PHASE_MARGIN_DEG = 15.0


def grid_name(factors: Dict[str, float]) -> str:
    """A grid point's name: the factors that are not 1, e.g. 'a x2 b x2' ('x1' for the base)."""
    moved = [f"{g} x{factors[g]:g}" for g in GAINS if factors[g] != 1.0]
    return " ".join(moved) if moved else "x1"


def rich_grid(base: Dict[str, float], factors: Sequence[float] = RICH_FACTORS,
              gains: Sequence[str] = GAINS) -> Dict[str, Dict[str, float]]:
    """Every product of ``factors`` over ``gains`` applied to ``base`` (the other gains as base's):
    len(factors) ** len(gains) settings, named by grid_name, the base itself included once."""
    if not factors or any(not (f > 0.0 and math.isfinite(f)) for f in factors):
        raise ValueError(f"factors = {factors!r} must be positive finite numbers, at least one")
    bad = [g for g in gains if g not in GAINS]
    if bad:
        raise ValueError(f"gains = {list(gains)!r}: each must be one of {GAINS}")
    out: Dict[str, Dict[str, float]] = {}
    for combo in itertools.product(sorted(set(float(f) for f in factors)), repeat=len(gains)):
        f = dict({g: 1.0 for g in GAINS}, **dict(zip(gains, combo)))
        out[grid_name(f)] = {g: float(base[g]) * f[g] for g in GAINS}
    return out


def setting_margins(table: Dict[str, Dict[str, float]], plant: PlantConfig) -> Dict[str, Dict[str, float]]:
    """Per setting, margin_summary of its axis loops on ``plant``: gain_margin_db, phase_margin_deg,
    crossover_hz of the worst loop (dB, deg, Hz)."""
    return {name: margin_summary(axis_margins(ControllerConfig(**s), plant)) for name, s in table.items()}


def check_floor(min_gain_margin_db: float, min_phase_margin_deg: float) -> None:
    """ValueError unless the floor is a gain margin in [-60, 60] dB and a phase margin in [-180, 90] deg
    (-inf for either: no floor on it)."""
    if not (min_gain_margin_db == -math.inf or -60.0 <= min_gain_margin_db <= 60.0):
        raise ValueError(f"min_gain_margin_db = {min_gain_margin_db!r} must be in [-60, 60] dB (or -inf: none)")
    if not (min_phase_margin_deg == -math.inf or -180.0 <= min_phase_margin_deg <= 90.0):
        raise ValueError(f"min_phase_margin_deg = {min_phase_margin_deg!r} must be in [-180, 90] deg (or -inf: none)")


def below_floor(margins: Dict[str, Dict[str, float]], min_gain_margin_db: float,
                min_phase_margin_deg: float) -> List[str]:
    """The settings whose worst-loop gain margin (dB) or phase margin (deg) is below the floor."""
    check_floor(min_gain_margin_db, min_phase_margin_deg)
    return [name for name, m in margins.items()
            if not (m["gain_margin_db"] >= min_gain_margin_db and m["phase_margin_deg"] >= min_phase_margin_deg)]


def floor_passes(margins: Dict[str, Dict[str, float]], floor: Tuple[float, float]) -> Iterable[str]:
    """The settings at or above a (gain margin dB, phase margin deg) floor, in order."""
    dropped = set(below_floor(margins, *floor))
    return [n for n in margins if n not in dropped]
