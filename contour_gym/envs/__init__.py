"""Gymnasium environments for online gain tuning; importing this module registers the ids."""
from gymnasium.envs.registration import register, registry

from .action import ActionConfig
from .contouring_env import ContouringEnv
from .task import RewardConfig
from .vector_env import ContouringVectorEnv

#: the ids and their fixed keyword arguments. Every id's plant defaults to the calibrated bench
#: preset ("bench", config.bench_plant; pass plant="ideal", "lab" or a PlantConfig to change it),
#: except Randomized-v1, which draws a feasible contour, feed and plant around the bench preset
#: per reset (envs.suites.RandomizedDraw) and takes no plant; Randomized-v2 is the same with a fifth
#: of its draws a pass of the shipped training programs; Randomized-v3 is v2 with loads in 0.3 of
#: its draws (a load step, intermittent loads or a friction change). Toolpath-v0 runs a G-code program
#: (gcode=, a path or the text) on its planned feed, or a pass of the shipped training programs.
ENV_IDS = {
    "contour_gym/Contouring-v1": {},
    "contour_gym/Circle-v1": {"contour": "circle"},
    "contour_gym/Astroid-v1": {"contour": "astroid"},
    "contour_gym/PaperSuite-v1": {"suite": "paper"},
    "contour_gym/Randomized-v1": {"suite": "randomized"},
    "contour_gym/Randomized-v2": {"suite": "randomized", "toolpath_share": 0.2},
    "contour_gym/Randomized-v3": {"suite": "randomized", "toolpath_share": 0.2, "load_share": 0.3},
    "contour_gym/Toolpath-v0": {"suite": "toolpath"},
}


def register_envs() -> None:
    for env_id, kwargs in ENV_IDS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point="contour_gym.envs.contouring_env:ContouringEnv",
            vector_entry_point="contour_gym.envs.vector_env:ContouringVectorEnv",
            kwargs=dict(kwargs),
        )


register_envs()

__all__ = ["ActionConfig", "ContouringEnv", "ContouringVectorEnv", "RewardConfig", "ENV_IDS", "register_envs"]
