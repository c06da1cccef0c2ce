"""How much better than the tuned fixed gains can gains chosen per case be? An upper bound
on what a gain schedule that only recognises the case could win.

    python -m benchmarks.studies.per_case_headroom --out DIR [--force] [--suite test] [--trials 80] [--seed 0]
        [--tuned contour_gym/shipped/tuned_gains.json]

For every case of the suite (bench preset, evaluation noise seed 0) an Optuna TPE search of
its own looks for the constant gains with the lowest eps*_ave (measured position) whose
chatter and saturation share are no worse than the tuned gains' on that case: the
acceptability rule of the learning target. The box is the agents' (x[1/8, 8] around the
tuned gains). The tuned gains are every search's first trial, so no case can come out
worse than 1. All cases run in one batch per trial round. Prints, per case, the tuned and
the best eps*_ave and their ratio, both settings' cost per step under the env reward (what
the agents minimise), and the interquartile mean of the ratios: if it is above
0.9, no schedule that holds one gain setting per case reaches the target (10 % below tuned).
A schedule that changes gains within a case is not bounded by this. Writes DIR/report.txt (what
it prints), DIR/headroom.json (the per-case table, the shape of benchmarks/results/headroom_SUITE.json
that validation_centre and move_economics read) and DIR/meta.json.
"""
import argparse
import json
import os
import sys

import numpy as np

from baselines.policies import load_tuned_gains
from baselines.statistics import iqm
from baselines.study_record import add_out_arguments, open_record
from contour_gym.envs.gains import GAIN_NAMES
from contour_gym.envs.options import EVALUATION_CASES, build_task
from contour_gym.sim.metrics import report_metrics

MODULE = "benchmarks.studies.per_case_headroom"

SUITES = tuple(EVALUATION_CASES)


def run_fixed(task, actions: np.ndarray, noise_seed: int):
    """Each stage's report metrics, with the env reward's cost per step (``cost_per_step``),
    with its own gains (action units) fixed from the first sample."""
    n = task.num_stages
    for i in range(n):
        task.reset_stage(i, noise_seed)
    task.last_action[:] = actions  # the gains are there from the first sample: no move, no rate cost
    cost = task.run_to_end(lambda obs: actions)
    return [dict(report_metrics(task.run_metrics(i)), cost_per_step=float(cost[i] / task.episode_steps(i)))
            for i in range(n)]


def acceptable(m, ref) -> bool:
    return (not m["diverged"]) and m["chatter_v_per_sample"] <= ref["chatter_v_per_sample"] and \
        m["saturation_fraction"] <= ref["saturation_fraction"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--suite", default="test", choices=SUITES)
    p.add_argument("--trials", type=int, default=80)
    p.add_argument("--seed", type=int, default=0, help="the samplers' seed")
    p.add_argument("--tuned", default=os.path.join("contour_gym", "shipped", "tuned_gains.json"))
    add_out_arguments(p)
    args = p.parse_args(argv)
    if args.trials < 1:
        p.error(f"--trials {args.trials} must be >= 1")
    record = open_record(p, args, module=MODULE, argv=argv, inputs=[args.tuned],
                         seeds={"noise_seed": 0, "sampler_seeds": [args.seed + i for i in range(len(EVALUATION_CASES[args.suite]()))]})
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    tuned = load_tuned_gains(args.tuned)
    n = len(EVALUATION_CASES[args.suite]())
    task = build_task(num_stages=n, suite=args.suite, controller=tuned)
    names = [s.name for s in task.scenarios]
    zero = np.zeros((n, len(GAIN_NAMES)))
    ref = run_fixed(task, zero, 0)
    studies = [optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=args.seed + i))
               for i in range(n)]
    best = [dict(m, action=[0.0] * len(GAIN_NAMES)) for m in ref]
    for t in range(args.trials):
        trials = [s.ask() for s in studies]
        if t == 0:
            actions = zero.copy()
        else:
            actions = np.array([[tr.suggest_float(g, -1.0, 1.0) for g in GAIN_NAMES] for tr in trials])
        rows = run_fixed(task, actions, 0)
        for i, (study, trial, m) in enumerate(zip(studies, trials, rows)):
            ok = acceptable(m, ref[i])
            # unacceptable settings score worse than any acceptable one (the tuned gains are acceptable)
            value = m["contour_error_ave_um"] if ok else 1e3 + m["contour_error_ave_um"] * (not m["diverged"])
            study.tell(trial, value)
            if ok and m["contour_error_ave_um"] < best[i]["contour_error_ave_um"]:
                best[i] = dict(m, action=actions[i].tolist())
    ratios = np.array([b["contour_error_ave_um"] / r["contour_error_ave_um"] for b, r in zip(best, ref)])
    record.print(f"Suite {args.suite}, bench, noise seed 0, {args.trials} trials per case; constraint: chatter and "
                 f"saturation no worse than the tuned gains'")
    record.print(f"{'case':24s} {'tuned eps*_ave um':>18s} {'best':>8s} {'ratio':>6s} {'cost/step tuned':>16s} "
                 f"{'best':>7s}  best gains")
    gm = task.gain_map
    rows_out = []
    for name, r, b, q in zip(names, ref, best, ratios):
        g = gm.gains(np.array(b["action"]))
        gains = {k: float(v) for k, v in zip(GAIN_NAMES, g)}
        record.print(f"{name:24s} {r['contour_error_ave_um']:18.3f} {b['contour_error_ave_um']:8.3f} {q:6.3f} "
                     f"{r['cost_per_step']:16.4f} {b['cost_per_step']:7.4f}  "
              + ", ".join(f"{k} {v:.3g}" for k, v in gains.items()))
        rows_out.append({"case": name, "tuned_um": r["contour_error_ave_um"], "best_um": b["contour_error_ave_um"],
                         "ratio": float(q), "gains": gains, "chatter_v_per_sample": b["chatter_v_per_sample"],
                         "cost_per_step": b["cost_per_step"], "tuned_cost_per_step": r["cost_per_step"],
                         "tuned_chatter_v_per_sample": r["chatter_v_per_sample"]})
    record.print(f"IQM of best / tuned over cases: {iqm(ratios):.3f}; median {np.median(ratios):.3f}; "
                 f"min {ratios.min():.3f}")
    record.add_text("headroom.json", json.dumps({"suite": args.suite, "trials": args.trials, "cases": rows_out,
                                                 "iqm_ratio": float(iqm(ratios))}, indent=1))
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
