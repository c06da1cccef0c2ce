"""Each family's headroom for online tuning, measured before anyone trains: on its validation
suite, the best per-run constant gain setting against the hindsight two-class schedule.

    python -m benchmarks.studies.family_headroom --out DIR [--force] [--families ...] [--grid wide]
        [--max-line-v 0.15]

Settings (SETTINGS): the tuned gains (contour_gym/shipped/tuned_gains.json), the soft and
the stiff end of the shipped preset agent's gain line and its midpoint (x = 0 in log-gain
space), and the tuned gains with a and b x2 and x0.5.
Every case of a family's validation suite (bench base, noise seed 0) runs once per ordered
pair of settings (class 0's, class 1's): 36 runs, the 6 constants among them. The gains
switch instantly at 10 ms decision boundaries: the study writes the batch's controller gain
columns (kernels/layout C_GAMMA, C_A, C_B, C_KAPPA, C_MU) between steps. The class of a
decision: machining, the tool engaged (a cutting window overlaps the decision); disturbances,
a load on (a step past its time, a window open, friction changed); unknown plant, the
curvature at the reference point above the case's median |curvature| (the plant does not
change in a run, so the curvature is the only in-run signal).

Per case: the tuned gains, the best constant and the best two-class schedule in hindsight
(lowest eps*_ave among runs that did not diverge and saturate on at most MAX_SATURATION of
the samples), each with eps*_ave, eps*_max (um), the steady oscillation's line (V,
sim/trace_metrics, from a re-run with a full log) and the saturation share. A family's
headroom: 1 - IQM(schedule eps*_ave) / IQM(best constant eps*_ave), %.

Machining also gets the hand-written classical schedule (HAND_RULE): class 1 from
LEAD_S before the program engages the tool to the moment it leaves (a CNC reads the
engagement ahead in its program), the two settings chosen once on HAND_TRAIN_N fresh
training draws (seed HAND_TRAIN_SEED, not a suite) as the pair with the lowest mean of
log eps*_ave, then run on the validation suite against the best per-run preset.
Writes OUT/family_headroom.json and OUT/report.md.
"""
import argparse
import json
import math
import os
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from baselines.policies import load_tuned_gains
from baselines.study_record import add_out_arguments, open_record
from contour_gym.envs.reward import RewardConfig
from contour_gym.envs.families import FAMILIES, Case, case_of_record, draw_records
from contour_gym.envs.family_suites import suite_cases
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec, controller_row
from contour_gym.sim.config import ControllerConfig, bench_plant
from contour_gym.sim.loads import friction_factor_at, load_at
from contour_gym.sim.metrics import report_metrics
from contour_gym.sim.trace_metrics import steady_oscillation

TUNED = os.path.join("contour_gym", "shipped", "tuned_gains.json")
AGENT = os.path.join("contour_gym", "shipped", "agent", "config.json")
DECISION_S = 0.01
CHUNK = int(round(DECISION_S / K.TAU_S))
MAX_SATURATION = 0.01
LEAD_S = 0.02
HAND_TRAIN_SEED = 2400
HAND_TRAIN_N = 4
HAND_RULE = (f"stiff setting from {LEAD_S * 1e3:g} ms before the program engages the tool until it leaves, "
             "soft setting elsewhere (the pair chosen on fresh training draws)")
GAINS = ("gamma", "a", "b", "kappa", "mu")
COLUMNS = {"gamma": [K.C_GAMMA], "a": [K.C_A, K.C_A + 1], "b": [K.C_B, K.C_B + 1], "kappa": [K.C_KAPPA, K.C_KAPPA + 1],
           "mu": [K.C_MU, K.C_MU + 1]}
GAIN_COLS = np.array([c for g in GAINS for c in COLUMNS[g]])


