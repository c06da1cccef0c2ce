"""The leaderboard: the baselines that matter, per scenario family, ranked by rliable's IQM.

    python -m baselines.leaderboard --headroom DIR --out DIR [--seeds 3] [--reps 2000] [--force]
        [--tuned-dir DIR] [--page docs/results/leaderboard.md]

On each family's validation suite (the test suites are for the final report only:
docs/protocol.md), every row of the issue's list:

* random: uniform random actions on the v1 task (seeded), the floor;
* zero action: the paper's gains (``reference``);
* tuned: with ``--tuned-dir`` the gains tuned on the family's training draws (`contour-gym
  tune-gains --family FAMILY`), beside the shipped tuned gains (tuned on Randomized-like
  training scenarios, not on the family); without it the shipped ones (the budget column says so);
* best per-run preset: per case, the best constant gain setting of the headroom study
  (hindsight, an upper bound for any agent that picks one setting per run from that grid);
* hand-written schedule (machining): the classical rule of the headroom study;
* hindsight two-class schedule: the best pair of settings per case, switched at the best
  class boundary in hindsight, the ceiling of a two-setting scheduler.

The first three run here (``baselines.evaluation.evaluate``, evaluation seeds 0..seeds-1,
bench); the last three come from the headroom study's folder (one noise seed, the same cases).
Score: eps*_ave per case divided by the tuned gains' mean on that case; per row the IQM over
runs x cases with its 95 % stratified-bootstrap interval (``baselines.statistics``, rliable),
beside the mean eps*_ave, eps*_max, the command's largest line (oscillation) and the
saturation share, and the budget that made the row (tuner trials, the oracle's search size).
Rows are ranked by IQM, lowest (best) first. Writes DIR/leaderboard.json, leaderboard.md and
meta.json; ``--page`` also writes the markdown whole to that file (the results page).
"""
import argparse
import json
import os
import sys
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from baselines.statistics import interval_estimates
from baselines.study_record import add_out_arguments, open_record
from contour_gym.output_folder import write_file_whole

MODULE = "baselines.leaderboard"
FAMILIES = {"machining": "machining-val", "disturbances": "disturbances-val", "disturbances-v1": "disturbances-v1-val",
            "unknown-plant": "unknown-plant-val"}
RUN_HERE = {"random": "random", "zero action (paper's gains)": "reference", "tuned gains": "tuned"}
ORACLES = {"best per-run preset": "best_constant", "hindsight two-class schedule": "schedule"}
KEY = "contour_error_ave_um"
TUNED = "tuned gains"
SHIPPED = "shipped tuned gains (not this family)"


def oracle_rows(headroom: Dict[str, Any], family: str) -> List[Dict]:
    """The headroom study's per-case runs of one family as evaluation rows (one seed)."""
    fam = headroom["families"][family]
    rows = []
    for label, key in ORACLES.items():
        for c in fam["cases"]:
            rows.append({"policy": label, "contour": c["case"], "seed": 0, "metrics": dict(c[key])})
    hand = fam.get("hand_schedule")
    if hand:
        for c in hand["cases"]:
            rows.append({"policy": "hand-written schedule", "contour": c["case"], "seed": 0,
                         "metrics": {k: v for k, v in c.items() if k != "case"}})
    return rows


def budgets(headroom: Dict[str, Any], family: str, tuned: Dict[str, Any], seeds: int) -> Dict[str, str]:
    """What made each row: the search behind it, in runs of the family's cases or tuner trials."""
    n_set = len(headroom["settings"])
    n_case = len(headroom["families"][family]["cases"])
    out = {"random": "none", "zero action (paper's gains)": "none (the paper's hand tuning)",
           TUNED: f"{tuned.get('trials', '?')} tuner trials on {tuned.get('scenarios', '?')} training scenarios "
                  f"({tuned.get('simulated_seconds_total', 0.0) / 3600:.2f} h simulated), not on this family",
           "best per-run preset": f"oracle: {n_set} settings x {n_case} cases, chosen per case on the case itself",
           "hindsight two-class schedule": f"oracle: {n_set ** 2} setting pairs x {n_case} cases, chosen per case "
                                           "on the case itself"}
    hand = headroom["families"][family].get("hand_schedule")
    if hand:
        out["hand-written schedule"] = (f"a rule; its pair chosen from {n_set ** 2} on {hand['train_n']} "
                                        f"training draws (seed {hand['train_seed']})")
    return {k: v + (f"; {seeds} evaluation seeds" if k in RUN_HERE else "") for k, v in out.items()}


