"""contour-gym: the Ghaffari-Ulsoy two-axis contouring stage as a Gymnasium environment.

``import contour_gym`` registers the environment ids (contour_gym/Contouring-v1, Circle-v1,
Astroid-v1, PaperSuite-v1, Randomized-v1).
"""
__version__ = "0.1.0"

from . import envs  # noqa: E402,F401  (registers the ids)
from .envs import ContouringEnv, ContouringVectorEnv  # noqa: E402
from .envs.policies import ReferencePolicy  # noqa: E402

__all__ = ["ContouringEnv", "ContouringVectorEnv", "ReferencePolicy", "envs"]
