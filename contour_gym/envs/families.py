"""Scenario families with in-run change: machining, disturbances, the unknown plant.

Each family is a frozen, named draw: ``draw_record(rng)`` gives one case as plain data (a
JSON-able record: the contour or program pass, the feed, the plant's changes from the bench
preset, the load), and ``case_of_record(record)`` turns it into the evaluation suites' case
form (name, contour, feed, plant changes). Every record is screened for feasibility (the
peak feedforward the true plant needs, loads included, within 90 % of u_max: the screen of
envs/suites.py) and redrawn whole when it fails (at most MAX_REDRAWS times).

- machining (:class:`MachiningFamily`): a pass of the machining programs
  (contour_gym/shipped/toolpaths/machining/*.nc: a profile with tabs, a pocket of two
  rings with ramped entries, two slots; spindle on, ramps below Z0 from the air, air
  stretches inside a pass) at a feed override from OVERRIDES, on a plant drawn around the
  bench (suites.random_bench_plant), with the cutting load of sim/cutting.py while the
  tool is engaged: the material uniform over sim/cutting.MATERIALS, k_c1 uniform over that
  material's documented range, a_p U[0.5, 1.5] mm, a_e U[0.5, 1.5] mm, f_z
  U[0.005, 0.015] mm, the model's default 3 mm two-flute tool and 20 kg axes.
- disturbances (:class:`DisturbanceFamily`): a named curve of the Randomized draw
  (circles of R_pi and R_2pi, astroids and hypocycloids with 3 or 6 cusps, the same
  family probabilities and sizes) run for two passes, on a plant drawn around the bench,
  with one to three loads at random times (sim/loads.random_load): each of a load step,
  intermittent loads and a friction change present with probability 1/2, at least one.
  (Disturbances-v0: it leaves feed-override changes out; v1 adds them, below.)
- disturbances with override changes (:class:`DisturbanceOverrideFamily`, Disturbances-v1):
  v0's curves, plants and loads plus a fourth change kind, feed-override changes at random
  times: each of the four kinds present with probability 1/2, at least one (when none is, one
  of the four, uniformly), so the override changes with probability 1/2 + 1/64 before the
  screen. Present, it changes once or twice (equally likely), each change to a setting of
  OVERRIDE_KNOB other than the one in force (uniformly), the first starting U[the start
  ramp's end, the time the reference reaches RANDOM_LATEST_START of the passes], the second
  U[the first's end, the same share at the new speed]; the loads are then timed on the
  planned run (its duration and start ramp). The feed is the planned profile of
  contours/feed_override.py: from rest an S-curve to F (the curve's top speed at the drawn
  rate), each change a jerk-limited S-curve to F x setting within the planner's A and J.
- unknown plant (:class:`UnknownPlantFamily`): the Randomized curves (one pass) on a
  plant drawn widely: k x U[0.6, 1.5] and tau x U[0.8, 1.2] of the bench's per axis, then
  a payload: a mass factor r log-uniform on PAYLOAD_FACTOR (0.5: half the calibrated
  moving mass, 2.5: that mass and 1.5 times it on the table) on both axes. An axis
  tau x'' + x' = k u whose damping is the motor's back-EMF (and viscous friction) has
  tau = m / b and k = K_u / b: the payload multiplies tau by r and leaves k; the Coulomb
  friction levels grow with the weight on the ways, x r. The plant is not in the
  observation (the controller's nominal k and tau stay the bench's).

Units: mm, s, V.
"""
import math
from functools import lru_cache
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from .. import contours
from ..contours.feed_override import override_profile, latest_start
from ..sim.config import BENCH_EFFECTS, FeedConfig, PlantConfig, bench_plant
from ..sim.cutting import MATERIALS, cutting_model
from ..sim.feasibility import LIMIT_FRACTION, feasibility
from ..sim.loads import LOAD_KINDS, RANDOM_LATEST_START, random_load
from ..sim.cases import REFERENCE_SETS
from .suites import MAX_REDRAWS, SCREEN_MARGIN, Scenario, random_bench_plant

