"""Which step fraction beta makes the paper's reading of the Newton CEE reproduce Fig. 11 and Fig. 12?

    python -m benchmarks.studies.cee_reading --out DIR [--force] [--preset bench]
        [--betas 0.05:1.0:0.01] [--also ideal,lab] [--write]

For each beta of the grid, the paper's reading (contour_gym.paper.cee_reading.PAPER: Remark 3's
warm start theta_hat(m-1), the step fraction beta per Newton iteration, no cusp guards, Remark 1's
tangent line as Fig. 12's static CEE) runs Fig. 11 (N = 1..20) and Fig. 12 (R_pi, K = 1..8) on --preset. Prints
Fig. 11's delta_max / delta_ave at N = 1, 5, 10, 20, Fig. 12's factors, and the verdicts of
contour_gym.paper.experiments.fig11_shape and fig12_verdict.

The rule: among the betas whose Fig. 11 has the paper's shape and whose Fig. 12 factors both lie
within x10 of x37 / x81, take the one whose factors are nearest the paper's (the smallest of
the larger |log10(simulated / paper)| of the two; a tie keeps the smaller beta). No beta passing
both: none is chosen, the study says so and exits 1 (with --write, nothing is written).

Then the chosen reading and the controller's reading on --also presets, for the record. With
--write, the chosen beta is written into contour_gym/paper/cee_reading.py (PAPER_STEP_FRACTION,
between its markers), which `contour-gym reproduce` uses for Fig. 11/12: rerun with --write when
the bench preset changes. Writes DIR/report.txt (what it prints), DIR/cee_reading.json (every
beta's figures) and DIR/meta.json.
"""
import argparse
import os
import re
import sys
from typing import Dict, List, Optional

import numpy as np

from baselines.study_record import add_out_arguments, open_record
from contour_gym.output_folder import write_file_whole
from contour_gym.paper import cee_reading
from contour_gym.paper import experiments as ps
from contour_gym.paper.cee_reading import CONTROLLER, PAPER, CeeReading
from contour_gym.sim.config import PLANT_PRESETS

MODULE = "benchmarks.studies.cee_reading"
READING_FILE = os.path.join(os.path.dirname(os.path.abspath(cee_reading.__file__)), "cee_reading.py")
SHOWN_N = (1, 5, 10, 20)


def parse_grid(text: str) -> List[float]:
    """'lo:hi:step' (both ends included) or a comma list, as betas in (0, 1]."""
    if ":" in text:
        lo, hi, step = (float(x) for x in text.split(":"))
        if not (step > 0.0 and lo <= hi):
            raise ValueError(f"--betas = {text!r}: needs lo <= hi and step > 0")
        betas = np.round(np.arange(lo, hi + 0.5 * step, step), 6).tolist()
    else:
        betas = [float(x) for x in text.split(",")]
    bad = [b for b in betas if not 0.0 < b <= 1.0]
    if bad:
        raise ValueError(f"--betas = {text!r} holds {bad}, outside the allowed range (0, 1]")
    return betas


def measure(preset: str, reading: CeeReading) -> Dict:
    """Fig. 11 (N = 1..20) and Fig. 12 of one reading on one preset, with their verdicts."""
    f11 = ps.fig11(preset, range(1, 21), reading=reading)
    factors = ps.fig12_factors(ps.fig12(preset, reading=reading))
    fig11 = {"iterations": [r["iterations"] for r in f11], "delta_max_um": [r["delta_max_um"] for r in f11],
             "delta_ave_um": [r["delta_ave_um"] for r in f11]}
    return {"preset": preset, "reading": reading.as_dict(), "fig11": fig11, "fig11_shape": ps.fig11_shape(f11),
            "fig12_factors": factors, "fig12_verdict": ps.fig12_verdict(factors)}


def choose(rows: List[Dict]) -> Optional[Dict]:
    """The rule of the module's docstring: the passing row with its factors nearest the paper's."""
    passing = [r for r in rows if r["fig11_shape"]["holds"] and r["fig12_verdict"]["holds"]]
    if not passing:
        return None
    return min(passing, key=lambda r: (r["fig12_verdict"]["log10_distance"], r["reading"]["step_fraction"]))


def line(label: str, row: Dict) -> str:
    shape, f12, verdict = row["fig11_shape"], row["fig12_factors"], row["fig12_verdict"]
    cells = "  ".join(f"{shape['delta_max_um'][n]:9.3g} {shape['delta_ave_um'][n]:9.3g}" for n in SHOWN_N)
    marks = "".join("y" if shape[k] else "n" for k in ("ave_near_zero_from_5", "max_falls_to_10", "no_gain_beyond_10"))
    return (f"{label:>17s}  {cells}  {marks:>5s}  x{f12['delta_max_factor']:<8.3g} x{f12['delta_ave_factor']:<8.3g} "
            f"{'y' if verdict['holds'] else 'n':>3s} {verdict['log10_distance']:6.2f}")


