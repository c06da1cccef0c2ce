"""Each family's headroom for online tuning, measured before anyone trains: on its validation
suite, the best per-run constant gain setting against the hindsight two-class schedule.

    python -m benchmarks.studies.family_headroom --out DIR [--force] [--families ...]
        [--grid narrow|wide|rich [--factors 0.5 1 2 3] [--rich-gains gamma a b kappa]]
        [--shortlist K] [--max-line-v 0.15 [--line-rule whole|class]]
        [--min-gain-margin-db 3 --min-phase-margin-deg 15 | --no-margin-floor] [--margin-plant bench|case]
        [--variant heavy --variant-seed S --variant-n N] [--suite validation|test]

Settings (SETTINGS): the tuned gains (contour_gym/shipped/tuned_gains.json), the soft and
the stiff end of the shipped preset agent's gain line and its midpoint (x = 0 in log-gain
space), and the tuned gains with a and b x2 and x0.5 (narrow; wide adds a, b x3, x4 and two
variants of x3); rich: the tuned gains with each of --rich-gains scaled by each of --factors,
jointly (gain_grid.rich_grid; 256 settings by default).
Every case of a family's validation suite (bench base, noise seed 0) runs once per ordered
pair of settings (class 0's, class 1's), or, with --shortlist K (the rich grid's default 8),
every constant and then the K best settings in class 0 times the K best in class 1 (ranked by
the constants' eps*_ave over each class's samples). The gains
switch instantly at 10 ms decision boundaries: the study writes the batch's controller gain
columns (kernels/layout C_GAMMA, C_A, C_B, C_KAPPA, C_MU) between steps. The class of a
decision: machining, the tool engaged (a cutting window overlaps the decision); disturbances,
a load on (a step past its time, a window open, friction changed); unknown plant, the
curvature at the reference point above the case's median |curvature| (the plant does not
change in a run, so the curvature is the only in-run signal).

Candidates: a setting whose constant run's steady command line exceeds --max-line-v (the
bench issue's rule for a loop that sings; --line-rule class reads it per class on 0.1 s
windows: a setting may serve where it is quiet) is dropped per case, and so is one whose worst
linearised axis loop (sim/margins, on the bench or the case's plant) is below the margin floor
(gain_grid: default 3 dB and 15 deg, on by default since round 10; --no-margin-floor gives the
earlier studies' figures).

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
The split bound: per case, each class's samples at the error of the candidate constant best
in that class (what a free switch could win at most, transients aside).
--variant: instead of the validation suite, fresh draws of a machining draw variant
(machining_variants; never a frozen suite), the hand pair trained on its HAND_TRAIN_SEED draws.
--suite test: the families' test suites instead (16 cases each): the oracles an agent's test
report is measured against, run once, at the end (docs/protocol.md); nothing is chosen on it
(the hand schedule's pair still comes from its training draws).
Writes OUT/family_headroom.json and OUT/report.md.
"""
import argparse
import json
import math
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from baselines.policies import load_tuned_gains
from baselines.study_record import add_out_arguments, open_record
from benchmarks.studies.helpers.machining_variants import VARIANTS, variant_cases
from benchmarks.studies.helpers.gain_grid import (MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, RICH_FACTORS,
                                                  below_floor, check_floor, rich_grid, setting_margins)
from contour_gym.envs.reward import RewardConfig
from contour_gym.envs.families import FAMILIES, Case, case_of_record, draw_records
from contour_gym.envs.family_suites import suite_cases
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec, controller_row
from contour_gym.sim.config import ControllerConfig, bench_plant
from contour_gym.sim.loads import friction_factor_at, load_at
from contour_gym.sim.metrics import report_metrics
from contour_gym.sim.spectrum import oscillation
from contour_gym.sim.trace_metrics import constant_feed_window, steady_oscillation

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
#: the gains the rich grid scales by default (mu: see --rich-gains)
RICH_GAINS = ("gamma", "a", "b", "kappa")
#: runs per batch: without a log, and with one (a log holds every sample of every run)
MAX_STAGES = 2048
MAX_LOGGED_STAGES = 48
#: the window a class line is read on (s): five periods of the 50 Hz band edge
LINE_STRETCH_S = 0.1
#: where the margin floor reads a setting's margins: the bench preset, or each case's own plant
MARGIN_PLANTS = ("bench", "case")
#: the line rule read on the whole constant-feed part of a run, or on each class's stretches
LINE_RULES = ("whole", "class")


