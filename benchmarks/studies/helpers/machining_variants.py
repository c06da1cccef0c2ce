"""Draw variants of the machining family for the headroom study: measured on fresh seeds only,
never registered, never a frozen suite (contour_gym/envs/families.py stays as it is).

- ``heavy``: heavier cuts than the family's: a_p U[1.0, 2.5] mm, a_e U[1.5, 3.0] mm (up to a
  full slot of the 3 mm tool), f_z as the family's; a cut whose load reaches the drive's rail
  falls back to the variant's lightest a_p and a_e (as the family's does to its own), and the
  family's feasibility screen (loads included) redraws what is still infeasible. Aluminium at
  a_p 2 mm, a_e 3 mm is about 6 V per axis, against the family's 0.03-3 V.

Everything else (programs, overrides, materials, plants around the bench) is the family's draw.
Units: mm, V.
"""
from typing import Dict, List, Tuple

import numpy as np

from contour_gym.envs.families import (OVERRIDES, Case, MachiningFamily, case_of_record, draw_records,
                                       machining_passes, plant_changes)
from contour_gym.envs.suites import random_bench_plant
from contour_gym.sim.cutting import MATERIALS, cutting_model

#: name -> the cut ranges (a_p, a_e, f_z in mm) of a variant
VARIANTS: Dict[str, Dict[str, Tuple[float, float]]] = {
    "heavy": {"a_p": (1.0, 2.5), "a_e": (1.5, 3.0), "f_z": (0.005, 0.015)},
}
#: name -> the materials a variant draws from (sim/cutting.MATERIALS names; default all)
VARIANT_MATERIALS: Dict[str, Tuple[str, ...]] = {}


class VariantMachining(MachiningFamily):
    """The machining family's draw with a variant's cut ranges (module docstring)."""

    def __init__(self, variant: str) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"variant = {variant!r} must be one of {sorted(VARIANTS)}")
        super().__init__()
        self.variant = variant
        self.name = f"machining-{variant}"
        self.cut_ranges = VARIANTS[variant]

    def draw_once(self, rng: np.random.Generator) -> Dict:
        # the family's draw_once, line for line, with the variant's ranges
        override = OVERRIDES[int(rng.integers(len(OVERRIDES)))]
        passes = machining_passes(override)
        program, index, _, _ = passes[int(rng.integers(len(passes)))]
        materials = VARIANT_MATERIALS.get(self.variant, tuple(MATERIALS))
        material = materials[int(rng.integers(len(materials)))]
        cut = {"material": material, "k_c1": float(rng.uniform(*MATERIALS[material][2]))}
        cut.update({k: float(rng.uniform(*r)) for k, r in self.cut_ranges.items()})
        plant = random_bench_plant(rng)
        record = {"name": f"{program} pass {index} x{override:g} {material} ({self.variant})", "program": program,
                  "pass": index, "override": override, "cut": cut, "plant": plant_changes(plant)}
        try:
            cutting_model(cut).level(plant)
        except ValueError:  # the cut reaches the rail: the variant's lightest cut
            record["cut"] = dict(cut, a_p=self.cut_ranges["a_p"][0], a_e=self.cut_ranges["a_e"][0])
        return record


def variant_cases(variant: str, seed: int, n: int) -> List[Case]:
    """n cases of a variant drawn from numpy's default_rng(seed) (case form: name, contour, feed, changes)."""
    return [case_of_record(r) for r in draw_records("machining", seed, n, family=VariantMachining(variant))]
