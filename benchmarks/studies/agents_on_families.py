"""Trained agents on a scenario family's suite, against the family's tuned gains, the headroom
oracles and their own freeze-after-first ablation: round 10's table (docs/results/10-agents-that-move.md).

    python -m benchmarks.studies.agents_on_families --runs RUNS_DIR --suite SUITE --tuned GAINS.json
        --out DIR [--configs NAME ...] [--frozen [NAME ...]] [--headroom DIR] [--seeds 3] [--reps 2000]
        [--margin-decisions 16] [--force]

RUNS_DIR holds `contour-gym train` folders named CONFIG_sSEED (the runs of one configuration
share CONFIG). Every run is evaluated on SUITE (a family's `-val` or `-test` suite, `test`,
`robustness`, ...) on the bench for evaluation seeds 0..seeds-1, beside the fixed gains GAINS.json
(`tuned:`); with --frozen also as `frozen:RUN` (its gains frozen after its first decision).
With --headroom, a family_headroom folder run on the same suite, its per-case oracles (best
per-run preset, hindsight two-class schedule, hand-written schedule; one noise seed) are rows too.

Per run: its score, each case's eps*_ave over the tuned gains' mean on that case, the IQM over
seeds x cases, and whether it is eligible under round 10's rule (no divergence, saturation at most
MAX_SATURATION on every case, the command's line at most MAX_LINE_V on every case).
Per configuration (and per frozen configuration, oracle and fixed row): the IQM over runs x cases
(a run's cases averaged over evaluation seeds; a single fixed row counts its seeds as runs) with
its 95 % stratified-bootstrap interval (rliable), against each reference the rows allow (tuned,
each oracle, and a configuration's own frozen ablation), beside the means of eps*_max, tracking,
the largest line and saturation, and the gain-switch counts when the evaluation reports them.
On a validation suite the rule's choice is applied and written (`selection`): the configuration
with the lowest median run score over its eligible runs (at least MIN_ELIGIBLE of them), a tie
within TIE of the best going to the smaller training core-minutes, and its best run.

--margin-decisions: the decisions of a run whose gains its margins are read at (evaluate's
MARGIN_DECISIONS by default; the margins of a moving agent's 16 settings cost about 2 s a run,
most of an evaluation, and the selection rule does not read them).
Writes DIR/agents.json, DIR/agents.md and meta.json (baselines.study_record); a standing DIR is
refused unless --force.
"""
import argparse
import json
import os
import sys
from collections import defaultdict
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from baselines.comparison import find_runs
from baselines.leaderboard import ORACLES, oracle_rows
from baselines.statistics import interval_estimates, score_matrix
from baselines.study_record import add_out_arguments, open_record

MODULE = "benchmarks.studies.agents_on_families"
KEY = "contour_error_ave_um"
TUNED = "tuned gains"
HAND = "hand-written schedule"  # the label baselines.leaderboard.oracle_rows gives the hand rule's rows
FROZEN = " (frozen after first)"
MAX_SATURATION = 0.01
MAX_LINE_V = 0.15
MIN_ELIGIBLE = 3
TIE = 0.01


def eligible(metrics: Sequence[Dict]) -> Dict[str, Any]:
    """Round 10's eligibility of a run from its rows' metrics: why not, or ok."""
    why = []
    if any(m.get("diverged") for m in metrics):
        why.append("diverged")
    sat = max(m["saturation_fraction"] for m in metrics)
    if sat > MAX_SATURATION:
        why.append(f"saturation {sat:.3g} > {MAX_SATURATION}")
    line = max((m.get("oscillation_v") or 0.0) for m in metrics)
    if line > MAX_LINE_V:
        why.append(f"line {line:.3g} V > {MAX_LINE_V} V")
    return {"eligible": not why, "why_not": why, "saturation_max": sat, "line_v_max": line}


def run_scores(rows: List[Dict], runs: Dict[str, List[str]]) -> Dict[str, Dict[str, Any]]:
    """{run name: score (IQM of eps*_ave / tuned's over seeds x cases), eligibility, means}."""
    from baselines.statistics import iqm

    out = {}
    for config, dirs in runs.items():
        for d in dirs:
            spec = f"agent:{d}"
            mine = [r for r in rows if r["policy"] == spec]
            scores, _ = score_matrix(rows, [spec], KEY, TUNED)
            out[os.path.basename(d)] = dict(eligible([r["metrics"] for r in mine]), config=config, score=iqm(scores),
                                            eps_ave_um=float(np.mean([r["metrics"][KEY] for r in mine])),
                                            training_minutes=training_minutes(d))
    return out