def settings(wide: bool = False, rich: Optional[Sequence[float]] = None,
             rich_gains: Sequence[str] = GAINS) -> Dict[str, Dict[str, float]]:
    """The named gain settings of the module docstring (``wide``: and WIDE's stiffer ones; ``rich``:
    instead the tuned gains with each of ``rich_gains`` scaled by each of these factors, jointly, gain_grid.rich_grid,
    the tuned gains themselves named "tuned")."""
    tuned = load_tuned_gains(TUNED)
    if rich is not None:
        grid = rich_grid(tuned, rich, rich_gains)
        grid.pop("x1", None)
        return {k: {g: float(v[g]) for g in GAINS} for k, v in dict({"tuned": tuned}, **grid).items()}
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
    """Per case, per pair (class 0's setting, class 1's): the run's report metrics, with
    ``class_eps_ave_um`` (eps*_ave over class 0's and class 1's samples after the ramp, um; None for
    a class with no sample), ``class_samples`` (how many) and, with ``log``, the steady command line ``oscillation_v`` (V).
    ``pairs``: one list for every case, or a list per case. Runs go in batches of at most
    MAX_STAGES (MAX_LOGGED_STAGES with a log, which holds every sample)."""
    per_case = [list(p) for p in pairs] if pairs and isinstance(pairs[0], list) else [list(pairs)] * len(cases)
    jobs = [(i, pair) for i, ps in enumerate(per_case) for pair in ps]
    size = MAX_LOGGED_STAGES if log else MAX_STAGES
    flat: List[Dict[str, Any]] = []
    for start in range(0, len(jobs), size):
        flat += _run_jobs(family, cases, jobs[start:start + size], table, class_of, log)
    out, k = [], 0
    for ps in per_case:
        out.append(flat[k:k + len(ps)])
        k += len(ps)
    return out


def _run_jobs(family: str, cases: Sequence[Case], jobs: Sequence[Tuple[int, Tuple[str, str]]],
              table: Dict[str, Dict], class_of, log: bool) -> List[Dict[str, Any]]:
    """One batch of (case index, pair) runs: their report metrics in order (run_pairs)."""
    specs, rows, plans = [], [], []
    cls_cache: Dict[int, Any] = {}
    for i, pair in jobs:
        name, contour, feed, changes = cases[i]
        plant = bench_plant().replace(**changes)
        if i not in cls_cache:
            n_dec = int(math.ceil(feed.n_samples / CHUNK))
            cls_cache[i] = class_of(cases[i], n_dec) if class_of else classes(family, cases[i], n_dec)
        cfgs = [ControllerConfig(**table[p]) for p in pair]
        spec = StageSpec(contour, feed, plant, cfgs[0], seed=0)
        specs.append(spec)
        rows.append(np.stack([controller_row(StageSpec(contour, feed, plant, c, seed=0)) for c in cfgs]))
        plans.append((len(specs) - 1, cls_cache[i]))
    batch = Batch(specs, parallel=True)
    rows = np.stack(rows)  # (B, 2, NC)
    n_each = np.array([s.feed.n_samples for s in specs], dtype=float)
    batch.S[:, K.S_M_END] = n_each
    total = int(n_each.max())
    logs = []
    sums = np.zeros((len(specs), 2))
    counts = np.zeros((len(specs), 2))
    every = np.arange(len(specs))
    class_trace = np.zeros((len(specs), int(math.ceil(total / CHUNK))), dtype=int)
    k = 0
    while k * CHUNK < total:
        which = np.zeros(len(specs), dtype=int)
        for b, cls in plans:
            if callable(cls):
                which[b] = int(cls(batch.S[b, K.S_THETA_REF]))
            else:
                which[b] = int(cls[min(k, len(cls) - 1)])
        batch.C[:, GAIN_COLS] = rows[every, which][:, GAIN_COLS]
        before = batch.A[:, [K.A_ESTAR_SUM, K.A_COUNT]].copy()
        out = batch.advance(min(CHUNK, total - k * CHUNK), log_every=1 if log else 0)
        moved = batch.A[:, [K.A_ESTAR_SUM, K.A_COUNT]] - before
        if log:
            class_trace[:, k] = which
        sums[every, which] += moved[:, 0]
        counts[every, which] += moved[:, 1]
        if log:
            logs.append(out)
        k += 1
    full = np.concatenate(logs, axis=1) if log else None
    results = []
    for b, m_raw in enumerate(batch.metrics()):
        m = report_metrics(m_raw)
        m["class_eps_ave_um"] = [1e3 * s / c if c > 0 else None for s, c in zip(sums[b], counts[b])]
        m["class_samples"] = [int(c) for c in counts[b]]
        if log:
            spec = specs[b]
            m["oscillation_v"] = steady_oscillation(full[b][: spec.feed.n_samples], spec.feed)["oscillation_v"]
            m["class_line_v"] = class_lines(full[b][: spec.feed.n_samples], spec.feed, class_trace[b])
        results.append(m)
    return results