#: the machining programs (contour_gym/shipped/toolpaths/machining/NAME.nc)
MACHINING_PROGRAMS = ("profile_tabs", "pocket_ramps", "slot_passes")
#: the feed overrides a machining draw picks from (a discrete set: each plans once)
OVERRIDES = (0.8, 1.0, 1.2)
#: the cut a machining draw takes: a_p, a_e, f_z (mm) ranges
CUT_RANGES = {"a_p": (0.5, 1.5), "a_e": (0.5, 1.5), "f_z": (0.005, 0.015)}
#: the unknown plant's k factor range and payload mass factor range (log-uniform)
WIDE_K = (0.6, 1.5)
PAYLOAD_FACTOR = (0.5, 2.5)
#: the override knob's settings a Disturbances-v1 change picks from: a machine panel's rotary
#: switch in 10 % detents (a Fanuc-style dial runs 0-150 %, 0 % being a feed hold, a stop);
#: 50-150 % keeps a two-pass run within about twice its length at 100 % and is the range an
#: operator turns to while a part runs (slowing into a hard stretch, speeding up an air cut)
OVERRIDE_KNOB = tuple(round(0.1 * k, 1) for k in range(5, 16))
#: a Disturbances-v1 draw's override changes, when present: 1 to this many, equally likely
MAX_OVERRIDE_CHANGES = 2
#: the change kinds of Disturbances-v1: v0's loads and the override changes
DISTURBANCE_V1_KINDS = LOAD_KINDS + ("override",)
#: disturbance runs last this many passes of their curve (room for a change after the ramp)
DISTURBANCE_PASSES = 2.0
#: the plant fields a drawn plant changes (from the bench preset)
PLANT_FIELDS = ("k", "tau", "friction_pos", "friction_neg") + tuple(BENCH_EFFECTS)
LOAD_FIELDS = ("disturbance_level", "disturbance_time", "load_windows", "friction_change_factor",
               "friction_change_time")

Record = Dict[str, Any]
Case = Tuple[str, Any, Any, Dict[str, Any]]


def _plain(value: Any) -> Any:
    """A JSON-able copy: tuples to lists, numpy numbers to Python ones."""
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def _tupled(value: Any) -> Any:
    """JSON lists back to the tuples PlantConfig takes."""
    if isinstance(value, list):
        return tuple(_tupled(v) for v in value)
    return value


def plant_changes(plant: PlantConfig) -> Dict[str, Any]:
    """The drawn fields of a plant (PLANT_FIELDS), JSON-able."""
    return {name: _plain(getattr(plant, name)) for name in PLANT_FIELDS}


def plant_of(changes: Dict[str, Any]) -> PlantConfig:
    """The bench preset with a record's plant changes."""
    return bench_plant().replace(**{k: _tupled(v) for k, v in changes.items()})


def draw_curve(rng: np.random.Generator, passes: float) -> Record:
    """A curve of the Randomized draw (envs/suites.RandomizedDraw's families, sizes and rates)."""
    family = int(rng.choice(4, p=(0.5, 0.2, 0.15, 0.15)))
    if family == 0:
        circles = [(f"{s} K={k}", radius, omega) for s, members in REFERENCE_SETS.items()
                   for k, omega, radius in members]
        label, radius, omega = circles[int(rng.integers(len(circles)))]
        return {"name": f"circle {label}", "contour": "circle", "params": {"radius": float(radius)},
                "omega": float(omega), "revolutions": passes}
    size = float(rng.uniform(20.0, 40.0))
    omega = math.pi * float(rng.uniform(0.5, 1.0))
    if family == 1:
        return {"name": f"astroid a={size:.1f}", "contour": "astroid", "params": {"a": size}, "omega": omega,
                "revolutions": passes}
    n = 3 if family == 2 else 6
    return {"name": f"hypocycloid n={n} size={size:.1f}", "contour": "hypocycloid",
            "params": {"r": size / n, "n": n}, "omega": omega, "revolutions": passes}


@lru_cache(maxsize=None)
def machining_passes(override: float) -> Tuple[Tuple[str, int, Any, Any], ...]:
    """(program, pass index, toolpath, feed profile) of every pass of the machining programs."""
    from .toolpaths import PROGRAM_DIR, program_cases
    import os

    out = []
    for program in MACHINING_PROGRAMS:
        path = os.path.join(PROGRAM_DIR, "machining", f"{program}.nc")
        for i, (_, toolpath, feed) in enumerate(program_cases(path, program, feedrate_override=override)):
            out.append((program, i, toolpath, feed))
    return tuple(out)


