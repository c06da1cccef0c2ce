"""The feed plans of every real and shipped program, measured at every 0.1 ms sample.

    python -m benchmarks.studies.corpus_plans --out DIR [--force]

Reads every program of tests/data/gcode_corpus (MANIFEST.json) and contour_gym/shipped/toolpaths,
plans every pass at the programmed F (contours.feed, the default limits: 1000 mm/s^2,
50,000 mm/s^3, blend tolerance 10 um), and measures the plan's XY motion at every sample of
the 10 kHz loop (contours.plan_check): the peak XY speed against the feed in force, the peak
XY acceleration and jerk against the limits, the planned time against the time at the
programmed feeds, the joins (blends, stops, reversals) and the blends' largest deviation.
It chooses nothing: it checks the issue's target (XY acceleration within 3 % of the stated
limit at every sample of every shipped and corpus program). Writes DIR/corpus_plans.json,
report.txt and meta.json.
"""
import argparse
import json
import os
import sys
import time

from baselines.study_record import add_out_arguments, open_record
from contour_gym.contours.feed import plan_feed
from contour_gym.contours.plan_check import plan_kinematics
from contour_gym.contours.programs import gcode_passes
from contour_gym.envs.toolpaths import HELDOUT_PROGRAMS, TRAINING_PROGRAMS, program_path

MODULE = "benchmarks.studies.corpus_plans"
CORPUS = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                      "tests", "data", "gcode_corpus")


def programs() -> list:
    """(name, file) of every shipped program and every corpus program its manifest accepts."""
    with open(os.path.join(CORPUS, "MANIFEST.json"), encoding="utf-8") as fh:
        entries = json.load(fh)["entries"]
    shipped = [(f"shipped/{n}", program_path(n)) for n in TRAINING_PROGRAMS + HELDOUT_PROGRAMS]
    return shipped + [(f"corpus/{e['file']}", os.path.join(CORPUS, e["file"])) for e in entries
                      if e["expect"] == "accept"]


def measure(name: str, file: str) -> dict:
    start = time.perf_counter()
    rows = []
    for i, path in enumerate(gcode_passes(path=file)):
        rows.append(dict(plan_kinematics(path, plan_feed(path)), pass_index=i))
    worst = {k: max(r[k] for r in rows) for k in ("peak_speed_over_feed", "peak_xy_accel_mm_s2",
                                                  "peak_xy_jerk_mm_s3", "time_ratio", "max_blend_deviation_mm")}
    return {"program": name, "passes": len(rows), "worst": worst, "rows": rows,
            "run_s": sum(r["duration_s"] for r in rows), "seconds": time.perf_counter() - start,
            "stops": sum(r["stops"] for r in rows), "reversals": sum(r["reversals"] for r in rows),
            "blends": sum(r["blends"] for r in rows)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_out_arguments(parser)
    args = parser.parse_args(argv)
    record = open_record(parser, args, module=MODULE, argv=argv)
    results = [measure(name, file) for name, file in programs()]
    record.print(f"{'program':48s} {'passes':>6s} {'v/F':>7s} {'a/A':>7s} {'j/J':>7s} {'t/t_F':>7s} "
                 f"{'blend um':>8s} {'blends':>6s} {'stops':>6s} {'rev.':>5s} {'run s':>8s}")
    for r in results:
        w = r["worst"]
        record.print(f"{r['program']:48s} {r['passes']:6d} {w['peak_speed_over_feed']:7.4f} "
                     f"{w['peak_xy_accel_mm_s2'] / 1000.0:7.4f} {w['peak_xy_jerk_mm_s3'] / 50_000.0:7.4f} "
                     f"{w['time_ratio']:7.3f} {1e3 * w['max_blend_deviation_mm']:8.2f} {r['blends']:6d} "
                     f"{r['stops']:6d} {r['reversals']:5d} {r['run_s']:8.1f}")
    worst_a = max(r["worst"]["peak_xy_accel_mm_s2"] for r in results) / 1000.0
    worst_j = max(r["worst"]["peak_xy_jerk_mm_s3"] for r in results) / 50_000.0
    worst_v = max(r["worst"]["peak_speed_over_feed"] for r in results)
    passes = sum(r["passes"] for r in results)
    record.print(f"{len(results)} programs, {passes} passes: worst XY acceleration {worst_a:.6f} x the limit, "
                 f"jerk {worst_j:.6f} x, speed {worst_v:.6f} x the feed in force (target: within 3 %)")
    record.add_json("corpus_plans.json", {"programs": results, "worst_accel_ratio": worst_a,
                                          "worst_jerk_ratio": worst_j, "worst_speed_ratio": worst_v})
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
