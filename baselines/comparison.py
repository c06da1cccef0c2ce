"""Trained agents against tuned fixed gains, the paper's gains, VG-CCC and ISMC, with rliable:
the comparison table the results pages show (benchmarks/results/*/comparison_SUITE.{json,md}).

    python -m benchmarks.studies.agents_vs_baselines --runs RUNS_DIR --tuned TUNED.json --out DIR
        [--suite test] [--seeds 3] [--reps 2000] [--results benchmarks/results] [--force]
        [--fixed NAME=GAINS.json ...]

(benchmarks/studies/agents_vs_baselines.py is this module's command line.)

RUNS_DIR holds `contour-gym train` folders named CONFIG_sSEED (e.g. res_sac_s0, cen_ppo_s4):
the runs of one configuration share CONFIG. Every policy runs the suite (test: held out,
for the report; validation: for choosing a configuration) on the bench preset for
evaluation seeds 0..seeds-1.

Per configuration: eps*_ave normalised per case by the tuned gains' mean on that case,
aggregated over runs (one per training seed; a fixed policy counts its evaluation seeds as
runs) with rliable: the interquartile mean (IQM) and its 95 % stratified-bootstrap interval,
and the probability of improvement over the tuned gains, P(eps*_ave < tuned's), with its
interval. Beside them the means of the acceptability metrics (eps*_max, the true
position's errors, tracking RMS, chatter, saturation, gain-change rate, the reward's cost
per step), whether chatter and saturation are no worse than the tuned gains' (a claim of
"better" needs both), the tracking RMS against the paper's gains', and the budget
(training minutes on one core, summed over runs; the tuner's trials for configurations
that start from the tuned gains).

--fixed adds rows for other fixed gains (a file in the tuner's shape, e.g. the centres that
baselines.validation_centre writes): the same fixed-from-the-first-sample policy as the tuned gains.
An agent whose box is centred on such gains is then measured against its own centre, so the
table tells what the learning added from what the choice of centre did.

Writes the folder DIR whole: comparison.json, comparison.md, performance_profile.png and
meta.json (baselines.study_record: the command, commit, versions, seeds and the hashes of the
tuned gains, the --fixed files and every run's config, status and model); a standing DIR is
refused unless --force. With --results, each run's summary (config, status, evaluation
history; not the model) under RESULTS/runs/NAME/ and the table and plot under
RESULTS/comparison_SUITE.{json,md}, RESULTS/performance_profile_SUITE.png and the meta.json
as RESULTS/comparison_SUITE_meta.json, so the table can be rebuilt without the models. A
RESULTS folder that already holds that suite's table is refused unless --force; every file
is written whole.
"""
import argparse
import glob
import inspect
import json
import os
import re
import shutil
from collections import defaultdict
from typing import Any, Collection, Dict, List, Optional, Sequence, Tuple

import numpy as np

from baselines.evaluation import AGGREGATE_KEYS, SUITE_PARTS, evaluate, policy_aggregates
from baselines.statistics import error_profiles, interval_estimates, score_matrix
from baselines.study_record import open_record
from contour_gym.sim.metrics import mean_defined
from contour_gym.output_folder import write_file_whole

MODULE = "benchmarks.studies.agents_vs_baselines"
FIXED = ("reference", "vg-ccc", "ismc")
#: the files of a run folder the table depends on (hashed into meta.json)
RUN_INPUTS = ("config.json", "status.json", "best_model.zip", "best_vecnormalize.pkl", "eval/evaluations.npz")
RUN_NAME = re.compile(r"^(?P<config>[a-z0-9_]+?)_s(?P<seed>\d+)$")


