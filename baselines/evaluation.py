"""Run policies over a suite of contours and seeds, in one batch per policy; tables and files.

Each (contour, seed) is one stage of a ContouringTask (the environments' own task layer),
so the numbers are those of the env and of the core for the same run (a test checks it).
Metrics are reported in micrometres and volts, named as in reproduce.json, with what a
machinist reads: the path deviation (the two-sided distance of the traced and the programmed
path, um) and the command's largest line between 50 Hz and 2 kHz (V, Hz) of each run
(sim/trace_metrics.py), how often its gains start to move and when (gain_switches.py:
gain_switches, gain_moving_share, gain_first_moved, gain_switch_times_s), and the stability
margins of its gains' linearised axis loops on the run's plant (sim/margins.py:
gain_margin_db, phase_margin_deg and crossover_hz of the worst loop; for gains that move
during a run, the least over up to MARGIN_DECISIONS of its decisions, evenly spaced, frozen in
time). Each row also carries the case's feasibility on the plant (contour_gym.sim.feasibility): ``peak_feedforward_v``,
the worst-case drive voltage per axis the true plant needs to follow the reference, and
``feasible``, whether it stays within 90 % of u_max; ``evaluate`` warns of each infeasible case.
The default plant is the calibrated bench preset.
"""
import csv
import json
import os
import sys
from typing import Any, Callable, Dict, List, Sequence, Tuple

import numpy as np

from contour_gym.envs.options import build_task
from contour_gym.envs.family_suites import FAMILY_SUITES
from contour_gym.envs.options import EVALUATION_CASES
from contour_gym.envs.suites import paper_cases
from contour_gym.envs.task import ContouringTask
from contour_gym.kernels import layout as K
from contour_gym.sim.margins import axis_margins, margin_summary
from contour_gym.sim.metrics import mean_defined, report_metrics
from contour_gym.progress import Progress
from contour_gym.sim.batch import metric_contour
from contour_gym.validation import check_choice, check_range

from .gain_switches import switch_summary
from .policies import POLICY_NAMES, NamedPolicy, make_policy

#: evaluate's suites and the task suites each runs; "heldout" is another name for "test" (the
#: held-out suite, reported), "validation" is the suite that chooses models
SUITE_PARTS = {"paper": ("paper-cases",), "test": ("test",), "heldout": ("test",), "validation": ("validation",),
               "toolpath": ("toolpath-test",), "robustness": ("robustness",),
               "all": ("paper-cases", "test"), "validation-2": ("validation-2",),
               **{name: (name,) for name in FAMILY_SUITES}}
SUITE_LABELS = {"paper-cases": "paper", "test": "test", "heldout": "test", "validation": "validation",
                "toolpath-test": "toolpath", "robustness": "robustness", "validation-2": "validation-2",
                **{name: name for name in FAMILY_SUITES}}
#: the metrics a summary reports when every row of a policy and contour has them (a stopping run's)
OPTIONAL_KEYS = ("stop_overshoot_um", "settle_time_s", "settled")
PLANTS = ("ideal", "lab", "bench")
#: decisions of a run whose gain settings the margins are taken of (evenly spaced, the first and last in)
MARGIN_DECISIONS = 16
#: the gains' columns of the kernel's controller row, both axes (gamma has one)
GAIN_COLUMN_NAMES = ("gamma", "a", "a1", "b", "b1", "kappa", "kappa1", "mu", "mu1")
GAIN_COLUMNS = np.array([K.C_GAMMA, K.C_A, K.C_A + 1, K.C_B, K.C_B + 1, K.C_KAPPA, K.C_KAPPA + 1, K.C_MU,
                         K.C_MU + 1])
#: the plots' trajectory: one row in ten of the full-rate log (1 kHz)
PLOT_LOG_EVERY = 10


def deterministic_actions(named: NamedPolicy, n: int) -> Callable[[np.ndarray], np.ndarray]:
    """``act(obs)`` for ContouringTask.run_to_end: the policy's deterministic (n, entries) actions,
    for the n stages run from their starts together (one ``act`` per batch of runs). The policy's
    state (a recurrent agent's LSTM state, a history window: policies.AgentState) is carried from
    call to call, with episode_start True for every stage at the first call only; a policy
    without memory ignores both, and one whose predict takes no episode_start (a plain
    ``predict(obs, deterministic)``) is called as before, without them."""
    import inspect

    if "episode_start" not in inspect.signature(named.policy.predict).parameters:
        return lambda obs: np.asarray(named.policy.predict(obs, deterministic=True)[0], dtype=np.float64).reshape(n, -1)
    state: Any = None
    started = np.ones(n, dtype=bool)

    def act(obs: np.ndarray) -> np.ndarray:
        nonlocal state, started
        actions, state = named.policy.predict(obs, state=state, episode_start=started, deterministic=True)
        started = np.zeros(n, dtype=bool)
        return np.asarray(actions, dtype=np.float64).reshape(n, -1)

    return act


