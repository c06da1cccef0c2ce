"""Loads within a run: a load step, intermittent loads (on/off windows) and a friction change.

Each is a field of config.PlantConfig (its default is no load, today's plant bit for bit),
packed into the plant row (kernels/layout.py P_DIST_*, P_LOAD_*, P_FRIC_CHANGE_*) and applied
by kernels/loop.py at the drive input of the axis model

    dp/dt = v,    dv/dt = -v / tau + (k / tau) (u + d - f(v))

as d (V, the external load) and as a factor on the friction levels f. A load is sampled at
each sample's start and held over the sample, like the command: a window that opens inside
a sample acts from the next one. LOAD_EFFECTS gives each load's physical reason and the
range a motion-control engineer would call plausible for this stage (the paper's small
two-axis table: k = 28-42 mm/(V s), friction about 0.85 V, a 10 V rail); :func:`random_load`
draws one for the randomized suite (envs/suites.py). Units: s, V, and a factor (-).
"""
import math
from typing import Any, Dict, Tuple

import numpy as np

from ..kernels.layout import MAX_LOAD_WINDOWS
from ..validation import check_range, check_time_windows

Window = Tuple[float, float, float, float]

#: for each load field: its physical reason and its plausible range (V at the drive input, or
#: a factor on the friction levels)
LOAD_EFFECTS: Dict[str, Tuple[str, Tuple[float, float]]] = {
    "disturbance_level": ("a load step at disturbance_time: a steady cutting force as the tool enters a long cut, "
                          "a cable-chain or gravity offset; a few V of the 10 V rail on a stage this small "
                          "(1 V holds 28-42 mm/s of the axes' no-load speed)", (-3.0, 3.0)),
    "load_windows": ("intermittent loads, (t_on, t_off, level_x, level_y): the tool entering and leaving the cut "
                     "(an interrupted cut, slots, a pocket's walls), a level per axis while the window is on",
                     (-3.0, 3.0)),
    "friction_change_factor": ("both friction levels (and the break-away above them) times this factor from "
                               "friction_change_time on: wear, lubrication, temperature (a cold or a warmed-up way)",
                               (0.5, 2.0)),
}

#: what random_load draws: a level's magnitude (V), windows per draw, a window's share of its
#: slot of the run, the friction factor's range, the share of the run before a load may start
RANDOM_LEVEL_V = (0.2, 2.0)
RANDOM_WINDOWS = (2, 6)
RANDOM_WINDOW_SHARE = (0.3, 0.9)
RANDOM_FRICTION_FACTOR = (0.5, 2.0)
RANDOM_LATEST_START = 0.8  # a step or a friction change starts before this share of the run
LOAD_KINDS = ("step", "intermittent", "friction")


def check_load_windows(value: Any) -> Tuple[Window, ...]:
    """``load_windows`` as a tuple of (t_on s, t_off s, level_x V, level_y V), at most
    MAX_LOAD_WINDOWS of them, 0 <= t_on < t_off <= 1e6 s, |level| <= 100 V; a ValueError
    names the window, the value and the allowed range otherwise."""
    return check_time_windows("load_windows", value, MAX_LOAD_WINDOWS,
                              (("level_x V", -100.0, 100.0), ("level_y V", -100.0, 100.0)))


def load_at(plant: Any, t: np.ndarray) -> np.ndarray:
    """The external load d (V, shape (n, 2)) of a PlantConfig at the times t (s): the step
    (on for t >= disturbance_time) plus every window on at t (t_on <= t < t_off)."""
    t = np.asarray(t, dtype=np.float64).ravel()
    d = np.zeros((len(t), 2))
    for ax in range(2):
        if plant.disturbance_level[ax] != 0.0:
            d[:, ax] += np.where(t >= plant.disturbance_time[ax], plant.disturbance_level[ax], 0.0)
        for t_on, t_off, *levels in plant.load_windows:
            d[:, ax] += np.where((t >= t_on) & (t < t_off), levels[ax], 0.0)
    return d


def friction_factor_at(plant: Any, t: np.ndarray) -> np.ndarray:
    """The factor (-, shape (n, 2)) on a PlantConfig's friction levels at the times t (s)."""
    t = np.asarray(t, dtype=np.float64).ravel()
    f = np.ones((len(t), 2))
    for ax in range(2):
        if plant.friction_change_factor[ax] != 1.0:
            f[:, ax] = np.where(t >= plant.friction_change_time[ax], plant.friction_change_factor[ax], 1.0)
    return f


def _signed_level(rng: np.random.Generator) -> float:
    return float(rng.choice((-1.0, 1.0)) * rng.uniform(*RANDOM_LEVEL_V))


def random_load(rng: np.random.Generator, duration: float, ramp_time: float, kind: str = "") -> Dict[str, Any]:
    """PlantConfig changes for one load over a run of ``duration`` s whose start ramp lasts
    ``ramp_time`` s, drawn from rng; ``kind`` "" draws one of LOAD_KINDS uniformly.

    - step: per axis a level of magnitude U[0.2, 2] V and random sign, on at a time
      U[ramp, 0.8 duration] (one time for both axes: one tool enters one cut);
    - intermittent: 2-6 windows, the run split into that many equal slots, each window
      U[0.3, 0.9] of its slot long at a uniform place inside it, its levels per axis as a
      step's (the cut's force changes direction with the path);
    - friction: per axis a factor log-uniform on [0.5, 2], from a time U[ramp, 0.8 duration].
    """
    duration = check_range("duration", duration, 0.0, 1e6, low_open=True)
    ramp_time = check_range("ramp_time", ramp_time, 0.0, duration)
    if kind == "":
        kind = LOAD_KINDS[int(rng.integers(len(LOAD_KINDS)))]
    if kind not in LOAD_KINDS:
        raise ValueError(f"kind = {kind!r} is not one of {', '.join(repr(k) for k in LOAD_KINDS)}")
    latest = max(ramp_time, RANDOM_LATEST_START * duration)
    if kind == "step":
        t_on = float(rng.uniform(ramp_time, latest))
        return {"disturbance_level": (_signed_level(rng), _signed_level(rng)), "disturbance_time": (t_on, t_on)}
    if kind == "friction":
        t_on = float(rng.uniform(ramp_time, latest))
        lo, hi = (math.log(x) for x in RANDOM_FRICTION_FACTOR)
        return {"friction_change_factor": tuple(float(math.exp(rng.uniform(lo, hi))) for _ in range(2)),
                "friction_change_time": (t_on, t_on)}
    n = int(rng.integers(RANDOM_WINDOWS[0], RANDOM_WINDOWS[1] + 1))
    slot = duration / n
    windows = []
    for i in range(n):
        length = slot * float(rng.uniform(*RANDOM_WINDOW_SHARE))
        t_on = i * slot + float(rng.uniform(0.0, slot - length))
        windows.append((t_on, t_on + length, _signed_level(rng), _signed_level(rng)))
    return {"load_windows": tuple(windows)}
