"""The paper's experiments (Section V) as simulated runs, and the estimator sweep.

Each function runs its stages as one batch of the jitted loop and returns rows of
plain numbers (errors in micrometres, as in reproduce.json) plus, where asked, the
logs behind the plots. The reference sets are (36) and (39):
R_pi = {omega_c = pi, feedrate 5 K pi mm/s, K = 1..8}, R_2pi = {omega_c = 2 pi,
feedrate 10 K pi mm/s, K = 1..4}; by (33) every circle has radius 5 K mm.
The astroid has A = 40 mm and one turn in 2 s (maximum feedrate 60 pi mm/s).
"""
import math
from typing import Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np

from .. import contours
from ..sim.config import ControllerConfig, FeedConfig, NewtonConfig, PlantConfig, plant_preset
from ..kernels import layout as K
from ..kernels.cee_track import cee_over_trajectory
from ..sim.metrics import DELTA_FLOOR_UM, report_metrics
from ..sim.batch import Batch, StageSpec
from ..sim.cases import ASTROID_A, ASTROID_OMEGA, REFERENCE_SETS  # noqa: F401  (part of this module's names)
from .cee_reading import FIGURE_READINGS, CeeReading

UM = 1e3  # micrometres per millimetre

#: what the paper reports, printed beside the simulated figures
PAPER = {
    "fig11": "delta_ave near zero from N = 5; delta_max a little lower at N = 10; no gain beyond",
    "fig12": {"delta_max_factor": 37.0, "delta_ave_factor": 81.0},
    "fig13": {"R_pi": {"max_reduction_pct": 29.0, "ave_reduction_pct": 60.0},
              "R_2pi": {"max_reduction_pct": 27.0, "ave_reduction_pct": 65.0}},
    "astroid": "Newton CEE delta below 20 um; the static CEE much worse at the corners",
}



def _plant(preset: Union[str, PlantConfig]) -> Tuple[PlantConfig, str]:
    """A preset name or a PlantConfig, and the label the rows carry."""
    return plant_preset(preset), preset if isinstance(preset, str) else "custom"


def _um(x: float) -> float:
    return float(x) * UM



def _run(specs: Sequence[StageSpec], log_every: int = 0):
    batch = Batch(specs, parallel=True)
    logs = batch.run(log_every=log_every)
    return batch.metrics(), logs


def _run_traced(specs: Sequence[StageSpec], log_every: int, trace: bool):
    """_run, and with ``trace`` every sample logged for the trace metrics, the logs then thinned
    to ``log_every`` for the plots."""
    if not trace:
        return _run(specs, log_every)
    from .machinist import thinned, with_trace

    metrics, logs = _run(specs, 1)
    return with_trace(metrics, specs, logs), (thinned(logs, log_every) if log_every > 0 else None)


def fig11(preset: Union[str, PlantConfig], iterations: Iterable[int] = range(1, 21),
          reading: Optional[CeeReading] = None) -> List[Dict]:
    """Fig. 11: circle r = 10 mm at 10 pi mm/s, gamma = 0; Newton CEE precision against N,
    in ``reading`` (default: the one reproduce uses for Fig. 11, cee_reading.FIGURE_READINGS)."""
    reading = reading or FIGURE_READINGS["fig11"]
    circle = contours.make("circle", radius=10.0)
    plant, preset = _plant(preset)
    ns = list(iterations)
    specs = [
        StageSpec(circle, FeedConfig(omega=math.pi), plant,
                  ControllerConfig(kind="ismc", cee="newton", newton=reading.newton(iterations=n)))
        for n in ns
    ]
    metrics, _ = _run(specs)
    return [
        {"preset": preset, "reading": reading.name, "iterations": n,
         "delta_max_um": _um(m["estimation_error_max"]), "delta_ave_um": _um(m["estimation_error_ave"])}
        for n, m in zip(ns, metrics)
    ]