def run_seeded_draws(task: ContouringTask, act: Callable[[np.ndarray], np.ndarray],
                     first_seed: int) -> Dict[str, np.ndarray]:
    """Each stage i of ``task`` from seed first_seed + i run to its end under ``act``: per draw
    eps*_ave (um), saturation share, chatter (V) and cost per decision (the reward, negated)."""
    n = task.num_stages
    for i in range(n):
        task.reset_stage(i, first_seed + i)
    cost = task.run_to_end(act)
    metrics = [task.run_metrics(i) for i in range(n)]
    return {"eps": np.array([1e3 * m["contour_error_ave"] for m in metrics]),
            "sat": np.array([m["saturation_fraction"] for m in metrics]),
            "chatter": np.array([m["chatter"] for m in metrics]),
            "cost": cost / np.array([task.episode_steps(i) for i in range(n)])}




def run_suite(named: NamedPolicy, suite_part: str, plant: str, seeds: Sequence[int],
              record: bool = False, stop_time: float = 0.0,
              margin_decisions: int = MARGIN_DECISIONS) -> Tuple[List[Dict], List[Dict]]:
    """Rows {policy, suite, plant, contour, seed, metrics} and, with record, per-stage traces;
    ``stop_time`` > 0 (s) ends each run with a stop (FeedConfig); ``margin_decisions``: how many
    of a run's decisions its margins are read at (run_margins)."""
    n_cases = len(EVALUATION_CASES[suite_part]() if suite_part in EVALUATION_CASES else paper_cases())
    n = n_cases * len(seeds)
    stop = {"stop_time": stop_time} if stop_time > 0.0 else {}
    task = build_task(num_stages=n, suite=suite_part, plant=plant, controller=named.controller,
                      tuned_gains=named.tuned_gains, **stop, **dict(named.task_kwargs, trace_metrics=True))
    reset_infos = [task.reset_stage(i, int(seeds[i // n_cases])) for i in range(n)]
    base = task.batch.C[:, GAIN_COLUMNS].copy()  # the gains at rest, before each run's first decision
    gains_log: List[List[np.ndarray]] = [[] for _ in range(n)]
    settings: List[List] = [[] for _ in range(n)]  # the gains in force (C columns) at each decision
    # gain_rate: mean |change of ln gain| per decision and tuned gain (the task's own gain_change)
    rate_sum = np.zeros(n)
    decisions = np.zeros(n)

    def each_step(active):
        rate_sum[active] += task.gain_change[active] / task.gain_map.size
        decisions[active] += 1
        for i in np.flatnonzero(active):
            settings[i].append(task.batch.C[i, GAIN_COLUMNS].copy())
        if record:
            gains = task.gain_map.gains(task.last_action)
            for i in np.flatnonzero(active):
                gains_log[i].append(gains[i])

    # the env reward's cost (minus the return), summed over decisions
    cost = task.run_to_end(deterministic_actions(named, n), each_step)
    rows, traces = [], []
    for i in range(n):
        switches = switch_summary(np.array(settings[i]).reshape(-1, len(GAIN_COLUMNS)), base[i], task.decision_period)
        rows.append({"policy": named.name, "suite": SUITE_LABELS[suite_part],
                     "plant": plant, "contour": task.scenarios[i].name, "seed": int(seeds[i // n_cases]),
                     "metrics": dict(report_metrics(dict(task.episode_metrics(i), **run_margins(task, i, settings[i], margin_decisions))),
                                     gain_rate=float(rate_sum[i] / max(decisions[i], 1.0)),
                                     cost_per_step=float(cost[i] / task.episode_steps(i)), **switches),
                     "feasible": reset_infos[i]["feasible"],
                     "peak_feedforward_v": reset_infos[i]["peak_feedforward_v"]})
        if record:  # the plots' trajectory at 1 kHz, as before: the trace metrics took every sample
            traces.append({"log": task.trajectory(i)[::PLOT_LOG_EVERY], "gains": np.array(gains_log[i]),
                           "gain_names": task.gain_map.tuned, "gain_bounds": task.gain_map.bounds(),
                           # the path the contour error is measured against (a program's sharp path)
                           "contour": metric_contour(task.scenarios[i].contour),
                           "decision_period": task.decision_period,
                           "gain_switch_times_s": switches["gain_switch_times_s"]})
    return rows, traces


def run_margins(task: ContouringTask, index: int, settings: Sequence[np.ndarray],
                margin_decisions: int = MARGIN_DECISIONS) -> Dict[str, float]:
    """The margins (margin_summary) of a run's gain settings on its plant: of the one setting of
    fixed gains, or the least over up to ``margin_decisions`` of the decisions, evenly spaced (a
    moving agent's margins cost about 0.14 s a setting: fewer settings, a faster, coarser read)."""
    if not settings:
        settings = [task.batch.C[index, GAIN_COLUMNS].copy()]
    picks = np.unique(np.linspace(0, len(settings) - 1, min(len(settings), margin_decisions)).round().astype(int))
    distinct = {tuple(settings[k]) for k in picks}
    plant = task.scenarios[index].plant
    base = task.controller
    summaries = []
    for cols in distinct:
        g = dict(zip(GAIN_COLUMN_NAMES, cols))
        ctrl = base.replace(gamma=g["gamma"] if base.kind == "mf-ismc" else base.gamma, a=(g["a"], g["a1"]),
                            b=(g["b"], g["b1"]), kappa=(g["kappa"], g["kappa1"]), mu=(g["mu"], g["mu1"]))
        summaries.append(margin_summary(axis_margins(ctrl, plant)))
    worst = min(summaries, key=lambda m: m["phase_margin_deg"])
    return {"gain_margin_db": min(m["gain_margin_db"] for m in summaries),
            "phase_margin_deg": worst["phase_margin_deg"], "crossover_hz": worst["crossover_hz"]}


def infeasible_warnings(rows: List[Dict]) -> List[str]:
    """One warning line per (suite, plant, contour) whose rows are infeasible (over 90 % of u_max)."""
    lines, seen = [], set()
    for r in rows:
        key = (r["suite"], str(r["plant"]), r["contour"])
        if r.get("feasible", True) or key in seen:
            continue
        seen.add(key)
        peak = ", ".join(f"{v:.2f}" for v in r["peak_feedforward_v"])
        lines.append(f"warning: {r['suite']} case {r['contour']!r} is infeasible on the {r['plant']} plant: "
                     f"its peak feedforward ({peak}) V per axis exceeds 90 % of u_max, leaving the feedback "
                     "under 10 % of the drive (it may saturate whatever the gains); read its metrics with care")
    return lines


def evaluate(policies: Sequence[str], suite: str = "test", plant: str = "bench", seeds: int = 3,
             record: bool = False, show_progress: bool = False,
             stop_time: float = 0.0,
             margin_decisions: int = MARGIN_DECISIONS) -> Tuple[List[Dict], Dict[Tuple[str, str, int], Dict]]:
    """Every policy over every contour of the suite and seeds 0..seeds-1, on a plant preset
    ("bench" by default, "lab" or "ideal"). Prints a warning line (stderr) per infeasible case,
    and with show_progress a progress bar (stderr). ``stop_time`` > 0 (s) ends each run of a
    constant-feed suite with a stop, scored by its overshoot and settling time.
    ``margin_decisions`` (in [1, 64]): the decisions of a run whose gains its margins are read at."""
    check_choice("suite", suite, SUITE_PARTS)
    check_range("margin_decisions", margin_decisions, 1, 64)
    if suite in FAMILY_SUITES and plant != "bench":  # a family case's plant is drawn as changes from the bench
        raise ValueError(f"plant = {plant!r}: suite = {suite!r} draws its plants around the bench; the allowed "
                         f"plant is 'bench'")
    check_choice("plant", plant, PLANTS)
    if not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"seeds = {seeds!r} must be an integer >= 1")
    policies = list(policies)
    if not policies:
        raise ValueError("policies: give at least one policy (" + ", ".join(POLICY_NAMES) + ")")
    repeated = sorted({p for p in policies if policies.count(p) > 1}, key=policies.index)
    if repeated:  # each policy's rows are keyed by its name: a repeat would count its seeds twice
        raise ValueError(f"policy {repeated[0]!r} is given {policies.count(repeated[0])} times in --policy "
                         f"{' '.join(map(str, policies))}: name each policy once")
    named = [make_policy(p) for p in policies]
    rows, traces = [], {}
    bar = Progress(len(named) * len(SUITE_PARTS[suite]), "evaluate", enabled=show_progress)
    for pol in named:
        for part in SUITE_PARTS[suite]:
            bar.step(f"{pol.name} on {part}")
            r, t = run_suite(pol, part, plant, list(range(seeds)), record, stop_time, int(margin_decisions))
            rows += r
            for row, trace in zip(r, t):
                traces[(pol.name, row["contour"], row["seed"])] = trace
    bar.close()
    for line in infeasible_warnings(rows):
        print(line, file=sys.stderr)
    return rows, traces


AGGREGATE_KEYS = ("contour_error_ave_um", "contour_error_max_um", "contour_error_true_ave_um",
                  "contour_error_true_max_um", "tracking_rms_um", "tracking_rms_true_um", "chatter_v_per_sample",
                  "saturation_fraction", "u_peak_v", "gain_rate", "gain_switches", "gain_moving_share", "cost_per_step",
                  "path_deviation_max_um", "path_deviation_mean_um", "oscillation_v", "gain_margin_db",
                  "phase_margin_deg")


def policy_aggregates(rows: List[Dict]) -> List[Dict]:
    """Per policy: the mean of each metric over its contours and seeds, and the divergences."""
    out = []
    for policy in dict.fromkeys(r["policy"] for r in rows):
        sel = [r["metrics"] for r in rows if r["policy"] == policy]
        entry = {"policy": policy, "runs": len(sel), "diverged": int(sum(m["diverged"] for m in sel))}
        # a figure a row lacks (rows of an earlier version) or that a run does not have is left out
        entry.update({k: mean_defined(m.get(k) for m in sel) for k in AGGREGATE_KEYS})
        out.append(entry)
    return out


def paired_differences(rows: List[Dict], reference: str = "reference") -> List[Dict]:
    """Per policy and contour: mean and spread over seeds of (policy - reference) eps*_ave, eps*_max."""
    ref = {(r["contour"], r["seed"]): r["metrics"] for r in rows if r["policy"] == reference}
    out = []
    for policy in dict.fromkeys(r["policy"] for r in rows):
        if policy == reference:
            continue
        for contour in dict.fromkeys(r["contour"] for r in rows):
            sel = [r for r in rows if r["policy"] == policy and r["contour"] == contour and
                   (contour, r["seed"]) in ref]
            if not sel:
                continue
            diff = {k: np.array([r["metrics"][k] - ref[(contour, r["seed"])][k] for r in sel])
                    for k in ("contour_error_ave_um", "contour_error_max_um", "tracking_rms_um")}
            out.append({"policy": policy, "contour": contour, "seeds": len(sel),
                        **{f"{k}_diff_mean": float(v.mean()) for k, v in diff.items()},
                        **{f"{k}_diff_std": float(v.std(ddof=1)) if len(v) > 1 else 0.0 for k, v in diff.items()}})
    return out


def summary_table(rows: List[Dict]) -> List[Dict]:
    """Per policy and contour: the metrics' mean and std over seeds, and whether the case is feasible."""
    out = []
    keys = ("contour_error_ave_um", "contour_error_max_um", "contour_error_true_ave_um", "contour_error_true_max_um",
            "delta_max_um", "delta_ave_um", "tracking_rms_um", "tracking_rms_true_um", "effort_v", "chatter_v_per_sample",
            "saturation_fraction", "u_peak_v", "gain_rate", "gain_switches", "gain_moving_share", "cost_per_step",
            "path_deviation_max_um", "path_deviation_mean_um", "oscillation_v", "oscillation_hz", "gain_margin_db",
            "phase_margin_deg", "crossover_hz")
    keys += tuple(k for k in OPTIONAL_KEYS if rows and all(k in r["metrics"] for r in rows))
    for policy in dict.fromkeys(r["policy"] for r in rows):
        for contour in dict.fromkeys(r["contour"] for r in rows):
            picked = [r for r in rows if r["policy"] == policy and r["contour"] == contour]
            sel = [r["metrics"] for r in picked]
            if sel:
                entry = {"policy": policy, "contour": contour, "seeds": len(sel),
                         "diverged": sum(m["diverged"] for m in sel),
                         "feasible": all(r.get("feasible", True) for r in picked)}
                for k in keys:  # a figure a run does not have (None) is left out of its mean
                    v = np.array([m[k] for m in sel if m.get(k) is not None], dtype=float)
                    entry[k] = mean_defined(v)
                    entry[k + "_std"] = float(v.std(ddof=1)) if len(v) > 1 else 0.0
                out.append(entry)
    return out


def write_outputs(out_dir: str, rows: List[Dict], traces: Dict) -> None:
    """evaluate.json, evaluate.csv, paired_differences.csv and the plots, written whole into
    ``out_dir`` (a new folder, or one replaced only once the new one is complete: no file of
    an earlier evaluation stays beside the new ones)."""
    from contour_gym.output_folder import whole_folder

    with whole_folder(out_dir, "evaluate") as tmp:
        _write_outputs(tmp, rows, traces)


def _write_outputs(out_dir: str, rows: List[Dict], traces: Dict) -> None:
    with open(os.path.join(out_dir, "evaluate.json"), "w") as fh:
        json.dump(rows, fh, indent=1)
    table = summary_table(rows)
    with open(os.path.join(out_dir, "evaluate.csv"), "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    diffs = paired_differences(rows)
    if diffs:
        with open(os.path.join(out_dir, "paired_differences.csv"), "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(diffs[0]))
            writer.writeheader()
            writer.writerows(diffs)
    robust = [r for r in rows if r["suite"] == "robustness"]
    if robust:
        from .robustness import robustness_table

        table = robustness_table(robust)
        with open(os.path.join(out_dir, "robustness.csv"), "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(table[0]))
            writer.writeheader()
            writer.writerows(table)
    if traces:
        from .plots import plot_evaluation

        plot_evaluation(out_dir, traces)


def print_summary(rows: List[Dict]) -> None:
    table = summary_table(rows)
    cols = ("policy", "contour", "contour_error_ave_um", "contour_error_max_um", "contour_error_true_ave_um",
            "tracking_rms_um", "path_deviation_max_um", "oscillation_v", "oscillation_hz", "chatter_v_per_sample",
            "saturation_fraction", "u_peak_v", "phase_margin_deg", "diverged", "feasible")
    cells = [[(f"{r[c]:.4g}" + (f" +- {r[c + '_std']:.2g}" if c + "_std" in r and r["seeds"] > 1 else ""))
              if isinstance(r[c], float) else str(r[c]) for c in cols] for r in table]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    print("  ".join(c.ljust(w) for c, w in zip(cols, widths)))
    for row in cells:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths)))
    for d in paired_differences(rows):
        print(f"{d['policy']} - reference on {d['contour']}: eps*_ave {d['contour_error_ave_um_diff_mean']:+.3g} "
              f"+- {d['contour_error_ave_um_diff_std']:.2g} um over {d['seeds']} seeds")
    print("\nPer policy, mean over contours and seeds (um, V; margins in dB, deg):")
    for a in policy_aggregates(rows):
        f = {k: ("-" if v is None else v) for k, v in a.items()}  # a figure no run had reads "-"
        print(f"  {a['policy']:14s} eps*_ave {a['contour_error_ave_um']:8.3f} (true {a['contour_error_true_ave_um']:8.3f})  "
              f"eps*_max {a['contour_error_max_um']:8.2f} (true {a['contour_error_true_max_um']:8.2f})  "
              f"tracking RMS {a['tracking_rms_um']:8.2f}  "
              f"path deviation {_num(f['path_deviation_max_um'], '8.2f')} (mean {_num(f['path_deviation_mean_um'], '.3f')})  "
              f"line {_num(f['oscillation_v'], '.3f')} V  chatter {a['chatter_v_per_sample']:6.3f} V/sample  "
              f"saturation {100 * a['saturation_fraction']:5.2f} %  "
              f"margins {_num(f['gain_margin_db'], '.1f')} dB {_num(f['phase_margin_deg'], '.1f')} deg  "
              f"gain rate {a['gain_rate']:.3f}  switches {_num(f['gain_switches'], '.1f')}  cost/step {a['cost_per_step']:.4f}  "
              f"diverged {a['diverged']}/{a['runs']}")
    if any(r["suite"] == "robustness" for r in rows):
        from .robustness import print_robustness

        print_robustness([r for r in rows if r["suite"] == "robustness"])


def _num(x: object, spec: str) -> str:
    return format(x, spec) if isinstance(x, float) else str(x)