def _curve_case(record: Record) -> Tuple[Any, Any]:
    """A curve record's contour and feed: a rate feed, or (Disturbances-v1's records, with
    "override_changes") the planned feed with its override changes."""
    contour = contours.make(record["contour"], **record["params"])
    if "override_changes" in record:
        changes = [tuple(c) for c in record["override_changes"]]
        return contour, override_profile(contour, record["omega"], record["revolutions"], changes)
    return contour, FeedConfig(omega=record["omega"], revolutions=record["revolutions"])


def case_of_record(record: Record) -> Case:
    """(name, contour, feed, plant changes from the bench) of a family record."""
    changes = {k: _tupled(v) for k, v in record["plant"].items()}
    changes.update({k: _tupled(v) for k, v in record.get("load", {}).items()})
    if "program" in record:
        from ..contours.engagement import toolpath_windows

        for program, index, toolpath, feed in machining_passes(record["override"]):
            if program == record["program"] and index == record["pass"]:
                break
        else:
            raise ValueError(f"record program {record['program']!r} pass {record['pass']!r} is not a machining pass")
        model = cutting_model(record["cut"])
        changes["cutting_level"] = model.level(plant_of(record["plant"]))
        changes["cutting_windows"] = tuple(toolpath_windows(toolpath, feed))
        return record["name"], toolpath, feed, changes
    contour, feed = _curve_case(record)
    return record["name"], contour, feed, changes


class Family:
    """A family's draw: records (plain data) screened for feasibility; call it for a Scenario."""

    name = ""

    def __init__(self, max_redraws: int = MAX_REDRAWS, limit_fraction: float = LIMIT_FRACTION) -> None:
        self.max_redraws = max_redraws
        self.limit_fraction = limit_fraction

    def draw_once(self, rng: np.random.Generator) -> Record:
        raise NotImplementedError

    def screened(self, record: Record) -> Tuple[Case, Dict[str, Any]]:
        name, contour, feed, changes = case_of_record(record)
        plant = bench_plant().replace(**changes)
        return (name, contour, feed, changes), feasibility(contour, feed, plant, self.limit_fraction * SCREEN_MARGIN,
                                                           stride=10)

    def draw_record(self, rng: np.random.Generator) -> Record:
        """One feasible record (redrawn whole when infeasible)."""
        for _ in range(self.max_redraws):
            record = self.draw_once(rng)
            if self.screened(record)[1]["feasible"]:
                return record
        raise RuntimeError(f"{self.name} draw: no feasible scenario in {self.max_redraws} tries")

    def __call__(self, rng: np.random.Generator) -> Scenario:
        record = self.draw_record(rng)
        (name, contour, feed, changes), feas = self.screened(record)
        return Scenario(name, contour, feed, bench_plant().replace(**changes), feas)


class MachiningFamily(Family):
    """Machining passes with a cutting load while engaged (module docstring)."""

    name = "machining"

    def draw_once(self, rng: np.random.Generator) -> Record:
        override = OVERRIDES[int(rng.integers(len(OVERRIDES)))]
        passes = machining_passes(override)
        program, index, _, _ = passes[int(rng.integers(len(passes)))]
        materials = tuple(MATERIALS)
        material = materials[int(rng.integers(len(materials)))]
        cut = {"material": material, "k_c1": float(rng.uniform(*MATERIALS[material][2]))}
        cut.update({k: float(rng.uniform(*r)) for k, r in CUT_RANGES.items()})
        plant = random_bench_plant(rng)
        record = {"name": f"{program} pass {index} x{override:g} {material}", "program": program, "pass": index,
                  "override": override, "cut": cut, "plant": plant_changes(plant)}
        try:
            cutting_model(cut).level(plant)
        except ValueError:  # the cut reaches the rail: infeasible, redrawn
            record["cut"] = dict(cut, a_p=CUT_RANGES["a_p"][0], a_e=CUT_RANGES["a_e"][0])
        return record