def training_minutes(run_dir: str) -> Optional[float]:
    """The run's training minutes (status.json), None if it does not say."""
    try:
        with open(os.path.join(run_dir, "status.json")) as fh:
            return json.load(fh).get("train_minutes")
    except (OSError, ValueError):
        return None


def select(per_run: Dict[str, Dict[str, Any]]) -> Dict[str, Any]:
    """Round 10's rule (module docstring) on validation scores."""
    by = defaultdict(list)
    for name, r in per_run.items():
        by[r["config"]].append((name, r))
    medians = {}
    for config, rs in by.items():
        ok = [r["score"] for _, r in rs if r["eligible"]]
        if len(ok) >= MIN_ELIGIBLE:
            medians[config] = float(np.median(ok))
    if not medians:
        return {"chosen": None, "medians": medians, "why": f"no configuration has {MIN_ELIGIBLE} eligible runs"}
    best = min(medians.values())
    tied = [c for c, m in medians.items() if m <= best * (1.0 + TIE)]

    def cost(config: str) -> float:
        return sum(r["training_minutes"] or 0.0 for _, r in by[config])
    chosen = min(tied, key=lambda c: (cost(c), medians[c]))
    runs = [(n, r) for n, r in by[chosen] if r["eligible"]]
    return {"chosen": chosen, "medians": medians, "tied_within": tied,
            "best_run": min(runs, key=lambda nr: nr[1]["score"])[0]}


def group_table(rows: List[Dict], groups: Dict[str, List[str]], references: Sequence[str],
                reps: int) -> Dict[str, Dict[str, Any]]:
    """Per group of policies (a configuration's runs, a fixed row, an oracle): the IQM against
    each reference with its interval, and the means of the acceptability metrics."""
    out: Dict[str, Dict[str, Any]] = {name: {"against": {}} for name in groups}
    cases = sorted({r["contour"] for r in rows if r["policy"] == TUNED})
    for ref in references:
        ref_policies = groups[ref]
        ref_label = ref_policies[0] if len(ref_policies) == 1 else None
        if ref_label is None:  # a configuration as the reference: the mean of its runs per case
            rows_ref = [dict(r, policy=ref) for r in rows if r["policy"] in ref_policies]
            pool, label = rows + rows_ref, ref
        else:
            pool, label = rows, ref_label
        scores = {name: score_matrix(pool, pols, KEY, label, cases)[0] for name, pols in groups.items()}
        stats = interval_estimates(scores, ref, reps=reps, improvement=False)
        for name in groups:
            out[name]["against"][ref] = {k: v for k, v in stats[name].items() if not k.startswith("p_improvement")}
    for name, pols in groups.items():
        mine = [r["metrics"] for r in rows if r["policy"] in pols]
        entry = out[name]
        entry.update(runs=len(pols), eps_ave_um=float(np.mean([m[KEY] for m in mine])),
                     eps_max_um=float(np.mean([m["contour_error_max_um"] for m in mine])),
                     oscillation_v=float(np.max([m.get("oscillation_v") or 0.0 for m in mine])),
                     saturation=float(np.max([m["saturation_fraction"] for m in mine])))
        if all("tracking_rms_um" in m for m in mine):
            entry["tracking_rms_um"] = float(np.mean([m["tracking_rms_um"] for m in mine]))
        if all("gain_switches" in m for m in mine):
            entry["gain_switches"] = float(np.mean([m["gain_switches"] for m in mine]))
            entry["gain_moving_share"] = float(np.mean([m["gain_moving_share"] for m in mine]))
    return out


