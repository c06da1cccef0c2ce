"""What an episode runs on: a contour, its feed and a plant, drawn per reset.

Draws are callables ``draw(rng) -> Scenario`` with ``rng`` a numpy Generator, so each
reset is reproducible from the env's SeedSequence.

Training and held-out contours (the held-out suite is for evaluation only; no training
draw produces its contours or feedrates):
- PaperSuite: the 8 circles of R_pi, the 4 of R_2pi (radius 5 K mm) and the astroid
  (A = 40 mm, pi rad/s), uniformly.
- Randomized: circles of R_pi and R_2pi (the paper's feedrates 5 K pi and 10 K pi mm/s
  only), astroids (A in [20, 40] mm) and hypocycloids with 3 or 6 cusps (outer radius in
  [20, 40] mm), parameter rates in [0.5, 1] pi rad/s for the cusped curves; plants
  lab-like with k and tau each x[0.7, 1.3] of nominal per axis, each friction level
  x[0.5, 1.5], position noise 0 to 1 um, delay 0 to 2 samples, 3000 rad/s velocity filter.
- HELDOUT_CASES: a lemniscate, a hypocycloid with 5 cusps, a closed spline through
  points, and circles at feedrates between the paper's (radius 5 K + 2.5 mm).
"""
import math
from dataclasses import dataclass
from typing import Any, Callable, List, Tuple

import numpy as np

from .. import contours
from ..config import NOMINAL_K, NOMINAL_TAU, FeedConfig, PlantConfig
from ..paper_suite import ASTROID_A, ASTROID_OMEGA, REFERENCE_SETS


@dataclass(frozen=True)
class Scenario:
    name: str
    contour: Any
    feed: FeedConfig
    plant: PlantConfig


Draw = Callable[[np.random.Generator], Scenario]


class FixedDraw:
    """Always the same scenario."""

    def __init__(self, name: str, contour, feed: FeedConfig, plant: PlantConfig) -> None:
        self.scenario = Scenario(name, contour, feed, plant)

    def __call__(self, rng: np.random.Generator) -> Scenario:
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


class PaperSuiteDraw:
    """One of R_pi, R_2pi or the astroid, uniformly, on a fixed plant."""

    def __init__(self, plant: PlantConfig, revolutions: float = 1.0) -> None:
        self.cases = paper_cases(revolutions)
        self.plant = plant

    def __call__(self, rng: np.random.Generator) -> Scenario:
        name, contour, feed = self.cases[int(rng.integers(len(self.cases)))]
        return Scenario(name, contour, feed, self.plant)


def random_lab_plant(rng: np.random.Generator) -> PlantConfig:
    """A lab-like plant: k, tau x[0.7, 1.3], friction x[0.5, 1.5], noise 0-1 um, delay 0-2 samples."""
    k = tuple(float(x) for x in np.array(NOMINAL_K) * rng.uniform(0.7, 1.3, 2))
    tau = tuple(float(x) for x in np.array(NOMINAL_TAU) * rng.uniform(0.7, 1.3, 2))
    fpos = tuple(float(x) for x in np.array([0.84, 0.84]) * rng.uniform(0.5, 1.5, 2))
    fneg = tuple(float(x) for x in np.array([0.91, 0.84]) * rng.uniform(0.5, 1.5, 2))
    return PlantConfig(k=k, tau=tau, friction_pos=fpos, friction_neg=fneg,
                       noise_std=float(rng.uniform(0.0, 1e-3)), delay_samples=int(rng.integers(0, 3)),
                       velocity_filter_bandwidth=3000.0)


class RandomizedDraw:
    """A contour family, size and feedrate, and a lab-like plant, per draw (see the module docstring)."""

    FAMILY_P = (0.5, 0.2, 0.15, 0.15)  # circle, astroid, hypocycloid 3, hypocycloid 6

    def __init__(self, revolutions: float = 1.0) -> None:
        self.revolutions = revolutions
        self.circles = [(f"{s} K={k}", radius, omega) for s, members in REFERENCE_SETS.items()
                        for k, omega, radius in members]

    def __call__(self, rng: np.random.Generator) -> Scenario:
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
        return Scenario(name, contour, feed, random_lab_plant(rng))


def heldout_cases() -> List[Tuple[str, Any, FeedConfig]]:
    """(name, contour, feed) of the held-out suite: nothing a training draw produces."""
    cases = [
        ("lemniscate a=30", contours.make("lemniscate", a=30.0), FeedConfig(omega=math.pi)),
        ("hypocycloid n=5 r=7", contours.make("hypocycloid", r=7.0, n=5), FeedConfig(omega=0.75 * math.pi)),
        ("spline", contours.make("spline", points=[[0, 0], [25, -5], [40, 15], [20, 30], [-5, 25], [-15, 10]]),
         FeedConfig(omega=math.pi)),
    ]
    for k in (1, 3, 5, 7):
        radius = 5.0 * k + 2.5
        cases.append((f"circle r={radius:g} pi", contours.make("circle", radius=radius), FeedConfig(omega=math.pi)))
    for k in (1, 3):
        radius = 5.0 * k + 2.5
        cases.append((f"circle r={radius:g} 2pi", contours.make("circle", radius=radius),
                      FeedConfig(omega=2 * math.pi)))
    return cases