def header() -> str:
    cells = "  ".join(f"{'max N=' + str(n):>9s} {'ave N=' + str(n):>9s}" for n in SHOWN_N)
    return f"{'reading':>17s}  {cells}  {'shape':>5s}  {'f12 max':9s} {'f12 ave':9s} {'x10':>3s} {'dist':>6s}"


def write_step_fraction(beta: float, path: str = READING_FILE) -> None:
    """Replace PAPER_STEP_FRACTION in cee_reading.py (between its marker comments)."""
    text = open(path).read()
    pattern = r"(# reading begins\n).*?(# reading ends)"
    if not re.search(pattern, text, flags=re.S):
        raise SystemExit(f"no reading markers found in {path}")
    write_file_whole(path, re.sub(pattern, lambda m: f"{m.group(1)}PAPER_STEP_FRACTION = {beta!r}\n{m.group(2)}",
                                  text, flags=re.S))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="bench", choices=sorted(PLANT_PRESETS), help="the preset beta is chosen on")
    parser.add_argument("--betas", default="0.05:1.0:0.01", help="the grid, lo:hi:step or a comma list, in (0, 1]")
    parser.add_argument("--also", default="ideal,lab", help="presets to show the chosen reading on (comma list; '' none)")
    parser.add_argument("--write", action="store_true", help="write the chosen beta into contour_gym/paper/cee_reading.py")
    add_out_arguments(parser)
    args = parser.parse_args(argv)
    try:
        betas = parse_grid(args.betas)
    except ValueError as exc:
        parser.error(str(exc))
    also = [p for p in args.also.split(",") if p]
    unknown = [p for p in also if p not in PLANT_PRESETS]
    if unknown:
        parser.error(f"--also = {args.also!r} holds {unknown}, not among {sorted(PLANT_PRESETS)}")
    record = open_record(parser, args, module=MODULE, argv=argv, seeds={"stage_seed": 0})
    record.print(f"The paper's reading ({PAPER.why}) for each beta, "
                 f"{args.preset} preset; delta in um; shape = Fig. 11's ave near zero from 5 / max falls to 10 / "
                 f"no gain beyond 10 (experiments.fig11_shape); x10 = both Fig. 12 factors within x10 of "
                 f"x{ps.PAPER['fig12']['delta_max_factor']:g} / x{ps.PAPER['fig12']['delta_ave_factor']:g}; "
                 "dist = the larger |log10(factor / paper's)|")
    record.print(header())
    rows = []
    for beta in betas:
        row = measure(args.preset, PAPER.replace(step_fraction=beta))
        rows.append(row)
        record.print(line(f"beta {beta:g}", row))
    chosen = choose(rows)
    record.print("")
    if chosen is None:
        record.print(f"no beta of the grid passes both Fig. 11's shape and Fig. 12 within x{ps.FIG12_TOLERANCE:g}: "
                     "none chosen" + (", nothing written" if args.write else ""))
    else:
        beta = chosen["reading"]["step_fraction"]
        passing = [r["reading"]["step_fraction"] for r in rows
                   if r["fig11_shape"]["holds"] and r["fig12_verdict"]["holds"]]
        record.print(f"passing betas: {min(passing):g} to {max(passing):g} ({len(passing)} of {len(rows)}); "
                     f"chosen beta = {beta:g} (factors nearest the paper's, distance "
                     f"{chosen['fig12_verdict']['log10_distance']:.2f} decades); "
                     f"reproduce uses beta = {cee_reading.PAPER_STEP_FRACTION:g} now")
    shown = []
    if also or chosen is not None:
        record.print("\n" + header())
        paper = PAPER.replace(step_fraction=chosen["reading"]["step_fraction"]) if chosen else None
        for preset in [args.preset] + [p for p in also if p != args.preset]:
            for reading in ([paper] if paper else []) + [CONTROLLER]:
                row = measure(preset, reading)
                shown.append(row)
                record.print(line(f"{preset} {reading.name}", row))
    record.add_json("cee_reading.json", {"preset": args.preset, "betas": betas, "rows": rows, "shown": shown,
                                         "chosen_step_fraction": None if chosen is None else
                                         chosen["reading"]["step_fraction"],
                                         "rule": "fig11_shape and fig12_verdict hold; the smallest log10_distance"})
    if chosen is not None and args.write:
        write_step_fraction(chosen["reading"]["step_fraction"])
        record.print(f"wrote PAPER_STEP_FRACTION = {chosen['reading']['step_fraction']!r} into {READING_FILE}")
    record.write()
    return 1 if chosen is None else 0


if __name__ == "__main__":
    sys.exit(main())
