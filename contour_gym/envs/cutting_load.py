"""Toolpath-v0's ``cutting_load``: the program drives the load, a cutting force while the tool is
engaged (sim/cutting.py's model, at each axis's drive input, against the feed) and none in the air.

Each pass's engaged stretches (the pieces with ``cutting``) map through its feed plan to time
windows (contours/engagement.py); the plant of the pass gets the load's level (V per axis,
from the model and the plant's true k and tau) and those windows (PlantConfig.cutting_level,
cutting_windows). A pass without cutting pieces runs with no load, and its info says so.
"""
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

from ..contours.engagement import engaged_share, toolpath_windows
from ..sim.config import PlantConfig
from ..sim.cutting import CuttingModel, cutting_model, pass_feed

CuttingSpec = Union[None, str, Mapping, CuttingModel]


def check_cutting_load(spec: CuttingSpec, plant: PlantConfig) -> Optional[CuttingModel]:
    """The model of a ``cutting_load`` argument (None: no load), validated, its level within the
    plant's rail (sim/cutting.CuttingModel.level raises otherwise)."""
    if spec is None:
        return None
    model = cutting_model(spec)
    model.level(plant)
    return model


def loaded_case(case: Tuple, plant: PlantConfig, model: CuttingModel) -> Tuple:
    """A (name, toolpath, feed profile) case with its plant changes (a fourth entry, as the
    evaluation suites' cases carry): the load's level and the pass's engagement windows."""
    name, path, feed = case[:3]
    try:
        windows = toolpath_windows(path, feed)
    except ValueError as exc:
        raise ValueError(f"cutting_load: {name}: {exc}") from None
    changes = model.plant_changes(plant, pass_feed(feed, windows))  # a fixed spindle: v_nom from the plan
    if changes.get("cutting_feed", 1.0) <= 0.0:  # no engaged sample: a constant level, which never acts
        changes = {"cutting_level": changes["cutting_level"]}
    return name, path, feed, dict(changes, cutting_windows=tuple(windows))


def loaded_cases(cases: List[Tuple], plant: PlantConfig, model: CuttingModel) -> List[Tuple]:
    return [loaded_case(c, plant, model) for c in cases]


def cutting_info(model: CuttingModel, plant: PlantConfig, duration: float) -> Dict[str, Any]:
    """What a reset reports of the load: the model, its level (V), the windows (s), the engaged share."""
    windows = plant.cutting_windows
    info = dict(model.describe(), level_v=list(plant.cutting_level), windows_s=[list(w) for w in windows],
                engaged_share=engaged_share(windows, duration))
    if plant.cutting_exponent > 0.0:  # a fixed spindle: the feed the level holds at
        info["nominal_feed_mm_s"] = plant.cutting_feed
    if not windows:
        info["note"] = "the pass has no cutting pieces: the tool never engages and the load is zero"
    return info
