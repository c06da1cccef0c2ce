"""What an episode runs on: a contour, its feed and a plant, drawn per reset.

Draws are callables ``draw(rng) -> Scenario`` with ``rng`` a numpy Generator, so each
reset is reproducible from the env's SeedSequence. Every scenario carries its
feasibility (contour_gym.sim.feasibility: the peak feedforward voltage the true plant needs,
and whether it stays within 90 % of u_max on both axes).

Training and held-out contours (the held-out suite is for evaluation only; no training
draw produces its contours or feedrates):
- PaperSuite: the 8 circles of R_pi, the 4 of R_2pi (radius 5 K mm) and the astroid
  (A = 40 mm, pi rad/s), uniformly.
- Randomized: circles of R_pi and R_2pi (the paper's feedrates 5 K pi and 10 K pi mm/s
  only), astroids (A in [20, 40] mm) and hypocycloids with 3 or 6 cusps (outer radius in
  [20, 40] mm), parameter rates in [0.5, 1] pi rad/s for the cusped curves (family
  probabilities 0.5, 0.2, 0.15, 0.15). The plant (``random_bench_plant``) is centred on
  the calibrated bench preset (config.bench_plant): k and tau each x[0.8, 1.2] of the
  bench's per axis, each friction level x[0.7, 1.3], and each effect of
  config.BENCH_EFFECTS uniform within its documented range intersected with [0.5, 1.5]
  times the bench value, per axis for the per-axis effects (cee_delay_samples, an
  integer: the bench value +-1 clipped to its range; a zero bench value of a real field:
  [0, half the range's top]); the other fields (delay, velocity filter, encoder, u_max) are the
  bench's. A scenario whose peak feedforward exceeds 90 % of u_max is redrawn whole (at
  most MAX_REDRAWS times, then RuntimeError), so every draw is feasible.
- Randomized with a toolpath share (Randomized-v2: 0.2): that share of the draws is a pass
  of the shipped training G-code programs (envs.toolpaths) on its planned feed, on a plant
  drawn as above; the rest are Randomized-v1's draws.
- Randomized with a load share (Randomized-v3: 0.3, with v2's toolpath share): that share
  of the draws (of either kind) carries one load within the run (sim/loads.random_load), a
  third each: a load step (U[0.2, 2] V per axis, random sign, on at U[ramp, 0.8 x the run]),
  intermittent loads (2-6 on/off windows, one per equal slot of the run, U[0.3, 0.9] of its
  slot long, levels as a step's) or a friction change (x log-uniform [0.5, 2] per axis from
  U[ramp, 0.8 x the run]). The feasibility screen counts the load (the drive must cancel
  it), so a draw whose load takes the feedforward past 90 % of u_max is redrawn whole.
  With a share of 0 no random number is taken for it: the draws are v1's (or v2's).
- robustness_cases (`evaluate --suite robustness`): each test-suite case, its passes made
  whole and raised until it runs at least ROBUSTNESS_AFTER_S past the load time, three
  times: unloaded, with a 1 V load step on both axes at 1 s, and with friction x1.5 on both
  axes from 1 s.
- validation_cases (model choice: the training's evaluation callback, the best-model pick):
  a lemniscate a = 20 mm, a hypocycloid with 4 cusps, another closed spline, circles of
  radius 5 K + 1.25 mm at pi and at 1.5 pi rad/s. No training draw and no test case
  has these contours or feedrates.
- heldout_cases, the test suite (reported, never used to choose anything): a lemniscate
  a = 30 mm, a hypocycloid with 5 cusps, a closed spline through points, and circles at
  feedrates between the paper's (radius 5 K + 2.5 mm).
"""
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from .. import contours
from ..sim.config import BENCH_EFFECTS, FeedConfig, PlantConfig, bench_plant
from ..sim.loads import random_load
from ..sim.feasibility import LIMIT_FRACTION, feasibility
from ..sim.cases import ASTROID_A, ASTROID_OMEGA, REFERENCE_SETS

