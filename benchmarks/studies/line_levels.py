"""Where along the gain line do training draws cost least, and where do they saturate?

    python -m benchmarks.studies.line_levels --out DIR [--force] [--draws 96] [--first-seed 50000]
        [--soft benchmarks/results/centres/validation_centre.json] [--stiff contour_gym/shipped/tuned_gains.json]

Training draws only (Randomized-v1 on the bench preset, the training distribution; no
validation or test case): each draw runs to its end at five fixed places on the line,
x = -1 (soft), -0.5, 0, 0.5, +1 (stiff), with `preset_gains`, `program_preview`, 0.1 s
decisions and `target_deadband` 1, as the line agents train. Prints, for the cusped draws
(`program_curvature_peak` at its cap: hypocycloids and astroids) and the smooth ones
(circles), the mean cost per decision (the env's reward, negated), eps*_ave (um) and the
saturation share at each place; how many cusped draws saturate more at the midpoint than at
either end; and at which place each draw costs least.

It is the reason for `gain_line_levels` (envs.gain_line): a policy that hedges between the
ends can land where a cusped program saturates most. Writes DIR/report.txt (what it prints),
DIR/line_levels.json (each draw's figures at each place) and DIR/meta.json.
"""
import argparse
import collections
import sys

import numpy as np

from baselines.evaluation import run_seeded_draws
from baselines.line_ends import CUSP_LEVEL, add_end_arguments, load_ends
from baselines.study_record import add_draw_arguments, add_out_arguments, check_draw_arguments, open_record
from contour_gym.envs.options import build_task

MODULE = "benchmarks.studies.line_levels"

PLACES = (-1.0, -0.5, 0.0, 0.5, 1.0)


def run_draws(task, x: float, first_seed: int):
    """Each draw's (cost per decision, eps*_ave um, saturation share) at the fixed place x."""
    r = run_seeded_draws(task, lambda obs: np.full((task.num_stages, 1), x), first_seed)
    return np.stack([r["cost"], r["eps"], r["sat"]])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_draw_arguments(parser, first_seed=50_000)
    add_end_arguments(parser)
    add_out_arguments(parser)
    args = parser.parse_args(argv)
    check_draw_arguments(parser, args)
    ends = load_ends(parser, args)
    record = open_record(parser, args, module=MODULE, argv=argv,
                         seeds={"first_seed": args.first_seed, "draws": args.draws}, inputs=[args.soft, args.stiff])
    task = build_task(num_stages=args.draws, suite="randomized", plant="bench", controller=ends[0],
                      gain_line=ends, preset_gains=True, program_preview=True, decision_period=0.1,
                      target_deadband=1.0)
    results = np.stack([run_draws(task, x, args.first_seed) for x in PLACES])  # (place, quantity, draw)
    cusped = task.obs[:, task.obs_names.index("program_curvature_peak")] >= CUSP_LEVEL
    families = collections.Counter(s.name.split()[0] for s in task.scenarios)
    record.print(f"{args.draws} training draws (seeds {args.first_seed}..{args.first_seed + args.draws - 1}, "
                 f"Randomized-v1, bench preset): {dict(families)}; soft {args.soft}, stiff {args.stiff}")
    best = np.array(PLACES)[results[:, 0].argmin(axis=0)]
    for label, mask in (("cusped", cusped), ("smooth", ~cusped)):
        record.print(f"{label} draws: {mask.sum()}")
        for k, x in enumerate(PLACES):
            cost, eps, sat = (results[k, q, mask].mean() for q in range(3))
            record.print(f"  x {x:+.1f}  cost per decision {cost:.4f}  eps*_ave {eps:.3f} um  saturation {100 * sat:.3f} %")
        counts = collections.Counter(best[mask].tolist())
        record.print("  cheapest place, draws: " + ", ".join(f"x {x:+.1f}: {counts.get(x, 0)}" for x in PLACES))
    sat = results[:, 2, :]
    mid, low, high = sat[PLACES.index(0.0)], sat[0], sat[-1]
    worse = cusped & (mid > np.maximum(low, high))
    record.print(f"cusped draws saturating more at the midpoint than at either end: {worse.sum()} of {cusped.sum()}")
    record.add_json("line_levels.json", {
        "draws": args.draws, "first_seed": args.first_seed, "plant": "bench", "soft": args.soft, "stiff": args.stiff,
        "places": list(PLACES), "scenarios": [s.name for s in task.scenarios], "cusped": cusped.tolist(),
        "cost_per_decision": results[:, 0].tolist(), "contour_error_ave_um": results[:, 1].tolist(),
        "saturation_fraction": results[:, 2].tolist(), "cheapest_place": best.tolist(),
        "cusped_saturating_more_at_midpoint": int(worse.sum())})
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
