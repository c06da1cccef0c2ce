"""What would a gain-line agent reach if it learned only to tell cusped programs from smooth ones?

    python -m benchmarks.studies.line_family_rule --out DIR [--force] [--suite test] [--seeds 3]
        [--soft benchmarks/results/centres/validation_centre.json] [--stiff contour_gym/shipped/tuned_gains.json]

Runs the env's gain line (`gain_line=[soft, stiff]`, `preset_gains`, `program_preview`, on the
bench preset) on an evaluation suite with three policies that read nothing but the observation:
the soft end fixed (x = -1), the stiff end fixed (x = +1, the tuned gains when --stiff is the
shipped file), and the rule "stiff when the program has a cusp, soft otherwise", where a cusp
is the observation's `program_curvature_peak` at its cap (it is 10 mm k / (1 + 10 mm k) for the
sharpest curvature k, 1 where the speed vanishes at a cusp; 0.999 is a curvature radius under
0.01 mm, and the suites' smooth cases read 0.21-0.68). The rule was read off the training draws (their
hypocycloids and astroids cost less at the stiff end, their circles at the soft end), not off
a suite. Prints per case each policy's eps*_ave (um), saturation share and chatter (V), and
per policy the interquartile mean over cases and noise seeds of eps*_ave normalised by the
stiff end's mean on that case, with the means of saturation and chatter. Writes DIR/report.txt
(what it prints), DIR/line_family_rule.json (the per-case and per-policy figures) and DIR/meta.json.

It bounds nothing: it shows what the line's two ends give a policy that learned one bit.
"""
import argparse
import sys

import numpy as np

from baselines.line_ends import CUSP_LEVEL, add_end_arguments, load_ends
from baselines.statistics import iqm
from baselines.study_record import add_out_arguments, open_record
from contour_gym.envs.options import EVALUATION_CASES, build_task

MODULE = "benchmarks.studies.line_family_rule"


def run(task, policy, seed: int):
    """(eps*_ave um, saturation share, chatter V, first x) per case of one noise seed."""
    for i in range(task.num_stages):
        task.reset_stage(i, seed)
    first = []
    task.run_to_end(policy, lambda active: first.append(task.line_x.copy()) if not first else None)
    out = []
    for i in range(task.num_stages):
        m = task.run_metrics(i)
        out.append((m["contour_error_ave"] * 1e3, m["saturation_fraction"], m["chatter"], first[0][i]))
    return np.array(out)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="test", choices=tuple(EVALUATION_CASES))
    parser.add_argument("--seeds", type=int, default=3)
    add_end_arguments(parser)
    add_out_arguments(parser)
    args = parser.parse_args(argv)
    if not 1 <= args.seeds <= 100:
        parser.error(f"--seeds = {args.seeds} must be in [1, 100]")
    ends = load_ends(parser, args)
    record = open_record(parser, args, module=MODULE, argv=argv, seeds={"noise_seeds": list(range(args.seeds))},
                         inputs=[args.soft, args.stiff])
    n = len(EVALUATION_CASES[args.suite]())
    task = build_task(num_stages=n, suite=args.suite, controller=ends[0], gain_line=ends, preset_gains=True,
                      program_preview=True)
    curvature = task.obs_names.index("program_curvature_peak")
    policies = {
        "soft": lambda obs: np.full((n, 1), -1.0),
        "stiff": lambda obs: np.full((n, 1), 1.0),
        "cusp rule": lambda obs: np.where(obs[:, [curvature]] >= CUSP_LEVEL, 1.0, -1.0),
    }
    results = {name: np.stack([run(task, p, s) for s in range(args.seeds)]) for name, p in policies.items()}
    names = [s.name for s in task.scenarios]
    record.print(f"suite {args.suite}, bench preset, noise seeds 0..{args.seeds - 1}; soft {args.soft}, stiff {args.stiff}")
    record.print(f"{'case':24s}" + "".join(f"{k + ': eps um, sat %, chatter V':>36s}" for k in results))
    for i, case in enumerate(names):
        cells = "".join(f"{r[:, i, 0].mean():>16.3f} {100 * r[:, i, 1].mean():8.3f} {r[:, i, 2].mean():8.3f}  "
                        for r in results.values())
        record.print(f"{case[:24]:24s}{cells}  rule x {results['cusp rule'][0, i, 3]:+.0f}")
    reference = results["stiff"][:, :, 0].mean(axis=0)
    for name, r in results.items():
        record.print(f"{name:10s} IQM eps*_ave / stiff {iqm((r[:, :, 0] / reference).ravel()):.3f}  "
                     f"eps*_ave {r[:, :, 0].mean():.3f} um  saturation {100 * r[:, :, 1].mean():.4f} %  "
                     f"chatter {r[:, :, 2].mean():.3f} V")
    record.add_json("line_family_rule.json", {
        "suite": args.suite, "plant": "bench", "seeds": args.seeds, "soft": args.soft, "stiff": args.stiff,
        "cases": names,
        "per_case": {name: {"contour_error_ave_um": r[:, :, 0].mean(axis=0).tolist(),
                            "saturation_fraction": r[:, :, 1].mean(axis=0).tolist(),
                            "chatter_v_per_sample": r[:, :, 2].mean(axis=0).tolist()} for name, r in results.items()},
        "rule_x": results["cusp rule"][0, :, 3].tolist(),
        "policies": {name: {"iqm_eps_over_stiff": float(iqm((r[:, :, 0] / reference).ravel())),
                            "contour_error_ave_um": float(r[:, :, 0].mean()),
                            "saturation_fraction": float(r[:, :, 1].mean()), "chatter_v_per_sample": float(r[:, :, 2].mean())}
                     for name, r in results.items()}})
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