#: the 1 kHz screen's limit, as a share of the 10 kHz limit (the screen's peak errs by < 0.1 %)
SCREEN_MARGIN = 0.999

#: a Randomized draw tries at most this many scenarios for a feasible one
MAX_REDRAWS = 100


@dataclass(frozen=True)
class Scenario:
    """A contour, its feed and the plant; ``feasibility`` is contour_gym.sim.feasibility's dict
    for them (None until computed: :func:`with_feasibility` fills it)."""

    name: str
    contour: Any
    feed: FeedConfig
    plant: PlantConfig
    feasibility: Optional[Dict[str, Any]] = field(default=None, compare=False)


def with_feasibility(scenario: Scenario) -> Scenario:
    """The scenario with its feasibility filled (itself if it already has it)."""
    if scenario.feasibility is not None:
        return scenario
    return dataclasses.replace(scenario, feasibility=feasibility(scenario.contour, scenario.feed, scenario.plant))


Draw = Callable[[np.random.Generator], Scenario]


class FixedDraw:
    """Always the same scenario (its feasibility computed once, on the first draw)."""

    def __init__(self, name: str, contour, feed: FeedConfig, plant: PlantConfig) -> None:
        self.scenario = Scenario(name, contour, feed, plant)

    def __call__(self, rng: np.random.Generator) -> Scenario:
        self.scenario = with_feasibility(self.scenario)
        return self.scenario


def paper_cases(revolutions: float = 1.0) -> List[Tuple[str, Any, FeedConfig]]:
    """(name, contour, feed) of R_pi, R_2pi and the astroid."""
    cases = []
    for set_name, members in REFERENCE_SETS.items():
        for k, omega, radius in members:
            cases.append((f"{set_name} K={k}", contours.make("circle", radius=radius),
                          FeedConfig(omega=omega, revolutions=revolutions)))
    cases.append(("astroid", contours.make("astroid", a=ASTROID_A),
                  FeedConfig(omega=ASTROID_OMEGA, revolutions=revolutions)))
    return cases


class CaseDraw:
    """One of a list of (name, contour, feed) cases, uniformly, on a fixed plant (changed by a
    case's fourth entry, if any: a dict of PlantConfig changes, e.g. its cutting load's windows)."""

    def __init__(self, cases: List[Tuple[str, Any, Any]], plant: PlantConfig) -> None:
        self.cases = list(cases)
        self.plant = plant
        self._scenarios: Dict[int, Scenario] = {}  # each case's scenario, feasibility computed once

    def __call__(self, rng: np.random.Generator) -> Scenario:
        i = int(rng.integers(len(self.cases)))
        if i not in self._scenarios:
            name, contour, feed, *changes = self.cases[i]
            plant = self.plant.replace(**changes[0]) if changes and changes[0] else self.plant
            self._scenarios[i] = with_feasibility(Scenario(name, contour, feed, plant))
        return self._scenarios[i]


class PaperSuiteDraw(CaseDraw):
    """One of R_pi, R_2pi or the astroid, uniformly, on a fixed plant."""

    def __init__(self, plant: PlantConfig, revolutions: float = 1.0) -> None:
        super().__init__(paper_cases(revolutions), plant)


def _pair(x) -> Tuple[float, float]:
    return (float(x[0]), float(x[1]))


def _effect_bounds(value: float, allowed: Tuple[float, float]) -> Tuple[float, float]:
    """The draw's range of a real effect: its documented range intersected with
    [0.5, 1.5] x the bench value; a zero bench value: [0, half the range's top], no
    lower than the range's bottom (a range that starts above 0 keeps its bottom)."""
    lo, hi = float(allowed[0]), float(allowed[1])
    if value == 0.0:
        return max(lo, 0.0), 0.5 * hi
    a, b = sorted((0.5 * value, 1.5 * value))
    return max(lo, a), min(hi, b)