def settings(wide: bool = False) -> Dict[str, Dict[str, float]]:
    """The named gain settings of the module docstring (``wide``: and WIDE's stiffer ones)."""
    tuned = load_tuned_gains(TUNED)
    with open(AGENT) as f:
        soft, stiff = json.load(f)["env_kwargs"]["gain_line"]
    out = {"tuned": tuned, "soft": soft, "stiff": stiff}
    for x in (0.0,):
        out[f"line {x:+g}"] = {g: math.exp(math.log(soft[g]) + (x + 1) / 2 * (math.log(stiff[g]) - math.log(soft[g])))
                               for g in GAINS}
    out["tuned ab x2"] = dict(tuned, a=2 * tuned["a"], b=2 * tuned["b"])
    out["tuned ab x0.5"] = dict(tuned, a=0.5 * tuned["a"], b=0.5 * tuned["b"])
    if wide:  # stiffer than x2, where the narrow grid's stiffest end kept winning
        for k in (3.0, 4.0):
            out[f"tuned ab x{k:g}"] = dict(tuned, a=k * tuned["a"], b=k * tuned["b"])
        out["tuned ab x3 gamma x2"] = dict(tuned, a=3 * tuned["a"], b=3 * tuned["b"], gamma=2 * tuned["gamma"])
        out["tuned ab x3 kappa x0.5"] = dict(tuned, a=3 * tuned["a"], b=3 * tuned["b"], kappa=0.5 * tuned["kappa"])
    return {k: {g: float(v[g]) for g in GAINS} for k, v in out.items()}


def classes(family: str, case: Case, n_decisions: int) -> Any:
    """Class 1 per decision (bool array), or a callable of theta_ref for the curvature class."""
    name, contour, feed, changes = case
    t0 = np.arange(n_decisions) * DECISION_S
    if family == "machining":
        on = np.zeros(n_decisions, dtype=bool)
        for a, b in changes.get("cutting_windows", ()):
            on |= (t0 + DECISION_S > a) & (t0 < b)
        return on
    if family in ("disturbances", "disturbances-v1"):
        plant = bench_plant().replace(**changes)
        t = (t0[:, None] + np.linspace(0.0, DECISION_S, 5, endpoint=False)[None, :]).ravel()
        active = (np.abs(load_at(plant, t)).sum(axis=1) > 0) | (np.abs(friction_factor_at(plant, t) - 1).sum(axis=1) > 0)
        for start, _, _ in getattr(feed, "changes", ()):  # Disturbances-v1: from an override change on
            active |= t >= start
        return active.reshape(n_decisions, -1).any(axis=1)
    grid = np.linspace(0.0, contour.period if contour.closed else 1.0, 721)
    threshold = float(np.median(np.abs(contour.curvature(grid))))
    return lambda theta: bool(abs(float(contour.curvature(theta))) > threshold + 1e-12)


def lead(on: np.ndarray, steps: int) -> np.ndarray:
    """Class 1 from ``steps`` decisions before each rise of ``on``."""
    out = on.copy()
    for k in np.flatnonzero(on[1:] & ~on[:-1]) + 1:
        out[max(0, k - steps):k] = True
    return out


def run_pairs(family: str, cases: Sequence[Case], pairs: Sequence[Tuple[str, str]], table: Dict[str, Dict],
              class_of=None, log: bool = False) -> List[List[Dict[str, Any]]]:
    """Per case, per pair (class 0's setting, class 1's): the run's report metrics."""
    per_case = [list(p) for p in pairs] if pairs and isinstance(pairs[0], list) else [list(pairs)] * len(cases)
    specs, rows, plans = [], [], []
    for case, pairs in zip(cases, per_case):
        name, contour, feed, changes = case
        plant = bench_plant().replace(**changes)
        n_dec = int(math.ceil(feed.n_samples / CHUNK))
        cls = class_of(case, n_dec) if class_of else classes(family, case, n_dec)
        for pair in pairs:
            cfgs = [ControllerConfig(**table[p]) for p in pair]
            spec = StageSpec(contour, feed, plant, cfgs[0], seed=0)
            specs.append(spec)
            rows.append(np.stack([controller_row(StageSpec(contour, feed, plant, c, seed=0)) for c in cfgs]))
            plans.append((len(specs) - 1, cls))
    batch = Batch(specs, parallel=True)
    rows = np.stack(rows)  # (B, 2, NC)
    n_each = np.array([s.feed.n_samples for s in specs], dtype=float)
    batch.S[:, K.S_M_END] = n_each
    total = int(n_each.max())
    logs = []
    k = 0
    while k * CHUNK < total:
        which = np.zeros(len(specs), dtype=int)
        for b, cls in plans:
            if callable(cls):
                which[b] = int(cls(batch.S[b, K.S_THETA_REF]))
            else:
                which[b] = int(cls[min(k, len(cls) - 1)])
        batch.C[:, GAIN_COLS] = rows[np.arange(len(specs)), which][:, GAIN_COLS]
        out = batch.advance(min(CHUNK, total - k * CHUNK), log_every=1 if log else 0)
        if log:
            logs.append(out)
        k += 1
    full = np.concatenate(logs, axis=1) if log else None
    results, b = [], 0
    for case, pairs in zip(cases, per_case):
        per = []
        for _ in pairs:
            m = report_metrics(batch.metrics()[b])
            if log:
                spec = specs[b]
                m["oscillation_v"] = steady_oscillation(full[b][: spec.feed.n_samples], spec.feed)["oscillation_v"]
            per.append(m)
            b += 1
        results.append(per)
    return results


