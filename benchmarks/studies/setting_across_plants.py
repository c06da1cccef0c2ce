"""Does a gain setting that wins on the bench preset keep winning on the plants agents train on?

    python -m benchmarks.studies.setting_across_plants --out DIR [--force]
        [--gains '{"gamma": 19, "a": 28, "b": 6.5, "kappa": 0.8, "mu": 0.02}']
        [--tuned contour_gym/shipped/tuned_gains.json] [--draws 96] [--seed 100]

Runs the tuned gains and the given setting (default: the cluster of the smooth curves' best
fixed gains in benchmarks/results/headroom_validation.json) fixed on the same draws of the
training distribution, through the tuner's own objective (baselines.tune.FixedGainObjective on
training_scenarios): once with each draw's own plant (as Randomized-v1 trains agents) and once
with every draw on the bench preset (as the tuner and the evaluation suites see the machine).
Prints, per contour family and plant choice, the mean cost per decision under the env reward,
the median eps*_ave (um) and the mean chatter (V) of both and the quantiles of the cost ratio,
then the same over all draws (the tuner's view).
A setting that wins on the bench but loses on drawn plants is one that an agent unable to
identify the plant before it presets its gains should not choose. Writes DIR/report.txt (what it
prints), DIR/setting_across_plants.json (both settings' figures per draw and plant choice) and
DIR/meta.json.
"""
import argparse
import json
import os
import sys
from typing import Dict

import numpy as np

from baselines.policies import load_tuned_gains
from baselines.study_record import add_out_arguments, open_record
from baselines.tune import FixedGainObjective, training_scenarios
from contour_gym.envs.gains import GAIN_NAMES

MODULE = "benchmarks.studies.setting_across_plants"

SMOOTH_CLUSTER = {"gamma": 19.0, "a": 28.0, "b": 6.5, "kappa": 0.8, "mu": 0.02}
FAMILIES = ("circle", "astroid", "hypocycloid")


def per_draw(objective: FixedGainObjective, gains: Dict[str, float]) -> np.ndarray:
    """(cost per decision, eps*_ave um, chatter V) per scenario, the gains fixed from the start."""
    objective(np.array([gains[g] for g in GAIN_NAMES]))
    return np.array([[r["cost_per_step"], r["contour_error_ave_um"], r["chatter_v_per_sample"]] for r in objective.last])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gains", default=json.dumps(SMOOTH_CLUSTER),
                        help="JSON dict of the five gains, or a gains file in the tuner's shape")
    parser.add_argument("--tuned", default="contour_gym/shipped/tuned_gains.json")
    parser.add_argument("--draws", type=int, default=96)
    parser.add_argument("--seed", type=int, default=100)
    add_out_arguments(parser)
    args = parser.parse_args(argv)
    setting = load_tuned_gains(args.gains) if os.path.isfile(args.gains) else json.loads(args.gains)
    tuned = load_tuned_gains(args.tuned)
    record = open_record(parser, args, module=MODULE, argv=argv, seeds={"scenario_seed": args.seed, "draws": args.draws},
                         inputs=[args.tuned] + ([args.gains] if os.path.isfile(args.gains) else []))
    figures = {}
    record.print(f"setting {setting}; tuned {dict((k, round(v, 4)) for k, v in tuned.items())}; {args.draws} draws")
    for plant in ("randomized", "bench"):
        objective = FixedGainObjective(training_scenarios(args.draws, args.seed, plant))
        base, other = per_draw(objective, tuned), per_draw(objective, setting)
        families = [sc.name.split()[0] for sc in objective.scenarios]
        label = "each draw's own plant" if plant == "randomized" else "every draw on the bench preset"
        record.print(f"\n{label}")
        record.print(f"{'family':12s} {'n':>3s}  cost/step tuned  setting  eps*_ave um tuned  setting  chatter V tuned  setting"
                     "  cost ratio q10 q50 q90")
        for fam in FAMILIES + ("all",):
            idx = [i for i, f in enumerate(families) if f == fam or fam == "all"]
            if not idx:
                continue
            b, o = base[idx], other[idx]
            q = np.quantile(o[:, 0] / b[:, 0], [0.1, 0.5, 0.9])
            record.print(f"{fam:12s} {len(idx):3d}  {b[:, 0].mean():15.3f} {o[:, 0].mean():8.3f}  {np.median(b[:, 1]):17.3f} "
                         f"{np.median(o[:, 1]):8.3f}  {b[:, 2].mean():15.3f} {o[:, 2].mean():8.3f}  "
                         f"{q[0]:14.2f} {q[1]:.2f} {q[2]:.2f}")
        figures[plant] = {"scenarios": [sc.name for sc in objective.scenarios],
                          **{f"{who}_{key}": v[:, k].tolist() for who, v in (("tuned", base), ("setting", other))
                             for k, key in enumerate(("cost_per_step", "contour_error_ave_um", "chatter_v_per_sample"))}}
    record.add_json("setting_across_plants.json", {"setting": setting, "tuned": tuned, "draws": args.draws,
                                                   "seed": args.seed, "plants": figures})
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