def _draw_effect(rng: np.random.Generator, value, allowed):
    """One draw of a BENCH_EFFECTS field: a number, or a pair drawn per axis."""
    def one(v):
        if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
            # +-1 even from zero: a delay a sample or two longer than the bench's makes the paper's
            # gains sing (docs/bench.md), so the draws stay on the bench's side of that cliff
            lo, hi = int(allowed[0]), int(allowed[1])
            return int(rng.integers(max(lo, v - 1), min(hi, v + 1) + 1))
        lo, hi = _effect_bounds(float(v), allowed)
        return float(rng.uniform(lo, hi))

    if isinstance(value, (tuple, list)):
        return tuple(one(v) for v in value)
    return one(value)


def random_bench_plant(rng: np.random.Generator, centre: Optional[PlantConfig] = None) -> PlantConfig:
    """A plant drawn around the calibrated bench preset (module docstring), reproducibly from rng.

    Per axis: k and tau x U[0.8, 1.2] of the bench's, friction_pos and friction_neg
    x U[0.7, 1.3]; then each field of config.BENCH_EFFECTS in its order: uniform over its
    documented range intersected with [0.5, 1.5] x the bench value (per axis for a pair;
    an integer: the bench value +-1, clipped to the range; a zero bench value of a real
    field: [0, half the range's top], no lower than the range's bottom). Everything else is the bench's. ``centre`` replaces the bench
    preset as the centre (a test hook; default config.bench_plant())."""
    base = bench_plant() if centre is None else centre
    changes: Dict[str, Any] = {
        "k": _pair(np.asarray(base.k) * rng.uniform(0.8, 1.2, 2)),
        "tau": _pair(np.asarray(base.tau) * rng.uniform(0.8, 1.2, 2)),
        "friction_pos": _pair(np.asarray(base.friction_pos) * rng.uniform(0.7, 1.3, 2)),
        "friction_neg": _pair(np.asarray(base.friction_neg) * rng.uniform(0.7, 1.3, 2)),
    }
    for name, (_, allowed) in BENCH_EFFECTS.items():
        changes[name] = _draw_effect(rng, getattr(base, name), allowed)
    return base.replace(**changes)