def fig12(preset: Union[str, PlantConfig], ks: Optional[Iterable[int]] = None,
          reading: Optional[CeeReading] = None) -> List[Dict]:
    """Fig. 12: on R_pi with MF-ISMC (gamma = 20, Newton CEE) the static CEE runs alongside
    as a monitor, so both estimates see the same measured positions of one run. ``reading``
    (default: the one reproduce uses for Fig. 12) sets the Newton CEE's warm start and step
    fraction and which static CEE it is compared with."""
    reading = reading or FIGURE_READINGS["fig12"]
    static = reading.static_cee
    plant, preset = _plant(preset)
    cases = [c for c in REFERENCE_SETS["R_pi"] if ks is None or c[0] in set(ks)]
    specs = [
        StageSpec(contours.make("circle", radius=radius), FeedConfig(omega=omega), plant,
                  ControllerConfig(kind="mf-ismc", cee="newton", monitor_cee=static, newton=reading.newton()))
        for _, omega, radius in cases
    ]
    metrics, _ = _run(specs)
    return [
        {"preset": preset, "reading": reading.name, "K": k_, "static_cee": static,
         "static": {"delta_max_um": _um(m["monitor_estimation_error_max"]),
                    "delta_ave_um": _um(m["monitor_estimation_error_ave"])},
         "newton": {"delta_max_um": _um(m["estimation_error_max"]),
                    "delta_ave_um": _um(m["estimation_error_ave"])}}
        for (k_, _, _), m in zip(cases, metrics)
    ]


CONTROLLER_KINDS = {"mf": "mf-ismc", "vg": "vg-ccc", "ismc": "ismc"}


def fig13(preset: str, sets: Sequence[str] = ("R_pi", "R_2pi"), ks: Optional[Iterable[int]] = None,
          log_every: int = 0, trace: bool = False) -> Tuple[List[Dict], Dict]:
    """Fig. 13-14: eps*_max and eps*_ave of MF-ISMC, VG-CCC and plain ISMC on R_pi and R_2pi; with
    ``trace``, also each run's path deviation and largest command line (paper/machinist.py)."""
    plant, preset = _plant(preset)
    newton = FIGURE_READINGS["fig13"].newton()
    keys, specs = [], []
    for set_name in sets:
        for k_, omega, radius in REFERENCE_SETS[set_name]:
            if ks is not None and k_ not in set(ks):
                continue
            for short, kind in CONTROLLER_KINDS.items():
                keys.append((set_name, k_, short))
                specs.append(StageSpec(contours.make("circle", radius=radius), FeedConfig(omega=omega), plant,
                                       ControllerConfig(kind=kind, newton=newton)))
    metrics, logs = _run_traced(specs, log_every, trace)
    rows: Dict[Tuple[str, int], Dict] = {}
    traces = {}
    for i, ((set_name, k_, short), m) in enumerate(zip(keys, metrics)):
        row = rows.setdefault((set_name, k_), {"preset": preset, "reading": FIGURE_READINGS["fig13"].name,
                                               "set": set_name, "K": k_})
        row[short] = report_metrics(m)
        if logs is not None:
            traces[(set_name, k_, short)] = logs[i]
    return list(rows.values()), traces


ASTROID_RUNS = [  # (controller, cee, hessian)
    ("mf-ismc", "newton", "approx"),
    ("mf-ismc", "newton", "full"),
    ("mf-ismc", "koren", "approx"),
    ("vg-ccc", "koren", "approx"),
    ("ismc", "newton", "approx"),
]


def astroid(preset: str, log_every: int = 0, monitor: Optional[str] = None,
            trace: bool = False) -> Tuple[List[Dict], Dict]:
    """Fig. 15-17: the astroid under each controller; each run also carries a static monitor CEE
    (default: the static CEE of the astroid's reading), and with ``trace`` its path deviation,
    which sees the cusps cut short, and its largest command line."""
    reading = FIGURE_READINGS["astroid"]
    monitor = monitor or reading.static_cee
    curve = contours.make("astroid", a=ASTROID_A)
    plant, preset = _plant(preset)
    specs = [
        StageSpec(curve, FeedConfig(omega=ASTROID_OMEGA), plant,
                  ControllerConfig(kind=kind, cee=cee, monitor_cee=monitor, newton=reading.newton(hessian=hess)))
        for kind, cee, hess in ASTROID_RUNS
    ]
    metrics, logs = _run_traced(specs, log_every, trace)
    rows, traces = [], {}
    for i, ((kind, cee, hess), m) in enumerate(zip(ASTROID_RUNS, metrics)):
        label = f"{cee} ({hess} Hessian)" if cee == "newton" else cee
        rows.append({
            "preset": preset, "reading": reading.name, "controller": kind, "cee": label,
            "delta_max_um": _um(m["estimation_error_max"]), "delta_ave_um": _um(m["estimation_error_ave"]),
            **report_metrics(m),
            "monitor": {"cee": monitor, "delta_max_um": _um(m["monitor_estimation_error_max"]),
                        "delta_ave_um": _um(m["monitor_estimation_error_ave"])},
        })
        if logs is not None:
            traces[(kind, label)] = logs[i]
    return rows, traces