def class_lines(log: np.ndarray, feed: Any, decision_class: np.ndarray) -> List[Optional[float]]:
    """Per class, the largest steady command line (V) over the constant-feed part's stretches in that
    class (decisions of DECISION_S), read on windows of LINE_STRETCH_S laid end to end in each
    stretch (the rest of a stretch left out): one window length for both classes, as a wandering
    limit cycle reads higher on a shorter window, and no spectrum across a gap (it would see the
    jump); None for a class with no stretch as long as a window."""
    t = log[:, K.LOG_T]
    start, end = constant_feed_window(feed)
    if not math.isfinite(start):
        return [None, None]
    cls = decision_class[np.minimum((np.arange(len(t)) // CHUNK), len(decision_class) - 1)]
    inside = (t >= start) & (t < end) & np.isfinite(log[:, K.LOG_U1])
    out: List[Optional[float]] = []
    for c in (0, 1):
        mask = inside & (cls == c)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
        w = int(round(LINE_STRETCH_S / K.TAU_S))
        lines = [oscillation(log[i:i + w][:, [K.LOG_U1, K.LOG_U2]], K.TAU_S)["oscillation_v"]
                 for a, b in zip(edges[::2], edges[1::2]) for i in range(a, b - w + 1, w)]
        out.append(float(max(lines)) if lines else None)
    return out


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


def singing_of(names: Sequence[str], logged: List[Dict[str, Any]], max_line_v: float) -> set:
    """The settings whose constant run's steady command line exceeds ``max_line_v`` (V): a loop that
    sings is no candidate, however small its error (the bench issue's rule; 0: none)."""
    if max_line_v <= 0.0:
        return set()
    return {n for n, m in zip(names, logged) if m["oscillation_v"] > max_line_v}


def singing(family: str, cases: Sequence[Case], table: Dict[str, Dict], max_line_v: float) -> List[set]:
    """Per case, singing_of the settings' constant runs."""
    if max_line_v <= 0.0:
        return [set() for _ in cases]
    names = list(table)
    logged = run_pairs(family, cases, [(n, n) for n in names], table, log=True)
    return [singing_of(names, per, max_line_v) for per in logged]


def case_margins(cases: Sequence[Case], table: Dict[str, Dict], margin_plant: str) -> List[Dict[str, Dict]]:
    """Per case, every setting's worst-loop margins (gain_grid.setting_margins) on the bench
    (``margin_plant`` "bench", computed once) or on the case's own plant ("case")."""
    if margin_plant not in MARGIN_PLANTS:
        raise ValueError(f"margin_plant = {margin_plant!r} must be one of {MARGIN_PLANTS}")
    if margin_plant == "bench":
        return [setting_margins(table, bench_plant())] * len(cases)
    return [setting_margins(table, bench_plant().replace(**c[3])) for c in cases]


def class_rank(names: Sequence[str], runs: List[Dict[str, Any]], cls: int) -> List[str]:
    """Settings ordered by their constant run's eps*_ave over class ``cls``'s samples (a class
    without samples: by the whole run's)."""
    def key(i: int) -> Tuple[float, float]:
        v = runs[i]["class_eps_ave_um"][cls]
        return (math.inf if v is None else v, runs[i]["contour_error_ave_um"])
    return [names[i] for i in sorted(range(len(names)), key=key)]


def schedule_pairs(names: Sequence[str], runs: List[Dict[str, Any]], bad: Any, shortlist: int) -> List[Tuple[str, str]]:
    """The ordered pairs a case's schedule is chosen from: every pair of candidates (class 0's setting
    not in ``bad``'s first set, class 1's not in its second; one set: the same for both), or with
    ``shortlist`` > 0 the shortlist best candidates in class 0 (by their constant runs' class
    eps*_ave, acceptable runs only) times the shortlist best in class 1."""
    bad0, bad1 = (bad, bad) if isinstance(bad, set) else bad
    picks = []
    for cls, excluded in ((0, bad0), (1, bad1)):
        ok = [i for i, n in enumerate(names) if n not in excluded]
        if shortlist:
            good = [i for i in ok if acceptable(runs[i])] or ok
            ok_names = class_rank([names[i] for i in good], [runs[i] for i in good], cls)[:shortlist]
        else:
            ok_names = [names[i] for i in ok]
        picks.append(ok_names)
    return [(a, b) for a in picks[0] for b in picks[1]]


def class_singing(names: Sequence[str], logged: List[Dict[str, Any]], max_line_v: float) -> Tuple[set, set]:
    """Per class, the settings whose constant run's line over that class's stretches exceeds
    ``max_line_v`` (V; a class with no stretch long enough: the whole constant-feed part's line)."""
    out: Tuple[set, set] = (set(), set())
    if max_line_v <= 0.0:
        return out
    for n, m in zip(names, logged):
        for c in (0, 1):
            v = m["class_line_v"][c]
            if (m["oscillation_v"] if v is None else v) > max_line_v:
                out[c].add(n)
    return out


def quiet_in_classes(m: Dict[str, Any], max_line_v: float) -> bool:
    """Whether a (logged) run's line is at most max_line_v (V) in each class (class_singing's reading)."""
    if max_line_v <= 0.0:
        return True
    return all((m["oscillation_v"] if v is None else v) <= max_line_v for v in m["class_line_v"])


def split_bound(names: Sequence[str], runs: List[Dict[str, Any]], bad0: set, bad1: set) -> Optional[float]:
    """The eps*_ave (um) a schedule would have if each class's samples had the error the best
    candidate constant has there (class eps*_ave of acceptable constant runs, weighted by the class
    samples): what switching can win when the switch itself costs nothing. None without candidates."""
    best_c = []
    for cls, bad in ((0, bad0), (1, bad1)):
        vals = [m["class_eps_ave_um"][cls] for n, m in zip(names, runs) if n not in bad and acceptable(m)]
        vals = [v for v in vals if v is not None]
        best_c.append(min(vals) if vals else None)
    counts = runs[0]["class_samples"] if runs else [0, 0]
    if any(c > 0 and b is None for b, c in zip(best_c, counts)) or sum(counts) == 0:
        return None
    return float(sum((b or 0.0) * c for b, c in zip(best_c, counts)) / sum(counts))


def family_study(family: str, table: Dict[str, Dict], max_line_v: float = 0.0,
                 floor: Optional[Tuple[float, float]] = None, margin_plant: str = "bench",
                 shortlist: int = 0, line_rule: str = "whole", cases: Optional[Sequence[Case]] = None,
                 train: Optional[Sequence[Case]] = None) -> Dict[str, Any]:
    """A family's headroom on its validation suite (module docstring). ``floor``: (dB, deg), the
    settings below it on ``margin_plant`` dropped per case (None: no floor); ``shortlist`` > 0: the
    schedules from the shortlist best per class (schedule_pairs), 0: every ordered pair;
    ``line_rule`` "whole": the line rule on the constant run's whole constant-feed part, "class": on
    each class's stretches (a setting may serve in the class where it is quiet; a schedule's own
    run must be quiet in both). ``cases``: instead of the validation suite (a draw variant's fresh
    draws); ``train``: the hand schedule's training draws instead of HAND_TRAIN_SEED's."""
    if line_rule not in LINE_RULES:
        raise ValueError(f"line_rule = {line_rule!r} must be one of {LINE_RULES}")
    cases = suite_cases(family, "validation") if cases is None else list(cases)
    margins = case_margins(cases, table, margin_plant)
    low = [set(below_floor(m, *floor)) if floor else set() for m in margins]
    # a setting below the floor on every case's plant can never be chosen: not run (the tuned gains,
    # the reference row, always are)
    never = set.intersection(*low) - {"tuned"} if low else set()
    names = [n for n in table if n not in never]
    consts = run_pairs(family, cases, [(n, n) for n in names], table, log=max_line_v > 0.0)
    if line_rule == "whole":
        loud = [(singing_of(names, per, max_line_v),) * 2 for per in consts]
    else:
        loud = [class_singing(names, per, max_line_v) for per in consts]
    per_pairs = [schedule_pairs(names, per, (lo | bad[0], lo | bad[1]), shortlist)
                 for per, lo, bad in zip(consts, low, loud)]
    others = [[p for p in ps if p[0] != p[1]] for ps in per_pairs]
    by_class = line_rule == "class" and max_line_v > 0.0
    sched_runs = run_pairs(family, cases, others, table, log=by_class)
    chosen = []
    for case, per, ps, runs, lo, bad in zip(cases, consts, others, sched_runs, low, loud):
        excluded = lo | bad[0] | bad[1]
        cpairs = [(n, n) for n in names]
        const, _ = best(per, cpairs, lambda p: p[0] not in excluded)
        keep = [i for i, m in enumerate(runs) if not by_class or quiet_in_classes(m, max_line_v)]
        sched, _ = best(per + [runs[i] for i in keep], cpairs + [ps[i] for i in keep],
                        lambda p: p[0] not in lo | bad[0] and p[1] not in lo | bad[1] and (p[0] != p[1]
                                                                                          or p[0] not in excluded))
        split = split_bound(names, per, lo | bad[0], lo | bad[1])
        chosen.append({"case": case[0], "constant": const, "schedule": sched, "singing": sorted(bad[0] | bad[1]),
                       "split_bound_um": split,
                       "singing_by_class": [sorted(bad[0]), sorted(bad[1])],
                       "below_floor": sorted(lo), "pairs_tried": len(ps) + len(names)})
    # the chosen runs again with a full log, for the oscillation line
    out_cases = []
    all_logged = run_pairs(family, cases, [[("tuned", "tuned"), c["constant"], c["schedule"]] for c in chosen], table,
                           log=True)
    for case, c, logged, m in zip(cases, chosen, all_logged, margins):
        const, sched = c["constant"][0], list(c["schedule"])
        out_cases.append({"case": case[0], "tuned": dict(summary(logged[0]), margins=m["tuned"],
                                                        class_samples=logged[0]["class_samples"],
                                                        class_eps_ave_um=logged[0]["class_eps_ave_um"]),
                          "split_bound_um": c["split_bound_um"],
                          "singing": c["singing"], "singing_by_class": c["singing_by_class"],
                          "below_floor": c["below_floor"], "pairs_tried": c["pairs_tried"],
                          "best_constant": dict(summary(logged[1]), setting=const, margins=m[const],
                                                class_eps_ave_um=logged[1]["class_eps_ave_um"]),
                          "schedule": dict(summary(logged[2]), settings=sched, margins=[m[s] for s in sched],
                                           class_eps_ave_um=logged[2]["class_eps_ave_um"],
                                           class_line_v=logged[2]["class_line_v"])})
    result = {"cases": out_cases}
    if margin_plant == "bench":
        result["margins"] = margins[0]
    for key in ("tuned", "best_constant", "schedule"):
        result[f"iqm_{key}_um"] = iqm([c[key]["contour_error_ave_um"] for c in out_cases])
    for key in ("tuned", "best_constant", "schedule"):
        result[f"iqm_{key}_cost"] = iqm([c[key]["cost"] for c in out_cases])
    result["headroom_pct"] = 100.0 * (1.0 - result["iqm_schedule_um"] / result["iqm_best_constant_um"])
    bounds = [c["split_bound_um"] for c in out_cases if c["split_bound_um"] is not None]
    result["iqm_split_bound_um"] = iqm(bounds) if len(bounds) == len(out_cases) else None
    if result["iqm_split_bound_um"] is not None:
        result["split_bound_headroom_pct"] = 100.0 * (1.0 - result["iqm_split_bound_um"] / result["iqm_best_constant_um"])
    result["class1_share"] = float(np.mean([c["tuned"]["class_samples"][1] / max(sum(c["tuned"]["class_samples"]), 1)
                                            for c in out_cases]))
    result["headroom_cost_pct"] = 100.0 * (1.0 - result["iqm_schedule_cost"] / result["iqm_best_constant_cost"])
    result["headroom_vs_tuned_pct"] = 100.0 * (1.0 - result["iqm_schedule_um"] / result["iqm_tuned_um"])
    if family == "machining":
        result["hand_schedule"] = hand_schedule(cases, out_cases, table, max_line_v, floor, margin_plant, shortlist,
                                                train=train, line_rule=line_rule)
    return result


def hand_class(case: Case, n_dec: int) -> np.ndarray:
    return lead(classes("machining", case, n_dec), int(round(LEAD_S / DECISION_S)))


def hand_schedule(cases: Sequence[Case], val: List[Dict], table: Dict[str, Dict], max_line_v: float = 0.0,
                  floor: Optional[Tuple[float, float]] = None, margin_plant: str = "bench", shortlist: int = 0,
                  train: Optional[Sequence[Case]] = None, line_rule: str = "whole") -> Dict[str, Any]:
    """The hand-written rule: its pair chosen on fresh training draws (``train``, default
    HAND_TRAIN_N draws of seed HAND_TRAIN_SEED) among the settings that clear the margin floor and
    do not sing on any of them (``line_rule`` "class": per class, and the pair's own runs quiet in
    both; with ``shortlist``: the shortlist best per class by the mean log of their constant runs'
    class eps*_ave), then run on the validation suite ``cases``."""
    if train is None:
        train = [case_of_record(r) for r in draw_records("machining", HAND_TRAIN_SEED, HAND_TRAIN_N)]
    margins = case_margins(train, table, margin_plant)
    low = set().union(*[set(below_floor(m, *floor)) for m in margins]) if floor else set()
    names = [n for n in table if n not in low]
    consts = run_pairs("machining", train, [(n, n) for n in names], table, class_of=hand_class, log=max_line_v > 0.0)
    out0, out1 = set(low), set(low)
    for per in consts:
        loud = class_singing(names, per, max_line_v) if line_rule == "class" else (singing_of(names, per, max_line_v),) * 2
        out0 |= loud[0]
        out1 |= loud[1]
    out_names = out0 | out1
    crit = CRITERIA[CRITERION["key"]]
    picks = []
    for cls, excluded in ((0, out0), (1, out1)):
        ok = [i for i, n in enumerate(names) if n not in excluded]
        if shortlist:
            good = [i for i in ok if all(acceptable(per[i]) for per in consts)] or ok

            def mean_log(i: int) -> float:
                v = [per[i]["class_eps_ave_um"][cls] for per in consts]
                v = [x for x in v if x is not None]
                return float(np.mean(np.log(v))) if v else math.inf
            ok = sorted(good, key=mean_log)[:shortlist]
        picks.append(ok)
    pairs = [(names[a], names[b]) for a in picks[0] for b in picks[1]
             if a != b or names[a] not in out_names]
    by_class = line_rule == "class" and max_line_v > 0.0
    runs = run_pairs("machining", train, pairs, table, class_of=hand_class, log=by_class)
    score = []
    for i, pair in enumerate(pairs):
        ms = [per[i] for per in runs]
        fit = all(acceptable(m) and (not by_class or quiet_in_classes(m, max_line_v)) for m in ms)
        score.append((not fit, float(np.mean([math.log(crit(m)) for m in ms])), i))
    pair = pairs[min(score)[2]]
    logged = run_pairs("machining", cases, [pair], table, class_of=hand_class, log=True)
    per_case = [dict(summary(per[0]), case=c[0], class_line_v=per[0]["class_line_v"]) for per, c in zip(logged, cases)]
    hand_iqm = iqm([c["contour_error_ave_um"] for c in per_case])
    preset_iqm = iqm([c["best_constant"]["contour_error_ave_um"] for c in val])
    return {"rule": HAND_RULE, "settings": list(pair), "train_seed": HAND_TRAIN_SEED, "train_n": len(train),
            "pairs_tried": len(pairs), "excluded_on_training": sorted(out_names),
            "excluded_on_training_by_class": [sorted(out0), sorted(out1)],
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
    lines = [f"# Family headroom ({results.get('suite', 'validation')} suites, bench base, seed 0)", "",
             "| family | case | tuned eps*_ave | best const (setting) | schedule (settings) | sched eps*_max | "
             "sched osc V | sched sat | margins const; sched (dB/deg) |", "|---|---|---|---|---|---|---|---|---|"]

    def mg(m: Optional[Dict[str, float]]) -> str:
        return "-" if m is None else f"{m['gain_margin_db']:.1f}/{m['phase_margin_deg']:.0f}"
    for fam, r in results["families"].items():
        for c in r["cases"]:
            s = c["schedule"]
            lines.append(f"| {fam} | {c['case']} | {c['tuned']['contour_error_ave_um']:.3g} | "
                         f"{c['best_constant']['contour_error_ave_um']:.3g} ({c['best_constant']['setting']}) | "
                         f"{s['contour_error_ave_um']:.3g} ({' / '.join(s['settings'])}) | "
                         f"{s['contour_error_max_um']:.3g} | {s['oscillation_v']:.3g} | {s['saturation_fraction']:.3g} | "
                         f"{mg(c['best_constant'].get('margins'))}; "
                         f"{', '.join(mg(m) for m in s.get('margins', [None]))} |")
    floor = results.get("margin_floor")
    floor_text = ("no margin floor" if not floor else
                  f"settings whose worst linearised axis loop on the {results.get('margin_plant', 'bench')} plant has "
                  f"under {floor['gain_margin_db']:g} dB of gain margin or {floor['phase_margin_deg']:g} deg of phase "
                  "margin excluded")
    lines += ["", f"Chosen by {results.get('criterion', 'eps')}; settings whose constant run's line exceeds "
                  f"{results.get('max_line_v', 0.0):g} V excluded per case (0: none); {floor_text}; "
                  f"{len(results['settings'])} settings, schedules "
                  + (f"from the {results['shortlist']} best per class." if results.get("shortlist") else
                     "from every ordered pair."), "",
              "| family | IQM tuned um | IQM best constant um | IQM schedule um | headroom vs best constant % | "
              "vs tuned % | IQM cost best constant | IQM cost schedule | headroom in cost % |",
              "|---|---|---|---|---|---|---|---|---|"]
    for fam, r in results["families"].items():
        lines.append(f"| {fam} | {r['iqm_tuned_um']:.4g} | {r['iqm_best_constant_um']:.4g} | {r['iqm_schedule_um']:.4g} "
                     f"| {r['headroom_pct']:.1f} | {r['headroom_vs_tuned_pct']:.1f} | {r['iqm_best_constant_cost']:.4g} "
                     f"| {r['iqm_schedule_cost']:.4g} | {r['headroom_cost_pct']:.1f} |")
    lines += ["", "| family | class 1's share of the samples | IQM split bound um (each class at its best constant) | "
                  "split bound vs best constant % |", "|---|---|---|---|"]
    for fam, r in results["families"].items():
        sb = r.get("iqm_split_bound_um")
        lines.append(f"| {fam} | {r.get('class1_share', float('nan')):.2f} | {'-' if sb is None else f'{sb:.4g}'} | "
                     f"{'-' if sb is None else format(r['split_bound_headroom_pct'], '.1f')} |")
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
    p.add_argument("--grid", choices=("narrow", "wide", "rich"), default="narrow",
                   help="the settings: narrow (six, up to the tuned gains' a, b x2), wide (four stiffer ones more) "
                        "or rich (each gain of the tuned gains x each of --factors, jointly)")
    p.add_argument("--factors", type=float, nargs="+", default=list(RICH_FACTORS),
                   help="the rich grid's factors on each gain")
    p.add_argument("--rich-gains", nargs="+", choices=GAINS, default=list(RICH_GAINS),
                   help="the gains the rich grid scales (the others stay the tuned gains'); default all but mu "
                        "(x4 the run time; mu never moves the linearised margins, and on the issue's circle, "
                        "benchmarks/results/switch_circle, it moves eps*_ave alike in the cut and in the air)")
    p.add_argument("--shortlist", type=int, default=None,
                   help="schedules from the SHORTLIST best settings per class (0: every ordered pair; "
                        "default 0 for narrow and wide, 8 for rich)")
    p.add_argument("--criterion", choices=tuple(CRITERIA), default="eps",
                   help="what picks the best constant and schedule per case: eps (eps*_ave) or cost (the env "
                        "reward's cost per decision: contour error, tracking, chatter, saturation)")
    p.add_argument("--max-line-v", type=float, default=0.0,
                   help="V: drop, per case, the settings whose constant run's command line exceeds it (0: none)")
    p.add_argument("--variant", choices=sorted(VARIANTS), default=None,
                   help="machining only: instead of the validation suite, --variant-n fresh draws of a draw "
                        "variant (machining_variants) from --variant-seed, the hand schedule trained on its "
                        "draws from HAND_TRAIN_SEED")
    p.add_argument("--suite", choices=("validation", "test"), default="validation",
                   help="the families' suite the oracles run on: validation (chooses things) or test (the final "
                        "report's oracles, run once)")
    p.add_argument("--variant-seed", type=int, default=7301)
    p.add_argument("--variant-n", type=int, default=8)
    p.add_argument("--line-rule", choices=LINE_RULES, default="whole",
                   help="where --max-line-v is read: on the constant run's whole constant-feed part, or on each "
                        "class's stretches (a setting may serve in the class where it is quiet)")
    p.add_argument("--min-gain-margin-db", type=float, default=None,
                   help=f"dB: drop the settings whose worst linearised axis loop has a smaller gain margin "
                        f"(gain_grid; default {MIN_GAIN_MARGIN_DB:g} when a floor is on, see --no-margin-floor)")
    p.add_argument("--min-phase-margin-deg", type=float, default=None,
                   help=f"deg: the same for the phase margin (default {MIN_PHASE_MARGIN_DEG:g})")
    p.add_argument("--no-margin-floor", action="store_true",
                   help="no margin floor (the studies before round 10 had none)")
    p.add_argument("--margin-plant", choices=MARGIN_PLANTS, default="bench",
                   help="the plant the margins are read on: the bench preset (the controller's nominal) or "
                        "each case's own drawn plant")
    args = p.parse_args(argv)
    bad = [f for f in args.families if f not in FAMILIES]
    if bad:
        p.error(f"--families {bad}: each must be one of {list(FAMILIES)}")
    if not 0.0 <= args.max_line_v <= 10.0:
        p.error(f"--max-line-v = {args.max_line_v!r} must be in [0, 10] V")
    shortlist = args.shortlist if args.shortlist is not None else (8 if args.grid == "rich" else 0)
    if not 0 <= shortlist <= 64:
        p.error(f"--shortlist = {shortlist!r} must be in [0, 64]")
    floor = None
    if not args.no_margin_floor:
        floor = (MIN_GAIN_MARGIN_DB if args.min_gain_margin_db is None else args.min_gain_margin_db,
                 MIN_PHASE_MARGIN_DEG if args.min_phase_margin_deg is None else args.min_phase_margin_deg)
        try:
            check_floor(*floor)
        except ValueError as e:
            p.error(str(e))
    record = open_record(p, args, module="benchmarks.studies.family_headroom", argv=argv, seeds={"noise_seed": 0})
    CRITERION["key"] = args.criterion
    table = settings(wide=args.grid == "wide", rich=args.factors if args.grid == "rich" else None,
                     rich_gains=args.rich_gains)
    results = {"settings": table, "max_saturation": MAX_SATURATION, "max_line_v": args.max_line_v,
               "criterion": args.criterion, "shortlist": shortlist, "line_rule": args.line_rule, "margin_plant": args.margin_plant,
               "margin_floor": None if floor is None else {"gain_margin_db": floor[0], "phase_margin_deg": floor[1]},
               "decision_s": DECISION_S, "families": {}}
    cases = train = None
    results["suite"] = args.suite
    if args.variant and args.suite != "validation":
        p.error(f"--variant {args.variant!r} runs fresh draws, not a suite: drop --suite {args.suite!r}")
    if args.variant:
        if args.families != ["machining"]:
            p.error(f"--variant {args.variant!r} is a machining draw: give --families machining")
        if not 1 <= args.variant_n <= 64:
            p.error(f"--variant-n = {args.variant_n!r} must be in [1, 64]")
        if args.variant_seed in (HAND_TRAIN_SEED,):
            p.error(f"--variant-seed = {args.variant_seed!r} is the hand schedule's training seed")
        cases = variant_cases(args.variant, args.variant_seed, args.variant_n)
        train = variant_cases(args.variant, HAND_TRAIN_SEED, HAND_TRAIN_N)
        results.update(variant=args.variant, variant_seed=args.variant_seed, variant_n=args.variant_n)
    for fam in args.families:
        mine = cases if args.variant or args.suite == "validation" else suite_cases(fam, args.suite)
        results["families"][fam] = family_study(fam, table, args.max_line_v, floor, args.margin_plant, shortlist,
                                                args.line_rule, cases=mine, train=train)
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