def run_cost(m: Dict[str, Any]) -> float:
    """The env reward's cost per decision of a run as a whole, from its metrics (envs.reward
    RewardConfig defaults, MDP v2: no price per gain move; the lag term left out): contour error,
    tracking, chatter and saturation, in units of 10 um of mean contour error."""
    r = RewardConfig()
    return (1e-3 * m["contour_error_ave_um"] / r.contour_scale
            + r.tracking_weight * 1e-3 * m["tracking_rms_um"] / r.tracking_scale
            + r.chatter_weight * m["chatter_v_per_sample"] / r.chatter_scale
            + r.saturation_weight * m["saturation_fraction"])


#: what a run is judged by when the best constant and the best schedule are chosen (--criterion)
CRITERIA = {"eps": lambda m: m["contour_error_ave_um"], "cost": run_cost}
CRITERION = {"key": "eps"}


def acceptable(m: Dict[str, Any]) -> bool:
    return not m["diverged"] and m["saturation_fraction"] <= MAX_SATURATION


def best(runs: List[Dict[str, Any]], pairs: Sequence[Tuple[str, str]], which) -> Tuple[Tuple[str, str], Dict]:
    """The pair (of those ``which`` admits) with the lowest eps*_ave among acceptable runs."""
    score = CRITERIA[CRITERION["key"]]
    cand = [(score(m), i) for i, m in enumerate(runs) if which(pairs[i]) and acceptable(m)]
    if not cand:
        cand = [(score(m), i) for i, m in enumerate(runs) if which(pairs[i])]
    i = min(cand)[1]
    return pairs[i], runs[i]


def iqm(x: Sequence[float]) -> float:
    x = np.sort(np.asarray(x, dtype=float))
    n = len(x)
    lo, hi = int(math.floor(0.25 * n)), int(math.ceil(0.75 * n))
    return float(x[lo:hi].mean())


KEYS = ("contour_error_ave_um", "contour_error_max_um", "oscillation_v", "saturation_fraction")


def summary(m: Dict[str, Any]) -> Dict[str, Any]:
    return dict({k: float(m[k]) for k in KEYS}, cost=run_cost(m))


def singing(family: str, cases: Sequence[Case], table: Dict[str, Dict], max_line_v: float) -> List[set]:
    """Per case, the settings whose constant run's steady command line exceeds ``max_line_v`` (V):
    a loop that sings is no candidate, however small its error (the bench issue's rule)."""
    if max_line_v <= 0.0:
        return [set() for _ in cases]
    names = list(table)
    logged = run_pairs(family, cases, [(n, n) for n in names], table, log=True)
    return [{n for n, m in zip(names, per) if m["oscillation_v"] > max_line_v} for per in logged]


