"""Gymnasium environments for online gain tuning; importing this module registers the ids."""
import warnings

from gymnasium.envs.registration import register, registry

from .action import ActionConfig
from .contouring_env import ContouringEnv
from .families import FAMILY_IDS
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
    # MDP v2 (envs/mdp.py; the card's Version History): the same tasks, a new version each
    "contour_gym/Contouring-v2": {"mdp": "v2"},
    "contour_gym/Circle-v2": {"contour": "circle", "mdp": "v2"},
    "contour_gym/Astroid-v2": {"contour": "astroid", "mdp": "v2"},
    "contour_gym/PaperSuite-v2": {"suite": "paper", "mdp": "v2"},
    "contour_gym/Randomized-v4": {"suite": "randomized", "mdp": "v2"},
    "contour_gym/Toolpath-v1": {"suite": "toolpath", "mdp": "v2"},
    # tasks with other draws get other names: Randomized-v2's draws (with programs) and -v3's (with
    # loads); the old ids stay, as the v1 versions' old names
    "contour_gym/RandomizedPrograms-v1": {"suite": "randomized", "toolpath_share": 0.2},
    "contour_gym/RandomizedPrograms-v2": {"suite": "randomized", "toolpath_share": 0.2, "mdp": "v2"},
    "contour_gym/RandomizedLoads-v1": {"suite": "randomized", "toolpath_share": 0.2, "load_share": 0.3},
    "contour_gym/RandomizedLoads-v2": {"suite": "randomized", "toolpath_share": 0.2, "load_share": 0.3, "mdp": "v2"},
}

#: the old ids of tasks that were renamed (their draws differ from Randomized-v1's): the id each is
#: the old name of. Gymnasium's registry would point them at Randomized's newest version, a task
#: with other draws; that warning is silenced (below) and the card names the new ids.
RENAMED_IDS = {"contour_gym/Randomized-v2": "contour_gym/RandomizedPrograms-v1",
               "contour_gym/Randomized-v3": "contour_gym/RandomizedLoads-v1"}

# Gymnasium warns that an id is out of date whenever its name has a higher version
# (gymnasium/envs/registration.py, _find_spec); for the renamed ids that version is another task
for _old in RENAMED_IDS:
    warnings.filterwarnings("ignore", message=f".*The environment {_old} is out of date", category=DeprecationWarning)


#: the scenario families with in-run change (envs/families.py, docs/protocol.md), frozen tasks on
#: MDP v2: their kwargs fixed, a run's end terminated, max_episode_steps above the longest draw
FAMILY_ENV_IDS = {env_id: {"kwargs": dict(spec["kwargs"], mdp="v2"), "max_episode_steps": spec["max_episode_steps"]}
                  for env_id, spec in FAMILY_IDS.items()}


def register_envs() -> None:
    specs = {env_id: {"kwargs": kwargs} for env_id, kwargs in ENV_IDS.items()}
    specs.update(FAMILY_ENV_IDS)
    for env_id, spec in specs.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point="contour_gym.envs.contouring_env:ContouringEnv",
            vector_entry_point="contour_gym.envs.vector_env:ContouringVectorEnv",
            kwargs=dict(spec["kwargs"]),
            max_episode_steps=spec.get("max_episode_steps"),
        )


register_envs()

__all__ = ["ActionConfig", "ContouringEnv", "ContouringVectorEnv", "RewardConfig", "ENV_IDS", "FAMILY_ENV_IDS",
           "RENAMED_IDS", "register_envs"]
