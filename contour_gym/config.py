"""Deprecated path: this module moved to `contour_gym.sim.config` (kept for one release; docs/architecture.md lists what moved)."""
import warnings

from .sim.config import *  # noqa: F401,F403

warnings.warn("contour_gym.config moved to contour_gym.sim.config; the old path goes in the next release",
              DeprecationWarning, stacklevel=2)