def family_study(family: str, table: Dict[str, Dict], max_line_v: float = 0.0) -> Dict[str, Any]:
    cases = suite_cases(family, "validation")
    names = list(table)
    pairs = [(a, b) for a in names for b in names]
    runs = run_pairs(family, cases, pairs, table)
    loud = singing(family, cases, table, max_line_v)
    chosen = []
    for case, per, bad in zip(cases, runs, loud):
        const, _ = best(per, pairs, lambda p: p[0] == p[1] and p[0] not in bad)
        sched, _ = best(per, pairs, lambda p: p[0] not in bad and p[1] not in bad)
        chosen.append({"case": case[0], "constant": const, "schedule": sched, "singing": sorted(bad)})
    # the chosen runs again with a full log, for the oscillation line
    out_cases = []
    all_logged = run_pairs(family, cases, [[("tuned", "tuned"), c["constant"], c["schedule"]] for c in chosen], table,
                           log=True)
    for case, c, logged in zip(cases, chosen, all_logged):
        out_cases.append({"case": case[0], "tuned": summary(logged[0]), "singing": c["singing"],
                          "best_constant": dict(summary(logged[1]), setting=c["constant"][0]),
                          "schedule": dict(summary(logged[2]), settings=list(c["schedule"]))})
    result = {"cases": out_cases}
    for key in ("tuned", "best_constant", "schedule"):
        result[f"iqm_{key}_um"] = iqm([c[key]["contour_error_ave_um"] for c in out_cases])
    for key in ("tuned", "best_constant", "schedule"):
        result[f"iqm_{key}_cost"] = iqm([c[key]["cost"] for c in out_cases])
    result["headroom_pct"] = 100.0 * (1.0 - result["iqm_schedule_um"] / result["iqm_best_constant_um"])
    result["headroom_cost_pct"] = 100.0 * (1.0 - result["iqm_schedule_cost"] / result["iqm_best_constant_cost"])
    result["headroom_vs_tuned_pct"] = 100.0 * (1.0 - result["iqm_schedule_um"] / result["iqm_tuned_um"])
    if family == "machining":
        result["hand_schedule"] = hand_schedule(cases, out_cases, table, pairs)
    return result


def hand_class(case: Case, n_dec: int) -> np.ndarray:
    return lead(classes("machining", case, n_dec), int(round(LEAD_S / DECISION_S)))


def hand_schedule(cases: Sequence[Case], val: List[Dict], table: Dict[str, Dict], pairs) -> Dict[str, Any]:
    """The hand-written rule: its pair chosen on fresh training draws, then run on the validation suite."""
    train = [case_of_record(r) for r in draw_records("machining", HAND_TRAIN_SEED, HAND_TRAIN_N)]
    runs = run_pairs("machining", train, pairs, table, class_of=hand_class)
    score = []
    for i, pair in enumerate(pairs):
        ms = [per[i] for per in runs]
        ok = all(acceptable(m) for m in ms)
        crit = CRITERIA[CRITERION["key"]]
        score.append((not ok, float(np.mean([math.log(crit(m)) for m in ms])), i))
    pair = pairs[min(score)[2]]
    logged = run_pairs("machining", cases, [pair], table, class_of=hand_class, log=True)
    per_case = [dict(summary(per[0]), case=c[0]) for per, c in zip(logged, cases)]
    hand_iqm = iqm([c["contour_error_ave_um"] for c in per_case])
    preset_iqm = iqm([c["best_constant"]["contour_error_ave_um"] for c in val])
    return {"rule": HAND_RULE, "settings": list(pair), "train_seed": HAND_TRAIN_SEED, "train_n": HAND_TRAIN_N,
            "cases": per_case, "iqm_um": hand_iqm, "iqm_best_preset_um": preset_iqm,
            "below_best_preset_pct": 100.0 * (1.0 - hand_iqm / preset_iqm),
            "criterion": CRITERION["key"],
            "iqm_cost": iqm([c["cost"] for c in per_case]),
            "iqm_best_preset_cost": iqm([c["best_constant"]["cost"] for c in val]),
            "oscillation_v_max": max(c["oscillation_v"] for c in per_case),
            "best_preset_oscillation_v_max": max(c["best_constant"]["oscillation_v"] for c in val),
            "saturation_max": max(c["saturation_fraction"] for c in per_case),
            "best_preset_saturation_max": max(c["best_constant"]["saturation_fraction"] for c in val)}