def astroid_iterations(preset: str, iterations: Iterable[int] = range(1, 21)) -> List[Dict]:
    """MF-ISMC on the astroid with the Newton CEE for each Hessian and N: the guards' stress test."""
    curve = contours.make("astroid", a=ASTROID_A)
    plant, preset = _plant(preset)
    cases = [(h, n) for h in ("approx", "full") for n in iterations]
    specs = [StageSpec(curve, FeedConfig(omega=ASTROID_OMEGA), plant,
                       ControllerConfig(newton=NewtonConfig(iterations=n, hessian=h))) for h, n in cases]
    metrics, _ = _run(specs)
    return [{"preset": preset, "hessian": h, "iterations": n,
             "delta_max_um": _um(m["estimation_error_max"]), "delta_ave_um": _um(m["estimation_error_ave"]),
             "contour_error_ave_um": _um(m["contour_error_ave"]), "diverged": bool(m["diverged"]),
             "finite": bool(np.isfinite(list(m.values())).all())}
            for (h, n), m in zip(cases, metrics)]


GUARD_WINDOWS_MM = (0.05, 0.1, 0.25, 1.0, 4.0)


def guard_cases() -> List[Tuple[str, object]]:
    """The guard study's contours: astroids of four sizes and hypocycloids with 3 to 8 cusps."""
    cases = [(f"astroid A={a:g}", contours.make("astroid", a=float(a))) for a in (10, 20, 40, 80)]
    cases += [(f"hypocycloid n={n} r=4", contours.make("hypocycloid", r=4.0, n=n)) for n in range(3, 9)]
    return cases


def guard_study(preset: Union[str, PlantConfig] = "bench", windows: Sequence[float] = GUARD_WINDOWS_MM,
                omega: float = math.pi) -> List[Dict]:
    """MF-ISMC for several Newton windows (mm of arc length) against VG-CCC on the guard cases,
    each at omega (rad/s) or, where that is infeasible for the plant, at the largest feasible rate."""
    from ..sim.feasibility import max_feasible_omega

    plant, preset = _plant(preset)
    specs, keys = [], []
    for name, curve in guard_cases():
        om = min(omega, max_feasible_omega(curve, plant, FeedConfig(omega=omega)))
        feed = FeedConfig(omega=om)
        for w in windows:
            specs.append(StageSpec(curve, feed, plant, ControllerConfig(newton=NewtonConfig(window_mm=w))))
            keys.append((name, om, "mf-ismc", w))
        specs.append(StageSpec(curve, feed, plant, ControllerConfig(kind="vg-ccc")))
        keys.append((name, om, "vg-ccc", None))
    metrics, _ = _run(specs)
    return [{"preset": preset, "contour": name, "omega": om, "controller": kind, "window_mm": w,
             "contour_error_ave_um": _um(m["contour_error_ave"]), "contour_error_max_um": _um(m["contour_error_max"]),
             "contour_error_true_ave_um": _um(m["contour_error_true_ave"]), "chatter_v_per_sample": m["chatter"],
             "diverged": bool(m["diverged"])}
            for (name, om, kind, w), m in zip(keys, metrics)]


def guard_verdict(rows: List[Dict], window_mm: float) -> Dict[str, object]:
    """For one window: the cases where MF-ISMC does not beat VG-CCC in eps*_ave, or diverges."""
    vg = {(r["preset"], r["contour"]): r for r in rows if r["controller"] == "vg-ccc"}
    mf = [r for r in rows if r["controller"] == "mf-ismc" and r["window_mm"] == window_mm]
    losses = [f"{r['preset']} {r['contour']}" for r in mf
              if r["diverged"] or r["contour_error_ave_um"] >= vg[(r["preset"], r["contour"])]["contour_error_ave_um"]]
    return {"window_mm": window_mm, "cases": len(mf), "mf_not_better": losses}