def find_runs(runs_dir: str) -> Dict[str, List[str]]:
    """{config: [run folder, ...]} of the finished runs (a status.json) named CONFIG_sSEED."""
    groups = defaultdict(list)
    for d in sorted(glob.glob(os.path.join(runs_dir, "*"))):
        m = RUN_NAME.match(os.path.basename(d))
        if m and os.path.isfile(os.path.join(d, "status.json")) and os.path.isfile(os.path.join(d, "best_model.zip")):
            groups[m.group("config")].append(d)
    return dict(groups)


def run_summary(run_dir: str) -> Dict[str, Any]:
    """config, status and the evaluation history of a run (what rebuilds the table)."""
    out = {}
    for name in ("config", "status"):
        with open(os.path.join(run_dir, f"{name}.json")) as fh:
            out[name] = json.load(fh)
    path = os.path.join(run_dir, "eval", "evaluations.npz")
    if os.path.isfile(path):
        data = np.load(path)
        out["evaluations"] = {"timesteps": data["timesteps"].tolist(),
                              "mean_reward": data["results"].mean(axis=1).tolist()}
    return out


def build_table(rows: List[Dict], groups: Dict[str, List[str]], tuned_info: Dict[str, Any], reps: int, suite: str,
                fixed_files: Optional[Dict[str, str]] = None) -> Tuple[List[Dict], Dict[str, np.ndarray]]:
    """The comparison entries and the score matrices behind them; ``fixed_files`` {row name:
    gains file} adds fixed-gain rows beside the tuned gains."""
    policy_of = {g: [f"agent:{d}" for d in runs] for g, runs in groups.items()}
    policy_of.update({"tuned": ["tuned:" + tuned_info["path"]]}, **{f: [f] for f in FIXED})
    policy_of.update({name: ["tuned:" + path] for name, path in (fixed_files or {}).items()})
    cases = sorted({r["contour"] for r in rows})
    tuned_policy = policy_of["tuned"][0]
    scores = {g: score_matrix(rows, pols, "contour_error_ave_um", tuned_policy, cases)[0] for g, pols in policy_of.items()}
    estimates = interval_estimates(scores, "tuned", reps=reps)
    means = {a["policy"]: a for a in policy_aggregates(rows)}
    table = []
    for g, pols in policy_of.items():
        entry = {"policy": g, "suite": suite, **estimates[g]}
        for k in AGGREGATE_KEYS:  # None where no run of the group has the figure
            entry[k] = mean_defined(means[p][k] for p in pols)
        entry["diverged"] = int(sum(means[p]["diverged"] for p in pols))
        if g in groups:
            summaries = [run_summary(d) for d in groups[g]]
            entry["train_minutes"] = float(sum(s["status"].get("train_minutes", float("nan")) for s in summaries))
            entry["timesteps_mean"] = float(np.mean([s["status"]["num_timesteps"] for s in summaries]))
            centred_on_tuned = "controller" in (summaries[0]["config"].get("env_kwargs") or {})
            entry["tuner_trials"] = tuned_info["trials"] if centred_on_tuned else 0
            entry["algo"] = summaries[0]["config"]["algo"]
        else:
            entry["train_minutes"] = 0.0
            entry["tuner_trials"] = tuned_info["trials"] if g == "tuned" else 0
        table.append(entry)
    tuned = next(t for t in table if t["policy"] == "tuned")
    ref = next(t for t in table if t["policy"] == "reference")
    for t in table:
        t["smoothness_no_worse_than_tuned"] = bool(t["chatter_v_per_sample"] <= tuned["chatter_v_per_sample"] and
                                                  t["saturation_fraction"] <= tuned["saturation_fraction"])
        t["better_than_tuned"] = bool(t["policy"] != "tuned" and t["iqm_high"] < 1.0 and
                                      t["smoothness_no_worse_than_tuned"])
        t["tracking_vs_reference_pct"] = 100.0 * (t["tracking_rms_um"] / ref["tracking_rms_um"] - 1.0)
    return sorted(table, key=lambda t: t["iqm"]), scores


