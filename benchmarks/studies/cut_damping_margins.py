"""In the cut with a fixed spindle speed: the process damping's effect on the axis loops' margins.

    python -m benchmarks.studies.cut_damping_margins --out DIR [--force] [--feed 31.4159]
        [--tuned contour_gym/shipped/tuned_gains.json] [--factors 1 2 3 4]

The bench plant (config.bench_plant), the aluminium cut of sim/cutting.py's defaults (a 3 mm
two-flute end mill) with spindle="fixed": the load level (max(v, 0) / v_nom)^(1 - m_c), whose
slope c = (1 - m_c) level / v_nom (V s/mm) at the feed --feed = v_nom (mm/s; by default the
Circle-v2 circle's 10 pi mm/s) gives each axis fed along itself tau' = tau / (1 + k c),
k' = k / (1 + k c) (margins.cut_plant). The settings: the tuned gains with a and b both times
each of --factors. Per setting the worst loop's margins (margins.margin_summary) in the air, and
in the cut: the tangent loops on the cut's plant (the axis fed along itself), and every loop on a
45 deg path (T_i^2 = 1/2 on both axes, cross terms left out); an axis normal to the path sees no
damping (T_i = 0), so its normal loop keeps the air's margins. The margin floor is gain_grid's.
Writes OUT/cut_damping_margins.json and OUT/report.md.
"""
import argparse
import math
from typing import Any, Dict, List, Optional, Sequence

from baselines.policies import load_tuned_gains
from baselines.study_record import add_out_arguments, open_record
from benchmarks.studies.helpers.gain_grid import MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG
from contour_gym.sim.config import ControllerConfig, bench_plant
from contour_gym.sim.cutting import cutting_model
from contour_gym.sim.margins import axis_margins, cut_plant, margin_summary

FEED_MM_S = 10.0 * math.pi


def _worst(margins: Dict[str, Dict[str, Dict[str, float]]], loops: Sequence[str]) -> Dict[str, float]:
    return margin_summary({axis: {lp: margins[axis][lp] for lp in loops} for axis in margins})


def study(tuned: str, feed: float, factors: Sequence[float]) -> Dict[str, Any]:
    """The plants (k, tau, c per axis) and, per factor on a and b, the margins in the air and the cut."""
    plant = bench_plant()
    model = cutting_model({"material": "aluminium", "spindle": "fixed"})
    cut = cut_plant(plant, model, feed)
    slant = cut_plant(plant, model, feed, direction=math.pi / 4)
    level = model.level(plant)
    slope = [model.feed_exponent * level[i] / feed for i in range(2)]
    gains = load_tuned_gains(tuned)
    rows: List[Dict[str, Any]] = []
    for f in factors:
        ctrl = ControllerConfig(**dict(gains, a=gains["a"] * f, b=gains["b"] * f))
        air = axis_margins(ctrl, plant)
        rows.append({"factor": f, "air": margin_summary(air), "air_tangent": _worst(air, ("tangent",)),
                     "air_normal": _worst(air, ("normal",)),
                     "cut_tangent": _worst(axis_margins(ctrl, cut), ("tangent",)),
                     "cut_45deg": margin_summary(axis_margins(ctrl, slant))})
    return {"feed_mm_s": feed, "model": model.describe(), "level_v": list(level), "slope_v_s_per_mm": slope,
            "k_c": [plant.k[i] * slope[i] for i in range(2)], "tau": list(plant.tau), "tau_cut": list(cut.tau),
            "tau_ratio": [cut.tau[i] / plant.tau[i] for i in range(2)], "k_cut": list(cut.k), "rows": rows,
            "pole_hz_air": [1.0 / (2.0 * math.pi * plant.tau[i]) for i in range(2)],
            "pole_hz_cut": [1.0 / (2.0 * math.pi * cut.tau[i]) for i in range(2)],
            "floor": {"gain_margin_db": MIN_GAIN_MARGIN_DB, "phase_margin_deg": MIN_PHASE_MARGIN_DEG}}


def report(r: Dict[str, Any]) -> str:
    m = r["model"]
    lines = [f"# Process damping in the cut (fixed spindle), bench plant, aluminium, {m['diameter']:g} mm "
             f"{m['flutes']}-flute, f_z {m['f_z']:g} mm at v_nom {r['feed_mm_s']:.4g} mm/s", "",
             f"e = 1 - m_c = {m['feed_exponent']:.3g}; level {r['level_v'][0]:.3g} / {r['level_v'][1]:.3g} V (x / y); "
             f"c = {r['slope_v_s_per_mm'][0]:.4g} / {r['slope_v_s_per_mm'][1]:.4g} V s/mm; k c = "
             f"{r['k_c'][0]:.3g} / {r['k_c'][1]:.3g}; tau'/tau = {r['tau_ratio'][0]:.3f} / {r['tau_ratio'][1]:.3f}",
             f"k'/tau' = k/tau (the force per mass is the air's): the velocity pole moves from "
             f"{r['pole_hz_air'][0]:.2f} / {r['pole_hz_air'][1]:.2f} Hz to {r['pole_hz_cut'][0]:.2f} / "
             f"{r['pole_hz_cut'][1]:.2f} Hz, below the crossovers (last column)",
             "", "Worst loop gain margin (dB) / phase margin (deg); floor "
             f"{r['floor']['gain_margin_db']:g} dB / {r['floor']['phase_margin_deg']:g} deg", "",
             "| a, b x | air (all) | air tangent | air normal | cut tangent | cut 45 deg (all) | crossover air / cut "
             "tangent (Hz) |", "|---|---|---|---|---|---|---|"]
    for row in r["rows"]:
        cells = [f"{row[k]['gain_margin_db']:.2f} / {row[k]['phase_margin_deg']:.1f}"
                 for k in ("air", "air_tangent", "air_normal", "cut_tangent", "cut_45deg")]
        cells.append(f"{row['air_tangent']['crossover_hz']:.1f} / {row['cut_tangent']['crossover_hz']:.1f}")
        lines.append(f"| {row['factor']:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Optional[Sequence[str]] = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_out_arguments(p)
    p.add_argument("--feed", type=float, default=FEED_MM_S, help="the operating feed v_nom (mm/s), in [1, 1e4]")
    p.add_argument("--tuned", default="contour_gym/shipped/tuned_gains.json")
    p.add_argument("--factors", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0])
    args = p.parse_args(argv)
    if not 1.0 <= args.feed <= 1e4:
        p.error(f"--feed = {args.feed} must be in [1, 1e4] mm/s")
    if not all(0.0 < f <= 100.0 for f in args.factors):
        p.error(f"--factors = {args.factors} must each be in (0, 100]")
    record = open_record(p, args, module="benchmarks.studies.cut_damping_margins", argv=argv,
                         inputs=[args.tuned])
    r = study(args.tuned, args.feed, args.factors)
    text = report(r)
    record.print(text)
    record.add_json("cut_damping_margins.json", r)
    record.add_text("report.md", text)
    record.write()


if __name__ == "__main__":
    main()
