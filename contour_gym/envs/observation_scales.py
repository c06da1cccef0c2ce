"""MDP v2's observation scales: the calibration's result, read from the shipped JSON.

benchmarks/calibration/observation_scales.py measures each scaled entry's distribution on the
training draws (Randomized draws, the zero action and random actions) and writes
contour_gym/shipped/observation_scales.json; the task passes the scales to the observe_v2
kernel (kernels/observe_v2.py SC_*), so a new calibration changes them without touching code.
Units: mm, mm/s, s, V (each scale in its entry's unit).
"""
import json
import os
from typing import Dict

import numpy as np

from ..kernels.observe_v2 import SCALE_NAMES

SCALES_PATH = os.path.join(os.path.dirname(os.path.dirname(__file__)), "shipped", "observation_scales.json")


def scale_dict(path: str = SCALES_PATH) -> Dict[str, float]:
    """The scales by name (SCALE_NAMES), from the calibration's JSON."""
    with open(path) as f:
        scales = json.load(f)["scales"]
    missing = [n for n in SCALE_NAMES if n not in scales]
    if missing:
        raise ValueError(f"{path}: scales {missing} missing; rerun benchmarks/calibration/observation_scales.py")
    return {n: float(scales[n]) for n in SCALE_NAMES}


def observation_scales(path: str = SCALES_PATH) -> np.ndarray:
    """The scales as the kernel's array (SC_* order), float64."""
    d = scale_dict(path)
    return np.array([d[n] for n in SCALE_NAMES], dtype=np.float64)


__all__ = ["SCALES_PATH", "observation_scales", "scale_dict"]
