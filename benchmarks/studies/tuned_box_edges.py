"""Is the action box wide enough? The tuner's objective at the tuned gains with each gain
pushed past the ends of the x[1/span, span] box around the paper's gains.

    python -m benchmarks.studies.tuned_box_edges --out DIR [--force] [--tuned contour_gym/shipped/tuned_gains.json]

For every gain within 10 % of an end of the box, prints the objective (the env reward's
mean cost per decision over the tuner's 16 training scenarios, bench) at the tuned gains
and with that gain moved to 1/2, 1/4 and 1/16 (or 2, 4, 16) times the box's end, so the
claim "the optimum is inside the box, or flat past its end" is measured, not assumed. Writes
DIR/report.txt (what it prints), DIR/tuned_box_edges.json (each pushed gain's cost) and DIR/meta.json.
"""
import argparse
import inspect
import json
import os
import sys

import numpy as np

from baselines.study_record import add_out_arguments, open_record
from baselines.tune import SPAN, FixedGainObjective, scenario_means, training_scenarios
from contour_gym.envs.gains import GAIN_NAMES, PAPER_GAINS

MODULE = "benchmarks.studies.tuned_box_edges"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tuned", default=os.path.join("contour_gym", "shipped", "tuned_gains.json"))
    add_out_arguments(p)
    args = p.parse_args(argv)
    defaults = {k: v.default for k, v in inspect.signature(training_scenarios).parameters.items()}
    record = open_record(p, args, module=MODULE, argv=argv, inputs=[args.tuned],
                         seeds={"scenario_seed": defaults["seed"], "scenarios": defaults["n"]})
    with open(args.tuned) as fh:
        tuned = json.load(fh)["gains"]
    objective = FixedGainObjective(training_scenarios())
    base = np.array([tuned[g] for g in GAIN_NAMES])
    at_tuned = objective(base)
    pushed = []
    record.print(f"tuned gains {dict(zip(GAIN_NAMES, np.round(base, 4)))}: cost per step {at_tuned:.5f}, "
                 f"eps*_ave {scenario_means(objective.last)['contour_error_ave_um']:.3f} um")
    for j, g in enumerate(GAIN_NAMES):
        low, high = PAPER_GAINS[g] / SPAN, PAPER_GAINS[g] * SPAN
        for end, sign in ((low, -1), (high, 1)):
            if abs(np.log(base[j] / end)) > np.log(1.1):
                continue
            for factor in (2.0, 4.0, 16.0):
                gains = base.copy()
                gains[j] = end * factor ** sign
                cost = objective(gains)
                pushed.append({"gain": g, "value": float(gains[j]), "factor": factor,
                               "end": "lower" if sign < 0 else "upper", "cost_per_step": float(cost)})
                record.print(f"  {g} = {gains[j]:.4g} ({factor:g}x past the box's {'lower' if sign < 0 else 'upper'} end "
                             f"{end:.4g}): cost per step {cost:.5f} ({100 * (cost / at_tuned - 1):+.2f} %)")
    record.add_json("tuned_box_edges.json", {"tuned": dict(zip(GAIN_NAMES, base.tolist())), "span": SPAN,
                                             "cost_per_step_at_tuned": float(at_tuned), "pushed": pushed})
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