class RandomizedDraw:
    """A contour family, size and feedrate, and a bench-like plant, per draw; an infeasible
    draw is redrawn (see the module docstring).

    ``plant``: None (default) draws each plant with :func:`random_bench_plant`; a
    PlantConfig keeps that plant for every draw (the contours and feeds are still drawn
    and screened against it)."""

    FAMILY_P = (0.5, 0.2, 0.15, 0.15)  # circle, astroid, hypocycloid 3, hypocycloid 6

    def __init__(self, revolutions: float = 1.0, plant: Optional[PlantConfig] = None,
                 max_redraws: int = MAX_REDRAWS, limit_fraction: float = LIMIT_FRACTION,
                 toolpath_share: float = 0.0, load_share: float = 0.0) -> None:
        from ..validation import check_range

        self.toolpath_share = check_range("toolpath_share", toolpath_share, 0.0, 1.0)
        self.load_share = check_range("load_share", load_share, 0.0, 1.0)
        if plant is not None and not isinstance(plant, PlantConfig):
            raise ValueError(f"plant = {plant!r} must be None (drawn per scenario) or a PlantConfig")
        if isinstance(max_redraws, bool) or not isinstance(max_redraws, int) or max_redraws < 1:
            raise ValueError(f"max_redraws = {max_redraws!r} must be an integer >= 1")
        self.revolutions = revolutions
        self.plant = plant
        self.max_redraws = max_redraws
        self.limit_fraction = limit_fraction
        self.circles = [(f"{s} K={k}", radius, omega) for s, members in REFERENCE_SETS.items()
                        for k, omega, radius in members]

    def draw_once(self, rng: np.random.Generator) -> Scenario:
        """One draw, feasible or not (its feasibility filled). With a toolpath share, that
        share of draws is a pass of the shipped training programs on its planned feed (no
        random number is taken for it when the share is 0, so those draws are v1's)."""
        if self.toolpath_share > 0.0 and rng.random() < self.toolpath_share:
            from .toolpaths import training_toolpath_cases

            cases = training_toolpath_cases()
            name, contour, feed = cases[int(rng.integers(len(cases)))]
            plant = random_bench_plant(rng) if self.plant is None else self.plant
            name, plant = self._with_load(rng, f"toolpath {name}", feed, plant)
            return Scenario(name, contour, feed, plant,
                            feasibility(contour, feed, plant, self.limit_fraction * SCREEN_MARGIN, stride=10))
        family = rng.choice(4, p=self.FAMILY_P)
        if family == 0:
            name, radius, omega = self.circles[int(rng.integers(len(self.circles)))]
            contour = contours.make("circle", radius=radius)
            name = f"circle {name}"
        else:
            size = float(rng.uniform(20.0, 40.0))
            omega = math.pi * float(rng.uniform(0.5, 1.0))
            if family == 1:
                contour = contours.make("astroid", a=size)
                name = f"astroid a={size:.1f}"
            else:
                n = 3 if family == 2 else 6
                contour = contours.make("hypocycloid", r=size / n, n=n)
                name = f"hypocycloid n={n} size={size:.1f}"
        feed = FeedConfig(omega=omega, revolutions=self.revolutions)
        plant = random_bench_plant(rng) if self.plant is None else self.plant
        name, plant = self._with_load(rng, name, feed, plant)
        # screened on a 1 kHz grid (stride 10): a tenth of the cost per reset; the grid's peak is
        # within 0.1 % below the 10 kHz one, so the screen's limit is that much tighter
        return Scenario(name, contour, feed, plant,
                        feasibility(contour, feed, plant, self.limit_fraction * SCREEN_MARGIN, stride=10))

    def _with_load(self, rng: np.random.Generator, name: str, feed: Any, plant: PlantConfig) -> Tuple[str, PlantConfig]:
        """The draw's name and plant, with a load (sim/loads.random_load) for the load share of
        draws; no random number is taken when the share is 0."""
        if self.load_share <= 0.0 or rng.random() >= self.load_share:
            return name, plant
        changes = random_load(rng, feed.duration, feed.ramp_time)
        kind = ("load step" if "disturbance_level" in changes else
                "friction change" if "friction_change_factor" in changes else "intermittent load")
        return f"{name} + {kind}", plant.replace(**changes)

    def __call__(self, rng: np.random.Generator) -> Scenario:
        worst = None
        for _ in range(self.max_redraws):
            scenario = self.draw_once(rng)
            if scenario.feasibility["feasible"]:
                return scenario
            if worst is None or scenario.feasibility["peak_fraction"] > worst.feasibility["peak_fraction"]:
                worst = scenario
        raise RuntimeError(
            f"Randomized draw: no feasible scenario in {self.max_redraws} tries (peak feedforward within "
            f"{self.limit_fraction:g} of u_max on both axes); the worst was {worst.name!r} at "
            f"{worst.feasibility['peak_fraction']:.3g} of u_max = {worst.plant.u_max:g} V")


def validation_cases() -> List[Tuple[str, Any, FeedConfig]]:
    """(name, contour, feed) of the validation suite: disjoint from the training draws and
    from the test suite (heldout_cases)."""
    cases = [
        ("lemniscate a=20", contours.make("lemniscate", a=20.0), FeedConfig(omega=0.75 * math.pi)),
        ("hypocycloid n=4 r=6", contours.make("hypocycloid", r=6.0, n=4), FeedConfig(omega=0.75 * math.pi)),
        ("spline", contours.make("spline", points=[[0, 0], [30, 5], [35, 25], [10, 35], [-10, 20]]),
         FeedConfig(omega=math.pi)),
    ]
    return cases + _circles((2, 4, 6), 1.25, 1.0) + _circles((1, 3), 1.25, 1.5)


