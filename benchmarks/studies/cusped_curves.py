"""Does MF-ISMC beat VG-CCC on cusped curves the project was not given, at feasible feeds?

    python -m benchmarks.studies.cusped_curves --out DIR [--force] [--presets ideal,bench]

Eight cusped curves (astroids and hypocycloids with 3 to 7 cusps, outer radius 15-38 mm) at
parameter rates of 0.5-1 pi rad/s. None is a case of the paper or of the validation and test
suites; the astroids of 25 and 35 mm and the 3- and 6-cusp curves lie inside the Randomized
training ranges (continuous draws), the others outside. The study checks a claim about the two
controllers with the paper's gains, it chooses nothing. Each runs one pass with the paper's gains under MF-ISMC (Newton CEE) and under
VG-CCC (Koren-Lo CEE) on each preset; a case is kept only when its feedforward is feasible on
that preset (contour_gym.sim.feasibility). Reported per case: eps*_ave and eps*_max at the
measured and at the true position, and the two-sided path deviation (the cusps cut short).
Writes DIR/cusped_curves.json, report.txt and meta.json.
"""
import argparse
import math
import sys

from baselines.study_record import add_out_arguments, open_record
from contour_gym import contours
from contour_gym.sim.batch import Batch, StageSpec
from contour_gym.sim.config import PLANT_PRESETS, ControllerConfig, FeedConfig, plant_preset
from contour_gym.sim.feasibility import feasibility
from contour_gym.sim.metrics import report_metrics
from contour_gym.sim.trace_metrics import trace_metrics

MODULE = "benchmarks.studies.cusped_curves"
#: (family, parameters in mm, parameter rate in pi rad/s)
CASES = (
    ("astroid", {"a": 25.0}, 0.6), ("astroid", {"a": 35.0}, 0.8), ("astroid", {"a": 15.0}, 1.0),
    ("hypocycloid", {"r": 10.0, "n": 3}, 0.7), ("hypocycloid", {"r": 6.25, "n": 4}, 0.9),
    ("hypocycloid", {"r": 7.0, "n": 5}, 0.6), ("hypocycloid", {"r": 3.7, "n": 6}, 0.8),
    ("hypocycloid", {"r": 5.4, "n": 7}, 0.5),
)
KINDS = ("mf-ismc", "vg-ccc")


def case_name(family: str, params: dict, rate: float) -> str:
    inner = ", ".join(f"{k}={v:g}" for k, v in params.items())
    return f"{family}({inner}) at {rate:g} pi rad/s"


def run_preset(preset: str):
    plant = plant_preset(preset)
    specs, keys, skipped = [], [], []
    for family, params, rate in CASES:
        curve = contours.make(family, **params)
        feed = FeedConfig(omega=rate * math.pi)
        if not feasibility(curve, feed, plant)["feasible"]:
            skipped.append(case_name(family, params, rate))
            continue
        for kind in KINDS:
            specs.append(StageSpec(curve, feed, plant, ControllerConfig(kind=kind)))
            keys.append((case_name(family, params, rate), kind))
    batch = Batch(specs, parallel=True)
    logs = batch.run(log_every=1)  # every sample: the two-sided path deviation and the command's line
    rows = {}
    for (name, kind), m, log, spec in zip(keys, batch.metrics(), logs, specs):
        m = dict(m, **trace_metrics(log, spec.contour, spec.feed))
        rows.setdefault(name, {"case": name, "preset": preset})[kind] = report_metrics(m)
    return list(rows.values()), skipped


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--presets", default="ideal,bench", help="comma-separated plant presets")
    add_out_arguments(parser)
    args = parser.parse_args(argv)
    presets = [p for p in args.presets.split(",") if p]
    bad = [p for p in presets if p not in PLANT_PRESETS]
    if bad or not presets:
        parser.error(f"--presets {args.presets!r}: each must be one of {sorted(PLANT_PRESETS)}")
    record = open_record(parser, args, module=MODULE, argv=argv, seeds={"noise_seed": 0})
    out = {"presets": {}}
    for preset in presets:
        rows, skipped = run_preset(preset)
        wins = sum(r["mf-ismc"]["contour_error_ave_um"] < r["vg-ccc"]["contour_error_ave_um"] for r in rows)
        record.print(f"{preset}: MF-ISMC beats VG-CCC in eps*_ave on {wins} of {len(rows)} feasible cases"
                     + (f" (infeasible, skipped: {skipped})" if skipped else ""))
        extra = "path_deviation_max_um" in rows[0]["mf-ismc"] if rows else False
        record.print(f"  {'case':40s} {'eps*_ave MF':>12s} {'VG':>8s} {'eps*_max MF':>12s} {'VG':>8s}"
                     + (f" {'path dev. max MF':>17s} {'VG':>8s}" if extra else "") + "   (um)")
        for r in rows:
            mf, vg = r["mf-ismc"], r["vg-ccc"]
            line = (f"  {r['case']:40s} {mf['contour_error_ave_um']:12.3f} {vg['contour_error_ave_um']:8.3f} "
                    f"{mf['contour_error_max_um']:12.2f} {vg['contour_error_max_um']:8.2f}")
            if extra:
                line += f" {mf['path_deviation_max_um']:17.2f} {vg['path_deviation_max_um']:8.2f}"
            record.print(line)
        out["presets"][preset] = {"rows": rows, "skipped": skipped, "mf_wins_ave": int(wins), "cases": len(rows)}
    record.add_json("cusped_curves.json", out)
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