class DisturbanceFamily(Family):
    """Named curves with load steps, intermittent loads and friction changes (module docstring)."""

    name = "disturbances"

    def draw_once(self, rng: np.random.Generator) -> Record:
        record = draw_curve(rng, DISTURBANCE_PASSES)
        plant = random_bench_plant(rng)
        feed = FeedConfig(omega=record["omega"], revolutions=record["revolutions"])
        present = rng.random(len(LOAD_KINDS)) < 0.5
        if not present.any():
            present[int(rng.integers(len(LOAD_KINDS)))] = True
        load: Dict[str, Any] = {}
        for kind, on in zip(LOAD_KINDS, present):
            if on:
                load.update(random_load(rng, feed.duration, feed.ramp_time, kind))
        kinds = [k for k, on in zip(LOAD_KINDS, present) if on]
        return dict(record, name=f"{record['name']} + {' + '.join(kinds)}", plant=plant_changes(plant),
                    load=_plain(load))


def draw_override_changes(rng: np.random.Generator, contour: Any, omega: float, passes: float) -> List[List[float]]:
    """One or two override changes [time s, setting] of a run (module docstring): each after the
    previous change (or the start ramp) ends, starting before RANDOM_LATEST_START of the passes."""
    changes: List[List[float]] = []
    setting = 1.0
    for _ in range(int(rng.integers(1, MAX_OVERRIDE_CHANGES + 1))):
        plan = override_profile(contour, omega, passes, changes)
        free = plan.changes[-1][1] if plan.changes else plan.ramp_time
        start = float(rng.uniform(free, max(free, latest_start(plan, RANDOM_LATEST_START))))
        others = [r for r in OVERRIDE_KNOB if r != setting]
        setting = others[int(rng.integers(len(others)))]
        changes.append([start, setting])
    return changes


class DisturbanceOverrideFamily(Family):
    """Disturbances-v0's draw with feed-override changes as a fourth change kind (module docstring)."""

    name = "disturbances-v1"

    def draw_once(self, rng: np.random.Generator) -> Record:
        record = draw_curve(rng, DISTURBANCE_PASSES)
        plant = random_bench_plant(rng)
        kinds = DISTURBANCE_V1_KINDS
        present = rng.random(len(kinds)) < 0.5
        if not present.any():
            present[int(rng.integers(len(kinds)))] = True
        contour = contours.make(record["contour"], **record["params"])
        changes = draw_override_changes(rng, contour, record["omega"], record["revolutions"]) if present[-1] else []
        feed = override_profile(contour, record["omega"], record["revolutions"], changes)
        load: Dict[str, Any] = {}
        for kind, on in zip(LOAD_KINDS, present):
            if on:
                load.update(random_load(rng, feed.duration, feed.ramp_time, kind))
        names = [k for k, on in zip(LOAD_KINDS, present) if on]
        if changes:
            names.append("override " + " ".join(f"x{r:g}" for _, r in changes))
        return dict(record, name=f"{record['name']} + {' + '.join(names)}", plant=plant_changes(plant),
                    load=_plain(load), override_changes=_plain(changes))


class UnknownPlantFamily(Family):
    """Randomized curves on a widely drawn plant with a payload (module docstring)."""

    name = "unknown-plant"

    def draw_once(self, rng: np.random.Generator) -> Record:
        record = draw_curve(rng, 1.0)
        base = bench_plant()
        plant = random_bench_plant(rng)
        r = float(math.exp(rng.uniform(math.log(PAYLOAD_FACTOR[0]), math.log(PAYLOAD_FACTOR[1]))))
        k_factor = rng.uniform(*WIDE_K, 2)
        tau_factor = rng.uniform(0.8, 1.2, 2) * r
        plant = plant.replace(k=tuple(float(x) for x in np.asarray(base.k) * k_factor),
                              tau=tuple(float(x) for x in np.asarray(base.tau) * tau_factor),
                              friction_pos=tuple(float(x) * r for x in plant.friction_pos),
                              friction_neg=tuple(float(x) * r for x in plant.friction_neg))
        return dict(record, name=f"{record['name']} payload x{r:.2f}", payload_factor=r, plant=plant_changes(plant))


FAMILIES: Dict[str, Callable[[], Family]] = {"machining": MachiningFamily, "disturbances": DisturbanceFamily,
                                             "unknown-plant": UnknownPlantFamily,
                                             "disturbances-v1": DisturbanceOverrideFamily}


