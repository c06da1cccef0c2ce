"""What a machinist reads of the paper's runs: path deviation, the command's largest line, margins.

The experiments' runs (experiments.fig13 and .astroid with ``trace=True``) carry the trace
metrics of sim/trace_metrics.py; this module adds them to a run's core metrics and tabulates
the stability margins (sim/margins.py) of the paper's three controllers, with the paper's
gains, on each plant preset.
"""
from typing import Dict, List, Sequence, Tuple, Union

import numpy as np

from ..sim.config import ControllerConfig, PlantConfig, plant_preset
from ..sim.margins import LOOPS, axis_margins
from ..sim.trace_metrics import trace_metrics

CONTROLLERS = ("mf-ismc", "vg-ccc", "ismc")


def with_trace(metrics: Sequence[Dict[str, float]], specs: Sequence, logs: np.ndarray) -> List[Dict[str, float]]:
    """Each run's core metrics with its trace metrics (mm, V, Hz), from the batch's full-rate log."""
    return [dict(m, **trace_metrics(logs[i], getattr(s.contour, "programmed", s.contour), s.feed))
            for i, (m, s) in enumerate(zip(metrics, specs))]


def thinned(logs: np.ndarray, every: int) -> np.ndarray:
    """A full-rate log as a log of one row every ``every`` samples would be (the plots' traces)."""
    return logs[:, ::every] if every > 1 else logs


def margin_rows(preset: Union[str, PlantConfig], label: str = "") -> List[Dict]:
    """Rows {preset, controller, axis, loop, gain_margin_db, phase_margin_deg, crossover_hz,
    stable} of every linearised axis loop of the paper's controllers (their default gains) on a
    plant; a margin that does not exist (no phase crossover) is None."""
    plant = plant_preset(preset)
    name = label or (preset if isinstance(preset, str) else "custom")
    rows = []
    for kind in CONTROLLERS:
        margins = axis_margins(ControllerConfig(kind=kind), plant)
        for axis, loops in margins.items():
            for loop in LOOPS:
                m = loops[loop]
                rows.append({"preset": name, "controller": kind, "axis": axis, "loop": loop,
                             **{k: (float(m[k]) if np.isfinite(m[k]) else None)
                                for k in ("gain_margin_db", "phase_margin_deg", "crossover_hz")},
                             "stable": bool(m["stable"])})
    return rows


def worst_margins(rows: List[Dict]) -> Dict[Tuple[str, str], Dict[str, float]]:
    """Per (preset, controller): the least gain and phase margin over its loops, with that loop's crossover."""
    out: Dict[Tuple[str, str], Dict[str, float]] = {}
    for key in dict.fromkeys((r["preset"], r["controller"]) for r in rows):
        sel = [r for r in rows if (r["preset"], r["controller"]) == key]
        gm = [r["gain_margin_db"] for r in sel if r["gain_margin_db"] is not None]
        pm = min(sel, key=lambda r: np.inf if r["phase_margin_deg"] is None else r["phase_margin_deg"])
        out[key] = {"gain_margin_db": min(gm) if gm else None, "phase_margin_deg": pm["phase_margin_deg"],
                    "crossover_hz": pm["crossover_hz"], "stable": all(r["stable"] for r in sel)}
    return out