def runs_by_cases(rows: List[Dict], policy: str, cases: Sequence[str]) -> np.ndarray:
    """(runs x cases) of eps*_ave of ``policy`` over the tuned gains' mean on each case: each of the
    policy's own evaluation seeds is a run (the oracles have one, the fixed policies --seeds)."""
    ref = {c: np.mean([r["metrics"][KEY] for r in rows if r["policy"] == TUNED and r["contour"] == c]) for c in cases}
    seeds = sorted({r["seed"] for r in rows if r["policy"] == policy})
    mine = {(r["contour"], r["seed"]): r["metrics"][KEY] for r in rows if r["policy"] == policy}
    missing = [(c, s) for c in cases for s in seeds if (c, s) not in mine]
    if missing:
        raise ValueError(f"policy {policy!r} has no run of case {missing[0][0]!r} at seed {missing[0][1]}")
    return np.array([[mine[(c, s)] / ref[c] for c in cases] for s in seeds], dtype=float)


def family_table(rows: List[Dict], budget: Dict[str, str], reps: int) -> List[Dict]:
    """Per row of the leaderboard: IQM of eps*_ave / tuned's with its interval, means, budget."""
    labels = sorted({r["policy"] for r in rows}, key=lambda p: list(budget).index(p) if p in budget else 99)
    cases = sorted({r["contour"] for r in rows if r["policy"] == TUNED})
    scores = {p: runs_by_cases(rows, p, cases) for p in labels}
    stats = interval_estimates(scores, TUNED, reps=reps)
    table = []
    for p in labels:
        mine = [r["metrics"] for r in rows if r["policy"] == p]
        table.append(dict(stats[p], policy=p, budget=budget.get(p, ""),
                          eps_ave_um=float(np.mean([m[KEY] for m in mine])),
                          eps_max_um=float(np.mean([m["contour_error_max_um"] for m in mine])),
                          oscillation_v=float(np.max([m.get("oscillation_v") or 0.0 for m in mine])),
                          saturation=float(np.max([m["saturation_fraction"] for m in mine]))))
    return sorted(table, key=lambda e: e["iqm"])