def family_draw(name: str) -> Family:
    """The training draw of a family by name."""
    if name not in FAMILIES:
        raise ValueError(f"family {name!r} is not one of {', '.join(FAMILIES)}")
    return FAMILIES[name]()


def draw_records(name: str, seed: int, n: int, family: Optional[Family] = None) -> List[Record]:
    """n records of a family, drawn in order from numpy's default_rng(seed)."""
    family = family or family_draw(name)
    rng = np.random.default_rng(seed)
    return [_plain(family.draw_record(rng)) for _ in range(n)]


#: the decision period (s) of the registered family ids (the env's default)
FAMILY_DECISION_PERIOD = 0.01


def longest_run_s(name: str) -> float:
    """The longest run (s) a family's draw can produce: the slowest machining pass, or the slowest
    curve (0.5 pi rad/s, or a circle's slowest reference rate) over its passes plus the ramp."""
    if name == "machining":
        return max(feed.duration for o in OVERRIDES for *_, feed in machining_passes(o))
    if name == "disturbances-v1":
        return max(_slowest_override_run(c, omega) for c, omega in _override_extremes())
    passes = DISTURBANCE_PASSES if name == "disturbances" else 1.0
    slowest = min([0.5 * math.pi] + [omega for members in REFERENCE_SETS.values() for _, omega, _ in members])
    return FeedConfig(omega=slowest, revolutions=passes).duration


def _override_extremes() -> List[Tuple[Any, float]]:
    """The curves of draw_curve among which the longest override run is: every circle at its
    rate, and the astroid and hypocycloids at the slowest rate at both ends of their size range
    (the run at a fixed rate is the passes at half speed less half the change's duration, so it
    is monotone in the size)."""
    out = [(contours.make("circle", radius=float(radius)), float(omega))
           for members in REFERENCE_SETS.values() for _, omega, radius in members]
    omega = 0.5 * math.pi
    for size in (20.0, 40.0):
        out.append((contours.make("astroid", a=size), omega))
        out += [(contours.make("hypocycloid", r=size / n, n=n), omega) for n in (3, 6)]
    return out


def _slowest_override_run(contour: Any, omega: float) -> float:
    """The longest Disturbances-v1 run (s) of a curve: the knob turned to its lowest setting the
    moment the start ramp ends (a change runs faster than its lower speed, a later one is shorter)."""
    ramp = override_profile(contour, omega, DISTURBANCE_PASSES).ramp_time
    return override_profile(contour, omega, DISTURBANCE_PASSES, [(ramp, min(OVERRIDE_KNOB))]).duration


def family_ids() -> Dict[str, Dict[str, Any]]:
    """The registered ids of the families: fixed kwargs and max_episode_steps (the longest run's
    decisions and one spare), for envs/__init__.py to register."""
    ids = {"contour_gym/Machining-v0": "machining", "contour_gym/Disturbances-v0": "disturbances",
           "contour_gym/UnknownPlant-v0": "unknown-plant", "contour_gym/Disturbances-v1": "disturbances-v1"}
    return {env_id: {"kwargs": {"suite": name, "decision_period": FAMILY_DECISION_PERIOD},
                     "max_episode_steps": int(math.ceil(longest_run_s(name) / FAMILY_DECISION_PERIOD)) + 1}
            for env_id, name in ids.items()}


FAMILY_IDS = {
    "contour_gym/Machining-v0": {"kwargs": {"suite": "machining", "decision_period": FAMILY_DECISION_PERIOD},
                                 "max_episode_steps": 676},
    "contour_gym/Disturbances-v0": {"kwargs": {"suite": "disturbances", "decision_period": FAMILY_DECISION_PERIOD},
                                    "max_episode_steps": 814},
    "contour_gym/UnknownPlant-v0": {"kwargs": {"suite": "unknown-plant", "decision_period": FAMILY_DECISION_PERIOD},
                                    "max_episode_steps": 414},
    "contour_gym/Disturbances-v1": {"kwargs": {"suite": "disturbances-v1", "decision_period": FAMILY_DECISION_PERIOD},
                                    "max_episode_steps": 1599},
}
"""The ids the lead registers (gymnasium.register(id, entry_point, kwargs=..., max_episode_steps=...)); typed
out so importing envs/__init__ plans no program; tests/test_families.py checks it equals family_ids()."""
