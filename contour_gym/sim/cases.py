"""The paper's named cases: the reference circle sets (36), (39) and the astroid.

The experiments (contour_gym.paper) and the environments' suites (contour_gym.envs.suites)
both draw on these, so they live below both.

R_pi = {omega_c = pi, feedrate 5 K pi mm/s, K = 1..8}, R_2pi = {omega_c = 2 pi,
feedrate 10 K pi mm/s, K = 1..4}; by (33) every circle has radius 5 K mm.
"""
import math
from typing import Dict, List, Tuple

#: set name -> [(K, omega_c in rad/s, radius in mm)]
REFERENCE_SETS: Dict[str, List[Tuple[int, float, float]]] = {
    "R_pi": [(K_, math.pi, 5.0 * K_) for K_ in range(1, 9)],
    "R_2pi": [(K_, 2.0 * math.pi, 5.0 * K_) for K_ in range(1, 5)],
}
ASTROID_A = 40.0  # mm
ASTROID_OMEGA = math.pi  # rad/s: one turn in 2 s (maximum feedrate 60 pi mm/s)