def markdown(tables: Dict[str, List[Dict]], headroom: Dict[str, Any], seeds: int) -> str:
    lines = ["# Leaderboard: the baselines per scenario family (validation suites)", "",
             "Generated by `python -m baselines.leaderboard` from the results JSON (do not edit by hand). "
             "Score: eps*_ave per case / the tuned gains' on that case; IQM over runs x cases with its 95 % "
             "stratified-bootstrap interval (rliable), lowest first. Oscillation: the largest steady command "
             "line over the suite (V); saturation: the largest share of axis-samples at the rail. "
             f"Fixed policies run {seeds} evaluation seeds; the oracles and the rule come from the headroom study "
             "(one noise seed). The test suites are not looked at (docs/protocol.md).", ""]
    for family, table in tables.items():
        fam = headroom["families"][family]
        lines += [f"## {family}", "",
                  f"Headroom (hindsight schedule against the best per-run constant): {fam['headroom_pct']:.1f} %.", "",
                  "| rank | policy | IQM eps*_ave / tuned [95 % CI] | eps*_ave um | eps*_max um | oscillation V "
                  "| saturation | budget |", "|---|---|---|---|---|---|---|---|"]
        for i, e in enumerate(table, 1):
            lines.append(f"| {i} | {e['policy']} | {e['iqm']:.3f} [{e['iqm_low']:.3f}, {e['iqm_high']:.3f}] | "
                         f"{e['eps_ave_um']:.3g} | {e['eps_max_um']:.3g} | {e['oscillation_v']:.3g} | "
                         f"{e['saturation']:.2g} | {e['budget']} |")
        lines.append("")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    from baselines.evaluation import evaluate

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--headroom", required=True, help="a folder of benchmarks.studies.family_headroom")
    parser.add_argument("--seeds", type=int, default=3, help="evaluation seeds of the fixed policies, in [1, 20]")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap repetitions, in [100, 50000]")
    parser.add_argument("--tuned-dir", default=None,
                        help="a folder of FAMILY/tuned_gains.json (tune-gains --family): the tuned row is then the "
                             "gains tuned on that family, and the shipped tuned gains another row")
    parser.add_argument("--page", default=None, help="also write the markdown to this file (the results page)")
    add_out_arguments(parser)
    args = parser.parse_args(argv)
    source = os.path.join(args.headroom, "family_headroom.json")
    if not os.path.isfile(source):
        parser.error(f"--headroom {args.headroom!r} holds no family_headroom.json")
    if not 1 <= args.seeds <= 20:
        parser.error(f"--seeds = {args.seeds!r} must be in [1, 20]")
    if not 100 <= args.reps <= 50000:
        parser.error(f"--reps = {args.reps!r} must be in [100, 50000]")
    with open(source, encoding="utf-8") as fh:
        headroom = json.load(fh)
    if args.tuned_dir:
        absent = [f for f in FAMILIES if not os.path.isfile(os.path.join(args.tuned_dir, f, "tuned_gains.json"))]
        if absent:
            parser.error(f"--tuned-dir {args.tuned_dir!r} lacks FAMILY/tuned_gains.json for {absent}")
    missing = [f for f in FAMILIES if f not in headroom["families"]]
    if missing:
        parser.error(f"--headroom {args.headroom!r} lacks the families {missing}")
    from baselines.policies import SHIPPED_DIR

    with open(os.path.join(SHIPPED_DIR, "tuned_gains.json"), encoding="utf-8") as fh:
        tuned = json.load(fh)
    record = open_record(parser, args, module=MODULE, argv=argv, seeds={"evaluation_seeds": args.seeds},
                         inputs=[source])
    tables = {}
    for family, suite in FAMILIES.items():
        names = {v: k for k, v in RUN_HERE.items()}
        budget = budgets(headroom, family, tuned, args.seeds)
        own = os.path.join(args.tuned_dir, family, "tuned_gains.json") if args.tuned_dir else None
        if own is not None:  # the tuned gains of this family are the reference; the shipped ones a row
            with open(own, encoding="utf-8") as fh:
                mine = json.load(fh)
            names.update({f"tuned:{own}": TUNED, "tuned": SHIPPED})
            budget[SHIPPED] = budget[TUNED]
            budget[TUNED] = (f"{mine['trials']} tuner trials on {mine['scenarios']} of this family's training draws "
                             f"({mine['simulated_seconds_total'] / 3600:.2f} h simulated); {args.seeds} evaluation seeds")
        rows, _ = evaluate(list(names), suite=suite, seeds=args.seeds)
        rows = [dict(r, policy=names[r["policy"]]) for r in rows] + oracle_rows(headroom, family)
        tables[family] = family_table(rows, budget, args.reps)
        record.print(f"{family}: " + ", ".join(f"{e['policy']} {e['iqm']:.3f}" for e in tables[family]))
    text = markdown(tables, headroom, args.seeds)
    record.add_json("leaderboard.json", {"tables": tables, "headroom_source": source, "seeds": args.seeds})
    record.add_text("leaderboard.md", text)
    record.write()
    if args.page:
        write_file_whole(args.page, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