# ------------------------------------------------------------------------------ estimator sweep
SWEEP_CEES = {
    "newton": ControllerConfig(newton=NewtonConfig(window_mm=0.0)),
    # the controller's default guard: by design it holds the estimate within the window of the
    # reference point, so it errs once the lag exceeds the window
    f"newton, {NewtonConfig().window_mm:g} mm window": ControllerConfig(),
    "tangent": ControllerConfig(cee="tangent"),
    "koren": ControllerConfig(cee="koren"),
    "osculating": ControllerConfig(cee="osculating"),
}
SWEEP_OFFSET_MM = 0.2


def _arc_table(curve, n: int = 200_001):
    theta = np.linspace(0.0, 2.0 * math.pi, n)
    speed = np.hypot(*curve.derivative(theta).T)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(theta))])
    return theta, s


def lagged_trajectory(curve: contours.Contour, omega: float, lag_mm: float,
                      offset_mm: float = SWEEP_OFFSET_MM) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Positions that trail the reference point by lag_mm of arc length and sit off the
    contour by offset_mm sin(3 theta) along the normal, for one pass at rate omega."""
    n = int(round(2.0 * math.pi / omega / K.TAU_S))
    theta_ref = np.arange(n) * omega * K.TAU_S
    theta_tab, s_tab = _arc_table(curve)
    total = s_tab[-1]
    s_ref = np.interp(theta_ref, theta_tab, s_tab)
    s_lag = s_ref - lag_mm
    turns = np.floor(s_lag / total)
    theta_lag = np.interp(s_lag - turns * total, s_tab, theta_tab) + 2.0 * math.pi * turns
    d1 = curve.derivative(theta_lag)
    d2 = curve.second_derivative(theta_lag)
    speed = np.hypot(d1[:, 0], d1[:, 1])
    tangent = np.where(speed[:, None] > 1e-9, d1, d2) / np.maximum(
        np.where(speed > 1e-9, speed, np.hypot(d2[:, 0], d2[:, 1])), 1e-300)[:, None]
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    pos = curve.point(theta_lag) + (offset_mm * np.sin(3.0 * theta_ref))[:, None] * normal
    return theta_ref, np.full(n, omega), pos, theta_lag


def cee_sweep(lags: Sequence[float] = (0.1, 0.5, 1.0, 2.0, 5.0), radii_ks: Optional[Iterable[int]] = None,
              stride: int = 5) -> List[Dict]:
    """delta of every CEE against the exact distance on lagging positions, no controller involved.

    Every sample runs through the estimators (Newton warm-starts sample to sample);
    delta is scored on every ``stride``-th sample against contours.distance."""
    curves = [(f"circle r={radius:g} (R_pi K={k_})", contours.make("circle", radius=radius), omega)
              for k_, omega, radius in REFERENCE_SETS["R_pi"] if radii_ks is None or k_ in set(radii_ks)]
    curves.append((f"astroid a={ASTROID_A:g}", contours.make("astroid", a=ASTROID_A), ASTROID_OMEGA))
    rows = []
    for name, curve, omega in curves:
        g = curve.packed()
        for lag in lags:
            theta_ref, theta_dot, pos, theta_lag = lagged_trajectory(curve, omega, lag)
            truth = curve.distance(pos[::stride])
            start = float(curve.closest(pos[0])[0])
            for cee, ctrl in SWEEP_CEES.items():
                kind = {"tangent": K.CEE_TANGENT, "koren": K.CEE_KOREN, "osculating": K.CEE_OSCULATING}.get(
                    ctrl.cee, K.CEE_NEWTON)
                eps = cee_over_trajectory(kind, g, ctrl.pack(curve.speed_scale()), theta_ref, theta_dot,
                                          np.ascontiguousarray(pos[:, 0]), np.ascontiguousarray(pos[:, 1]), start)
                delta = np.abs(np.hypot(eps[::stride, 0], eps[::stride, 1]) - truth)
                rows.append({"contour": name, "lag_mm": float(lag), "cee": cee,
                             "delta_max_um": _um(delta.max()), "delta_ave_um": _um(delta.mean())})
    return rows


# ------------------------------------------------------------------------------ summaries
def fig12_factors(rows: List[Dict]) -> Dict[str, float]:
    """Mean over K of static/newton for delta_max and delta_ave (the paper: 37 and 81).

    A delta under DELTA_FLOOR_UM counts as the floor on either side (so two round-off
    values give 1, and a Newton value at the floor makes the factor a lower bound);
    ``newton_at_floor`` counts the rows whose Newton delta_max is at the floor."""
    def ratio(key):
        r = [max(row["static"][key], DELTA_FLOOR_UM) / max(row["newton"][key], DELTA_FLOOR_UM) for row in rows]
        return float(np.mean(r))
    at_floor = sum(row["newton"]["delta_max_um"] < DELTA_FLOOR_UM for row in rows)
    return {"delta_max_factor": ratio("delta_max_um"), "delta_ave_factor": ratio("delta_ave_um"),
            "newton_at_floor": int(at_floor), "rows": len(rows)}


def fig13_reductions(rows: List[Dict], set_name: str, against: str = "vg") -> Dict[str, float]:
    """Mean over K of the percentage by which MF lowers eps*_max and eps*_ave against VG (or ISMC)."""
    sel = [r for r in rows if r["set"] == set_name]
    if not sel:
        return {}
    def red(key):
        return float(np.mean([100.0 * (1.0 - r["mf"][key] / r[against][key]) for r in sel]))
    return {"max_reduction_pct": red("contour_error_max_um"), "ave_reduction_pct": red("contour_error_ave_um")}


#: Fig. 11 read as a plot on a linear axis whose full scale is delta_max at N = 1: "near zero"
#: is within this share of the full scale
FIG11_NEAR_ZERO_SHARE = 0.05
#: and "visibly above zero" beyond this share (about a line's width on such a plot)
FIG11_VISIBLE_SHARE = 0.01
#: delta_max "still falling" from N = 5 to N = 10: by at least this factor
FIG11_FALL_FACTOR = 2.0
#: Fig. 12's factors count as reproduced within this factor of the paper's, either way
FIG12_TOLERANCE = 10.0


def fig11_shape(rows: List[Dict]) -> Dict[str, object]:
    """Fig. 11's shape as the paper describes it (delta_ave near zero from N = 5, delta_max a
    little lower at N = 10, no gain beyond), checked on one preset's rows (N = 1, 5, 10 and 20
    at least) as read off a linear plot whose full scale is delta_max(1):
    ``ave_near_zero_from_5``: delta_ave within FIG11_NEAR_ZERO_SHARE of the scale at every N >= 5;
    ``max_falls_to_10``: delta_max(5) visibly above zero (beyond FIG11_VISIBLE_SHARE of the scale)
    and delta_max(10) lower by FIG11_FALL_FACTOR at least; ``no_gain_beyond_10``:
    delta_max(10) - delta_max(20) within FIG11_NEAR_ZERO_SHARE of the scale. ``holds`` is all three."""
    by = {r["iterations"]: r for r in rows}
    missing = [n for n in (1, 5, 10, 20) if n not in by]
    if missing:
        raise ValueError(f"iterations = {sorted(by)} lacks {missing}: Fig. 11's shape needs N = 1, 5, 10 and 20")
    dmax = {n: by[n]["delta_max_um"] for n in by}
    dave = {n: by[n]["delta_ave_um"] for n in by}
    near_zero = FIG11_NEAR_ZERO_SHARE * dmax[1]
    ave_near_zero = all(dave[n] <= near_zero for n in by if n >= 5)
    falls = dmax[5] > FIG11_VISIBLE_SHARE * dmax[1] and dmax[10] * FIG11_FALL_FACTOR <= dmax[5]
    no_gain = dmax[10] - dmax[20] <= near_zero
    return {"ave_near_zero_from_5": bool(ave_near_zero), "max_falls_to_10": bool(falls),
            "no_gain_beyond_10": bool(no_gain), "holds": bool(ave_near_zero and falls and no_gain),
            "delta_max_um": {n: dmax[n] for n in (1, 5, 10, 20)}, "delta_ave_um": {n: dave[n] for n in (1, 5, 10, 20)}}


def fig12_verdict(factors: Dict[str, float]) -> Dict[str, object]:
    """Whether fig12_factors' two factors lie within FIG12_TOLERANCE of the paper's x37 / x81, and
    how far (the larger |log10(simulated / paper)| of the two, 0 = both exact)."""
    paper = PAPER["fig12"]
    logs = {k: abs(math.log10(factors[k] / paper[k])) for k in ("delta_max_factor", "delta_ave_factor")}
    limit = math.log10(FIG12_TOLERANCE)
    return {"delta_max_within": logs["delta_max_factor"] <= limit, "delta_ave_within": logs["delta_ave_factor"] <= limit,
            "holds": all(v <= limit for v in logs.values()), "log10_distance": max(logs.values())}