def _circles(ks, offset: float, rate: float) -> List[Tuple[str, Any, FeedConfig]]:
    """Circles of radius 5 K + offset mm at ``rate`` pi rad/s, one per K in ks."""
    label = "pi" if rate == 1.0 else f"{rate:g}pi"
    return [(f"circle r={5.0 * k + offset:g} {label}", contours.make("circle", radius=5.0 * k + offset),
             FeedConfig(omega=rate * math.pi)) for k in ks]


def heldout_cases() -> List[Tuple[str, Any, FeedConfig]]:
    """(name, contour, feed) of the held-out suite: nothing a training draw produces."""
    cases = [
        ("lemniscate a=30", contours.make("lemniscate", a=30.0), FeedConfig(omega=math.pi)),
        ("hypocycloid n=5 r=7", contours.make("hypocycloid", r=7.0, n=5), FeedConfig(omega=0.75 * math.pi)),
        ("spline", contours.make("spline", points=[[0, 0], [25, -5], [40, 15], [20, 30], [-5, 25], [-15, 10]]),
         FeedConfig(omega=math.pi)),
    ]
    return cases + _circles((1, 3, 5, 7), 2.5, 1.0) + _circles((1, 3), 2.5, 2.0)


#: the robustness suite: the load time (s), the run it needs after it (s), the loads
ROBUSTNESS_LOAD_TIME = 1.0
ROBUSTNESS_AFTER_S = 1.0
ROBUSTNESS_STEP_V = 1.0
ROBUSTNESS_FRICTION_FACTOR = 1.5
ROBUSTNESS_VARIANTS = {
    "unloaded": {},
    f"load {ROBUSTNESS_STEP_V:g} V at {ROBUSTNESS_LOAD_TIME:g} s": {
        "disturbance_level": (ROBUSTNESS_STEP_V, ROBUSTNESS_STEP_V),
        "disturbance_time": (ROBUSTNESS_LOAD_TIME, ROBUSTNESS_LOAD_TIME)},
    f"friction x{ROBUSTNESS_FRICTION_FACTOR:g} from {ROBUSTNESS_LOAD_TIME:g} s": {
        "friction_change_factor": (ROBUSTNESS_FRICTION_FACTOR, ROBUSTNESS_FRICTION_FACTOR),
        "friction_change_time": (ROBUSTNESS_LOAD_TIME, ROBUSTNESS_LOAD_TIME)},
}


def robustness_feed(feed: FeedConfig, closed: bool = True) -> FeedConfig:
    """The feed of a test case in the robustness suite: whole passes, as few as run at least
    ROBUSTNESS_AFTER_S past ROBUSTNESS_LOAD_TIME (a closed contour; an open one keeps its feed)."""
    if not closed:
        return feed
    passes = max(1, math.ceil(feed.revolutions))
    while dataclasses.replace(feed, revolutions=passes).duration < ROBUSTNESS_LOAD_TIME + ROBUSTNESS_AFTER_S:
        passes += 1
    return dataclasses.replace(feed, revolutions=float(passes))


def robustness_cases() -> List[Tuple[str, Any, FeedConfig, Dict[str, Any]]]:
    """(name, contour, feed, plant changes) of the robustness suite: every test-suite case
    (heldout_cases) on robustness_feed, once per ROBUSTNESS_VARIANTS entry, named
    "CASE | VARIANT"; the plant changes apply on top of the plant the suite runs on."""
    cases = []
    for name, contour, feed in heldout_cases():
        longer = robustness_feed(feed, contour.closed)
        for variant, changes in ROBUSTNESS_VARIANTS.items():
            cases.append((f"{name} | {variant}", contour, longer, dict(changes)))
    return cases