def report(results: Dict[str, Any]) -> str:
    lines = ["# Family headroom (validation suites, bench base, seed 0)", "",
             "| family | case | tuned eps*_ave | best const (setting) | schedule (settings) | sched eps*_max | "
             "sched osc V | sched sat |", "|---|---|---|---|---|---|---|---|"]
    for fam, r in results["families"].items():
        for c in r["cases"]:
            s = c["schedule"]
            lines.append(f"| {fam} | {c['case']} | {c['tuned']['contour_error_ave_um']:.3g} | "
                         f"{c['best_constant']['contour_error_ave_um']:.3g} ({c['best_constant']['setting']}) | "
                         f"{s['contour_error_ave_um']:.3g} ({' / '.join(s['settings'])}) | "
                         f"{s['contour_error_max_um']:.3g} | {s['oscillation_v']:.3g} | {s['saturation_fraction']:.3g} |")
    lines += ["", f"Chosen by {results.get('criterion', 'eps')}; settings whose constant run's line exceeds "
                  f"{results.get('max_line_v', 0.0):g} V excluded per case (0: none).", "",
              "| family | IQM tuned um | IQM best constant um | IQM schedule um | headroom vs best constant % | "
              "vs tuned % | IQM cost best constant | IQM cost schedule | headroom in cost % |",
              "|---|---|---|---|---|---|---|---|---|"]
    for fam, r in results["families"].items():
        lines.append(f"| {fam} | {r['iqm_tuned_um']:.4g} | {r['iqm_best_constant_um']:.4g} | {r['iqm_schedule_um']:.4g} "
                     f"| {r['headroom_pct']:.1f} | {r['headroom_vs_tuned_pct']:.1f} | {r['iqm_best_constant_cost']:.4g} "
                     f"| {r['iqm_schedule_cost']:.4g} | {r['headroom_cost_pct']:.1f} |")
    h = results["families"].get("machining", {}).get("hand_schedule")
    if h:
        lines += ["", f"Hand-written schedule (machining): {h['rule']}; settings {h['settings']}: IQM "
                      f"{h['iqm_um']:.4g} um against the best per-run preset's {h['iqm_best_preset_um']:.4g} um: "
                      f"{h['below_best_preset_pct']:.1f} % below (target >= 10 %; the pair and the preset both chosen "
                      f"by {h.get('criterion', 'eps')}; in cost {h.get('iqm_cost', float('nan')):.4g} against "
                      f"{h.get('iqm_best_preset_cost', float('nan')):.4g}); oscillation max "
                      f"{h['oscillation_v_max']:.3g} V (preset {h['best_preset_oscillation_v_max']:.3g}), saturation "
                      f"max {h['saturation_max']:.3g} (preset {h['best_preset_saturation_max']:.3g})."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_out_arguments(p)
    p.add_argument("--families", nargs="*", default=list(FAMILIES))
    p.add_argument("--grid", choices=("narrow", "wide"), default="narrow",
                   help="the settings: narrow (six, up to the tuned gains' a, b x2) or wide (four stiffer ones more)")
    p.add_argument("--criterion", choices=tuple(CRITERIA), default="eps",
                   help="what picks the best constant and schedule per case: eps (eps*_ave) or cost (the env "
                        "reward's cost per decision: contour error, tracking, chatter, saturation)")
    p.add_argument("--max-line-v", type=float, default=0.0,
                   help="V: drop, per case, the settings whose constant run's command line exceeds it (0: none)")
    args = p.parse_args(argv)
    bad = [f for f in args.families if f not in FAMILIES]
    if bad:
        p.error(f"--families {bad}: each must be one of {list(FAMILIES)}")
    if not 0.0 <= args.max_line_v <= 10.0:
        p.error(f"--max-line-v = {args.max_line_v!r} must be in [0, 10] V")
    record = open_record(p, args, module="benchmarks.studies.family_headroom", argv=argv, seeds={"noise_seed": 0})
    CRITERION["key"] = args.criterion
    table = settings(wide=args.grid == "wide")
    results = {"settings": table, "max_saturation": MAX_SATURATION, "max_line_v": args.max_line_v,
               "criterion": args.criterion,
               "decision_s": DECISION_S, "families": {}}
    for fam in args.families:
        results["families"][fam] = family_study(fam, table, args.max_line_v)
        r = results["families"][fam]
        record.print(f"{fam}: headroom {r['headroom_pct']:.1f} % in eps*_ave, {r['headroom_cost_pct']:.1f} % in cost")
    text = report(results)
    record.print(text)
    record.add_json("family_headroom.json", results)
    record.add_text("report.md", text)
    record.write()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
