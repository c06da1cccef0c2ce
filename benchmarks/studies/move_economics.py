"""Does moving away from the tuned gains pay under the env reward? The economics of a
residual schedule, per case.

    python -m benchmarks.studies.move_economics --out DIR [--force] [--suite validation] [--headroom FILE.json]
        [--tuned contour_gym/shipped/tuned_gains.json]

For every case of the suite (bench preset, noise seed 0) three runs of a residual env (the
tuned gains at the zero action, the default box, target mode, the default rate limit):

- hold: the zero action throughout (the tuned gains);
- glide: a constant action at the case's best fixed gains from the headroom search
  (per_case_headroom.py), which the gains reach at the rate limit, paying the rate cost;
- fixed: those gains from the first sample (no move, no rate cost: the headroom figure).

Prints each run's return (minus the summed cost), eps*_ave (um) and chatter (V), and the
rate cost the glide paid. If glide returns less than hold, a residual agent that
maximises the reward has no reason to leave the tuned gains on that case, however much
lower the fixed run's contour error is. Writes DIR/report.txt (what it prints),
DIR/move_economics.json (each case's three runs) and DIR/meta.json.
"""
import argparse
import json
import os
import sys

import numpy as np

from baselines.policies import load_tuned_gains
from baselines.study_record import add_out_arguments, open_record
from contour_gym.envs.gains import GAIN_NAMES
from contour_gym.envs.options import EVALUATION_CASES, build_task
from contour_gym.sim.metrics import report_metrics

MODULE = "benchmarks.studies.move_economics"
RESULTS = os.path.join("benchmarks", "results")


def run(task, actions: np.ndarray, from_first_sample: bool):
    """Each stage's (return, report metrics, rate cost) with a constant action."""
    n = task.num_stages
    for i in range(n):
        task.reset_stage(i, 0)
    if from_first_sample:
        task.last_action[:] = actions
    rate_cost = np.zeros(n)
    cfg = task.reward_config

    def each_step(active):
        rate_cost[active] += cfg.gain_rate_weight * task.gain_change[active] / cfg.gain_rate_scale

    cost = task.run_to_end(lambda obs: actions, each_step)
    return [(-float(cost[i]), report_metrics(task.run_metrics(i)), float(rate_cost[i])) for i in range(n)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--suite", default="validation", choices=tuple(EVALUATION_CASES))
    p.add_argument("--headroom", default=None,
                   help="per_case_headroom's JSON (default: benchmarks/results/headroom_SUITE.json)")
    p.add_argument("--tuned", default=os.path.join("contour_gym", "shipped", "tuned_gains.json"))
    add_out_arguments(p)
    args = p.parse_args(argv)
    path = args.headroom or os.path.join(RESULTS, f"headroom_{args.suite}.json")
    if not os.path.isfile(path):
        p.error(f"--headroom {path} does not exist: run python -m benchmarks.studies.per_case_headroom "
                f"--suite {args.suite} --out ...")
    record = open_record(p, args, module=MODULE, argv=argv, seeds={"noise_seed": 0}, inputs=[path, args.tuned])
    with open(path) as fh:
        headroom = {c["case"]: c["gains"] for c in json.load(fh)["cases"]}
    task = build_task(num_stages=len(EVALUATION_CASES[args.suite]()), suite=args.suite,
                      controller=load_tuned_gains(args.tuned))
    names = [s.name for s in task.scenarios]
    missing = [n for n in names if n not in headroom]
    if missing:
        p.error(f"--headroom {path} lacks the cases {missing}")
    best = np.array([task.gain_map.action(np.array([headroom[n][g] for g in GAIN_NAMES])) for n in names])
    if np.abs(best).max() > 1.0:
        p.error("a headroom setting lies outside the residual box")
    hold = run(task, np.zeros_like(best), False)
    glide = run(task, best, False)
    fixed = run(task, best, True)
    record.print(f"Suite {args.suite}, bench, noise seed 0; residual env on the tuned gains (target mode, rate limit "
                 f"{task.reward_config.gain_rate_limit} ln per decision, rate cost {task.reward_config.gain_rate_weight} "
                 f"per {task.reward_config.gain_rate_scale} ln)")
    record.print(f"{'case':24s} {'return: hold':>13s} {'glide':>8s} {'fixed':>8s} {'glide rate cost':>16s} "
                 f"{'eps*_ave um: hold':>18s} {'glide':>6s} {'fixed':>6s}")
    pays = 0
    for name, h, g, f in zip(names, hold, glide, fixed):
        pays += g[0] > h[0]
        record.print(f"{name:24s} {h[0]:13.2f} {g[0]:8.2f} {f[0]:8.2f} {g[2]:16.2f} {h[1]['contour_error_ave_um']:18.3f} "
                     f"{g[1]['contour_error_ave_um']:6.3f} {f[1]['contour_error_ave_um']:6.3f}")
    record.print(f"the glide to the case's best gains returns more than holding the tuned gains on {pays} of "
                 f"{len(names)} cases")
    record.add_json("move_economics.json", {
        "suite": args.suite, "plant": "bench", "noise_seed": 0, "headroom": path, "tuned": args.tuned,
        "cases": [{"case": name, **{label: {"return": run_[0], "contour_error_ave_um": run_[1]["contour_error_ave_um"],
                                             "chatter_v_per_sample": run_[1]["chatter_v_per_sample"], "rate_cost": run_[2]}
                                    for label, run_ in (("hold", h), ("glide", g), ("fixed", f))}}
                  for name, h, g, f in zip(names, hold, glide, fixed)],
        "glide_pays": int(pays)})
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