def markdown(result: Dict[str, Any]) -> str:
    refs = result["references"]
    lines = [f"# Agents on {result['suite']} (bench, {result['seeds']} evaluation seeds)", "",
             "Generated by `python -m " + MODULE + "` (do not edit by hand). Score: eps*_ave per case over the "
             "reference's mean on that case; IQM over runs x cases with its 95 % stratified-bootstrap interval.", "",
             "| row | runs | " + " | ".join(f"IQM vs {r} [95 % CI]" for r in refs) +
             " | eps*_ave um | eps*_max um | line V | saturation | switches | moving share |",
             "|---|---|" + "---|" * len(refs) + "---|---|---|---|---|---|"]
    for name, e in sorted(result["table"].items(), key=lambda kv: kv[1]["against"][TUNED]["iqm"]):
        cells = [f"{e['against'][r]['iqm']:.3f} [{e['against'][r]['iqm_low']:.3f}, {e['against'][r]['iqm_high']:.3f}]"
                 for r in refs]
        sw = f"{e['gain_switches']:.1f} | {e['gain_moving_share']:.2f}" if "gain_switches" in e else "- | -"
        lines.append(f"| {name} | {e['runs']} | " + " | ".join(cells) +
                     f" | {e['eps_ave_um']:.3g} | {e['eps_max_um']:.3g} | {e['oscillation_v']:.3g} | "
                     f"{e['saturation']:.2g} | {sw} |")
    own = {n: e["against_own_agent"] for n, e in result["table"].items() if "against_own_agent" in e}
    if own:
        lines += ["", "## Frozen after the first decision, against the same agents moving", "",
                  "| row | IQM vs its own agent [95 % CI] |", "|---|---|"]
        lines += [f"| {n} | {v['iqm']:.3f} [{v['iqm_low']:.3f}, {v['iqm_high']:.3f}] |" for n, v in own.items()]
    lines += ["", "## Runs", "", "| run | score (IQM vs tuned) | eligible | eps*_ave um | training min |",
              "|---|---|---|---|---|"]
    for name, r in sorted(result["per_run"].items()):
        ok = "yes" if r["eligible"] else "no: " + "; ".join(r["why_not"])
        tm = "-" if r["training_minutes"] is None else f"{r['training_minutes']:.1f}"
        lines.append(f"| {name} | {r['score']:.3f} | {ok} | {r['eps_ave_um']:.3g} | {tm} |")
    sel = result.get("selection")
    if sel:
        lines += ["", "## The selection rule's choice", "",
                  f"Chosen: **{sel['chosen']}**" + (f", best run {sel['best_run']}" if sel.get("best_run") else "") +
                  (f" ({sel['why']})" if sel.get("why") else "") + ". Medians of eligible run scores: " +
                  ", ".join(f"{c} {m:.3f}" for c, m in sorted(sel["medians"].items(), key=lambda kv: kv[1])) + "."]
    return "\n".join(lines) + "\n"