def markdown(table: List[Dict], suite: str, seeds: int) -> str:
    lines = [f"Suite: {suite}, bench preset, evaluation seeds 0..{seeds - 1}. IQM of eps*_ave / tuned gains' per "
             "case, 95 % stratified-bootstrap interval; P(better) = probability that a run's eps*_ave on a case is "
             "below the tuned gains'.", "",
             "| policy | runs | IQM eps*_ave / tuned [95 % CI] | P(better than tuned) | eps*_ave (um) | eps*_max (um) "
             "| true eps*_ave / max (um) | tracking RMS (um) | vs paper's tracking | chatter (V/sample) | saturation "
             "| gain rate | cost/step | smooth as tuned | budget |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for t in table:
        p = (f"{t['p_improvement']:.2f} [{t['p_improvement_low']:.2f}, {t['p_improvement_high']:.2f}]"
             if "p_improvement" in t else "-")
        budget = []
        if t["tuner_trials"]:
            budget.append(f"{t['tuner_trials']} tuner trials")
        if t["train_minutes"]:
            budget.append(f"{t['train_minutes']:.0f} min training")
        lines.append(
            f"| {t['policy']} | {t['runs']} | {t['iqm']:.3f} [{t['iqm_low']:.3f}, {t['iqm_high']:.3f}] | {p} "
            f"| {t['contour_error_ave_um']:.3f} | {t['contour_error_max_um']:.2f} "
            f"| {t['contour_error_true_ave_um']:.3f} / {t['contour_error_true_max_um']:.2f} "
            f"| {t['tracking_rms_um']:.2f} | {t['tracking_vs_reference_pct']:+.0f} % | {t['chatter_v_per_sample']:.3f} "
            f"| {100 * t['saturation_fraction']:.2f} % | {t['gain_rate']:.4f} | {t['cost_per_step']:.4f} "
            f"| {'yes' if t['smoothness_no_worse_than_tuned'] else 'no'} | {', '.join(budget) or '-'} |")
    return "\n".join(lines)


def plot_profiles(scores: Dict[str, np.ndarray], path: str, suite: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    taus = np.geomspace(0.1, 30.0, 120)
    profiles = error_profiles(scores, taus, reps=500)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, (prof, (low, high)) in sorted(profiles.items(), key=lambda kv: -float(np.mean(kv[1][0]))):
        line, = ax.plot(taus, prof, drawstyle="steps-post", label=f"{name} ({scores[name].shape[0]} runs)")
        ax.fill_between(taus, low, high, color=line.get_color(), alpha=0.15, step="post")
    ax.axvline(1.0, color="0.5", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(FixedLocator([0.1, 0.2, 0.5, 1, 2, 5, 10, 20]))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("tau: eps*_ave / tuned gains' eps*_ave on the same case")
    ax.set_ylabel("share of (run, case) below tau")
    ax.set_title(f"Performance profile: {suite} suite, bench, 95 % bootstrap bands", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _default(function, name: str):
    return inspect.signature(function).parameters[name].default


def parse_fixed(parser: argparse.ArgumentParser, specs: Sequence[str], taken: Collection[str]) -> Dict[str, str]:
    """{row name: gains file} of the --fixed NAME=PATH arguments, checked before anything runs."""
    from baselines.policies import load_tuned_gains

    out = {}
    for spec in specs:
        name, sep, path = spec.partition("=")
        if not sep or not re.fullmatch(r"[a-z0-9_-]+", name):
            parser.error(f"--fixed {spec!r} must be NAME=GAINS.json, NAME of a-z, 0-9, _ and -")
        if name in taken or name in out:
            parser.error(f"--fixed {spec!r}: the row name {name!r} is taken")
        try:
            load_tuned_gains(path)
        except ValueError as exc:
            parser.error(f"--fixed {spec!r}: {exc}")
        out[name] = path
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", required=True)
    p.add_argument("--tuned", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--suite", default="test", choices=["test", "validation"])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--reps", type=int, default=2000)
    p.add_argument("--results", default=None, help="also keep the run summaries and the table here")
    p.add_argument("--force", action="store_true",
                   help="replace a standing --out folder and a --results folder's table of the suite")
    p.add_argument("--fixed", action="append", default=[], metavar="NAME=GAINS.json",
                   help="another fixed-gain row (repeatable)")
    args = p.parse_args(argv)
    if args.seeds < 1 or args.reps < 100:
        p.error(f"--seeds {args.seeds} must be >= 1 and --reps {args.reps} >= 100")
    if args.results and os.path.isfile(os.path.join(args.results, f"comparison_{args.suite}.json")) and not args.force:
        p.error(f"--results {args.results!r} already holds a {args.suite} comparison; give another folder or --force")
    if not os.path.isfile(args.tuned):
        p.error(f"--tuned {args.tuned!r} is not a file")
    groups = find_runs(args.runs)
    if not groups:
        p.error(f"--runs {args.runs!r} holds no finished run folders named CONFIG_sSEED")
    fixed_files = parse_fixed(p, args.fixed, set(groups) | {"tuned", *FIXED})
    assert args.suite in SUITE_PARTS
    inputs = [args.tuned, *fixed_files.values()]
    inputs += [os.path.join(d, f) for runs in groups.values() for d in runs for f in RUN_INPUTS
               if os.path.isfile(os.path.join(d, f))]
    record = open_record(p, args, module=MODULE, argv=argv, inputs=inputs,
                         seeds={"evaluation_seeds": list(range(args.seeds)),
                                "interval_bootstrap_seed": _default(interval_estimates, "seed"),
                                "improvement_bootstrap_seed": _default(interval_estimates, "seed") + 1,
                                "profile_bootstrap_seed": _default(error_profiles, "seed")})
    with open(args.tuned) as fh:
        tuned_info = dict(json.load(fh), path=args.tuned)
    policies = [f"agent:{d}" for runs in groups.values() for d in runs] + [f"tuned:{args.tuned}", *FIXED]
    policies += [f"tuned:{path}" for path in fixed_files.values()]
    rows, _ = evaluate(policies, suite=args.suite, plant="bench", seeds=args.seeds, show_progress=True)
    table, scores = build_table(rows, groups, tuned_info, args.reps, args.suite, fixed_files)
    text = markdown(table, args.suite, args.seeds)
    record.add_file("performance_profile.png", lambda path: plot_profiles(scores, path, args.suite))
    result = {"suite": args.suite, "seeds": args.seeds, "reps": args.reps, "table": table,
              "scores": {k: v.tolist() for k, v in scores.items()}, "rows": rows,
              "runs": {g: [os.path.basename(d) for d in runs] for g, runs in groups.items()},
              "tuned": {k: tuned_info[k] for k in ("gains", "trials") if k in tuned_info}}
    record.add_text("comparison.json", json.dumps(result, indent=1))
    record.add_text("comparison.md", text + "\n")
    record.write()
    if args.results:
        for runs in groups.values():
            for d in runs:
                dest = os.path.join(args.results, "runs", os.path.basename(d))
                os.makedirs(dest, exist_ok=True)
                write_file_whole(os.path.join(dest, "summary.json"), json.dumps(run_summary(d), indent=1))
        write_file_whole(os.path.join(args.results, f"comparison_{args.suite}.json"),
                    json.dumps({k: v for k, v in result.items() if k != "rows"}, indent=1))
        write_file_whole(os.path.join(args.results, f"comparison_{args.suite}.md"), text + "\n")
        shutil.copyfile(os.path.join(args.out, "performance_profile.png"),
                        os.path.join(args.results, f"performance_profile_{args.suite}.png"))
        with open(os.path.join(args.out, "meta.json")) as fh:
            write_file_whole(os.path.join(args.results, f"comparison_{args.suite}_meta.json"), fh.read())
    print(text)
    return 0
