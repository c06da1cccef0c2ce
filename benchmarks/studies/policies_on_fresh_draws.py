"""Policies on fresh draws of the training distribution, seeds no other script uses.

    python -m benchmarks.studies.policies_on_fresh_draws --out DIR [--force] [--policy pretrained tuned ...]
        [--draws 96] [--first-seed 90000]

A third check beside the validation and test suites: Randomized-v1 on the bench preset,
--draws draws from --first-seed on (training used the env's own seeds, the line benchmarks
50,000 on; nothing was chosen on these), each policy run to the end on the same draws with
its own task (an agent's decision period, gain line and preview, as `evaluate` builds it).
Prints per policy and per family (cusped: hypocycloids and astroids; smooth: circles) the
mean eps*_ave (um), saturation share, chatter (V) and cost per decision, and the share of
draws on which the policy's eps*_ave is below the first policy's. Writes DIR/report.txt (what it
prints), DIR/policies_on_fresh_draws.json (each policy's figures per draw) and DIR/meta.json.
"""
import argparse
import sys

import numpy as np

from baselines.evaluation import deterministic_actions, run_seeded_draws
from baselines.policies import make_policy
from baselines.study_record import add_draw_arguments, add_out_arguments, check_draw_arguments, open_record, policy_files
from contour_gym.envs.options import build_task

MODULE = "benchmarks.studies.policies_on_fresh_draws"


def run_policy(spec: str, draws: int, first_seed: int):
    """(eps*_ave um, saturation share, chatter V, cost per decision, family) per draw."""
    named = make_policy(spec)
    task = build_task(num_stages=draws, suite="randomized", plant="bench", controller=named.controller,
                      tuned_gains=named.tuned_gains, **named.task_kwargs)
    result = run_seeded_draws(task, deterministic_actions(named, draws), first_seed)
    return dict(result, family=[s.name.split()[0] for s in task.scenarios])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", nargs="+", default=["tuned", "pretrained"])
    add_draw_arguments(parser, first_seed=90_000)
    add_out_arguments(parser)
    args = parser.parse_args(argv)
    check_draw_arguments(parser, args)
    try:
        inputs = [path for spec in args.policy for path in policy_files(spec)]
    except ValueError as exc:
        parser.error(str(exc))
    record = open_record(parser, args, module=MODULE, argv=argv,
                         seeds={"first_seed": args.first_seed, "draws": args.draws}, inputs=inputs)
    try:
        results = {spec: run_policy(spec, args.draws, args.first_seed) for spec in args.policy}
    except ValueError as exc:
        parser.error(str(exc))
    first = results[args.policy[0]]
    if any(r["family"] != first["family"] for r in results.values()):
        raise SystemExit("the policies' tasks drew different scenarios from the same seeds")
    cusped = np.array([f in ("hypocycloid", "astroid") for f in first["family"]])
    record.print(f"{args.draws} fresh training-distribution draws (Randomized-v1, bench preset, seeds "
                 f"{args.first_seed}..{args.first_seed + args.draws - 1}): {cusped.sum()} cusped, {(~cusped).sum()} smooth")
    for label, mask in (("all", np.ones_like(cusped)), ("cusped", cusped), ("smooth", ~cusped)):
        record.print(f"{label} draws ({mask.sum()}):")
        for spec, r in results.items():
            below = (r["eps"][mask] < first["eps"][mask]).mean()
            record.print(f"  {spec:28s} eps*_ave {r['eps'][mask].mean():.3f} um  saturation {100 * r['sat'][mask].mean():.4f} %  "
                         f"chatter {r['chatter'][mask].mean():.4f} V  cost/decision {r['cost'][mask].mean():.4f}  "
                         f"eps below {args.policy[0]}'s on {100 * below:.0f} % of draws")
    record.add_json("policies_on_fresh_draws.json", {
        "draws": args.draws, "first_seed": args.first_seed, "plant": "bench", "policies": args.policy,
        "family": first["family"],
        "per_draw": {spec: {"contour_error_ave_um": r["eps"].tolist(), "saturation_fraction": r["sat"].tolist(),
                            "chatter_v_per_sample": r["chatter"].tolist(), "cost_per_decision": r["cost"].tolist()}
                     for spec, r in results.items()}})
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