def main(argv: Optional[Sequence[str]] = None) -> int:
    from baselines.evaluation import SUITE_PARTS, evaluate
    from baselines.policies import load_tuned_gains

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", required=True, help="a folder of CONFIG_sSEED training runs")
    p.add_argument("--suite", required=True, help="the suite every policy runs (evaluate's --suite)")
    p.add_argument("--tuned", required=True, help="the fixed gains every score is normalised by (tuner JSON)")
    p.add_argument("--configs", nargs="+", default=None, help="only these configurations of --runs")
    p.add_argument("--frozen", nargs="*", default=None, metavar="NAME",
                   help="also each run frozen after its first decision (of these configurations; none named: all)")
    p.add_argument("--headroom", default=None, help="a family_headroom folder run on the same suite: its oracles")
    p.add_argument("--seeds", type=int, default=3, help="evaluation seeds, in [1, 20]")
    p.add_argument("--reps", type=int, default=2000, help="bootstrap repetitions, in [100, 50000]")
    p.add_argument("--margin-decisions", type=int, default=None,
                   help="the decisions of a run its margins are read at, in [1, 64] (default evaluate's 16)")
    add_out_arguments(p)
    args = p.parse_args(argv)
    if args.margin_decisions is not None and not 1 <= args.margin_decisions <= 64:
        p.error(f"--margin-decisions = {args.margin_decisions!r} must be in [1, 64]")
    if args.suite not in SUITE_PARTS:
        p.error(f"--suite {args.suite!r} must be one of {sorted(SUITE_PARTS)}")
    if not 1 <= args.seeds <= 20:
        p.error(f"--seeds = {args.seeds!r} must be in [1, 20]")
    if not 100 <= args.reps <= 50000:
        p.error(f"--reps = {args.reps!r} must be in [100, 50000]")
    try:
        load_tuned_gains(args.tuned)
    except ValueError as exc:
        p.error(f"--tuned: {exc}")
    groups = find_runs(args.runs)
    if args.configs:
        absent = [c for c in args.configs if c not in groups]
        if absent:
            p.error(f"--configs {absent}: --runs {args.runs!r} holds runs of {sorted(groups)}")
        groups = {c: groups[c] for c in args.configs}
    if not groups:
        p.error(f"--runs {args.runs!r} holds no finished run folders named CONFIG_sSEED")
    headroom = family = None
    if args.headroom:
        source = os.path.join(args.headroom, "family_headroom.json")
        if not os.path.isfile(source):
            p.error(f"--headroom {args.headroom!r} holds no family_headroom.json")
        with open(source, encoding="utf-8") as fh:
            headroom = json.load(fh)
        family = next((f for f in headroom["families"] if args.suite.startswith(f + "-")), None)
        wanted = "test" if args.suite.endswith("-test") else "validation"
        if family is None or headroom.get("suite", "validation") != wanted:
            p.error(f"--headroom {args.headroom!r} ran the {headroom.get('suite', 'validation')} suites of "
                    f"{sorted(headroom['families'])}, not --suite {args.suite!r}")
    inputs = [args.tuned] + ([os.path.join(args.headroom, "family_headroom.json")] if args.headroom else [])
    inputs += [os.path.join(d, "config.json") for ds in groups.values() for d in ds]
    record = open_record(p, args, module=MODULE, argv=argv, inputs=inputs,
                         seeds={"evaluation_seeds": list(range(args.seeds)),
                                "interval_bootstrap_seed": 0})
    names = {f"tuned:{args.tuned}": TUNED}
    specs = [f"agent:{d}" for ds in groups.values() for d in ds]
    frozen = [] if args.frozen is None else (args.frozen or list(groups))
    absent = [c for c in frozen if c not in groups]
    if absent:
        p.error(f"--frozen {absent}: the configurations run are {sorted(groups)}")
    specs += [f"frozen:{d}" for c in frozen for d in groups[c]]
    margins = {} if args.margin_decisions is None else {"margin_decisions": args.margin_decisions}
    rows, _ = evaluate(specs + list(names), suite=args.suite, seeds=args.seeds, show_progress=True, **margins)
    rows = [dict(r, policy=names.get(r["policy"], r["policy"])) for r in rows]
    if headroom is not None:
        rows += oracle_rows(headroom, family)
    table_groups: Dict[str, List[str]] = {TUNED: [TUNED]}
    references = [TUNED]
    if headroom is not None:
        labels = sorted({r["policy"] for r in rows if r["policy"] in ORACLES or r["policy"] == HAND})
        table_groups.update({lab: [lab] for lab in labels})
        references += labels
    for config, ds in groups.items():
        table_groups[config] = [f"agent:{d}" for d in ds]
        if config in frozen:
            table_groups[config + FROZEN] = [f"frozen:{d}" for d in ds]
    table = group_table(rows, table_groups, references, args.reps)
    if frozen:  # each frozen configuration against its own moving agent
        for config in frozen:
            pair = {config: table_groups[config], config + FROZEN: table_groups[config + FROZEN]}
            vs = group_table([r for r in rows if r["policy"] in sum(pair.values(), []) or r["policy"] == TUNED],
                             dict(pair, **{TUNED: [TUNED]}), [config], args.reps)
            table[config + FROZEN]["against_own_agent"] = vs[config + FROZEN]["against"][config]
    per_run = run_scores(rows, groups)
    result = {"suite": args.suite, "seeds": args.seeds, "reps": args.reps, "references": references,
              "table": table, "per_run": per_run, "rows": rows,
              "runs": {c: [os.path.basename(d) for d in ds] for c, ds in groups.items()}}
    if args.suite.endswith("-val") or args.suite == "validation":
        result["selection"] = select(per_run)
    text = markdown(result)
    record.print(text)
    record.add_json("agents.json", result)
    record.add_text("agents.md", text)
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
