"""Deprecated path: this module moved to `contour_gym.sim.batch` (kept for one release; docs/architecture.md lists what moved)."""
import warnings

from .sim.batch import *  # noqa: F401,F403

warnings.warn("contour_gym.simulate moved to contour_gym.sim.batch; the old path goes in the next release",
              DeprecationWarning, stacklevel=2)
