"""The issue-24 circle: does switching the gains when the tool engages pay on the bench?

    python -m benchmarks.studies.switch_circle --out DIR [--force] [--factors 0.5 1 2 3]
        [--shortlist 12] [--max-line-v 0.15] [--min-gain-margin-db 3] [--min-phase-margin-deg 15]

The case: the bench plant, a 10 mm circle at 10 pi mm/s (Circle-v2's, one pass after the
0.25 s ramp), a cutting-type load of LOAD_V per axis against the feed (the kernel's cutting
windows) from T_ON to T_OFF s. The settings: the tuned gains (contour_gym/shipped/tuned_gains.json)
with each of gamma, a, b, kappa, mu scaled by a factor of --factors, separately and jointly
(gain_grid.rich_grid). Every setting runs constant (with a full log: the steady command line,
sim/trace_metrics.steady_oscillation), and its eps*_ave in the cut and in the air is read off
the run (family_headroom.run_pairs' class_eps_ave_um). The schedules: the --shortlist best
settings in the air times the --shortlist best in the cut (ordered pairs, switched instantly at
the 10 ms decision on which the load comes on and goes off), each run whole.

The candidate rules, each reported: "runs" (not diverged, saturating on at most 1 % of the
samples); "+ line" (and the constant run's steady command line, over the whole constant-feed
part, at most --max-line-v V); "+ line per class" (instead the line over each class's stretches
of at least family_headroom.LINE_STRETCH_S, read alone: a setting is a candidate in the air if it
is quiet there, in the cut if it is quiet there, and the schedule's own run must be quiet in
both); "+ margins" on either (and the worst linearised axis loop on the bench at or above the
margin floor, gain_grid). The best constant must pass a rule in both classes.
Writes OUT/switch_circle.json and OUT/report.md.
"""
import argparse
from typing import Any, Dict, List, Optional, Sequence, Tuple

from baselines.policies import load_tuned_gains
from baselines.study_record import add_out_arguments, open_record
from benchmarks.studies import family_headroom as fh
from benchmarks.studies.helpers.gain_grid import (MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG, RICH_FACTORS,
                                                  below_floor, check_floor, rich_grid, setting_margins)
from contour_gym import contours
from contour_gym.sim.config import FeedConfig, bench_plant

LOAD_V = 1.2
T_ON, T_OFF = 0.6, 1.4
RADIUS_MM = 10.0
RULES = ("runs", "+ line", "+ line + margins", "+ line per class", "+ line per class + margins")


LOAD_KINDS = ("cutting", "fixed")


def circle_case(load_v: float = LOAD_V, t_on: float = T_ON, t_off: float = T_OFF, kind: str = "cutting") -> fh.Case:
    """(name, contour, feed, plant changes) of the issue's circle with its intermittent load (V, s):
    ``kind`` "cutting", load_v per axis against the feed (the kernel's cutting windows), or "fixed",
    load_v on each axis in a fixed direction (an intermittent load window, sim/loads)."""
    if kind not in LOAD_KINDS:
        raise ValueError(f"kind = {kind!r} must be one of {LOAD_KINDS}")
    if kind == "cutting":
        changes = {"cutting_level": (load_v, load_v), "cutting_windows": ((t_on, t_off),)}
    else:
        changes = {"load_windows": ((t_on, t_off, load_v, load_v),)}
    return (f"circle R{RADIUS_MM:g} + {load_v:g} V {kind} load {t_on:g}-{t_off:g} s",
            contours.make("circle", radius=RADIUS_MM), FeedConfig(), changes)


def quiet(m: Dict[str, Any], rule: str, max_line_v: float, cls: int) -> bool:
    """Whether a run passes a rule's line test in class ``cls`` (0 air, 1 cut): "+ line" rules read
    the whole constant-feed part's line, "per class" rules the line over that class's stretches."""
    if rule == "runs":
        return True
    v = m["class_line_v"][cls] if "per class" in rule else m["oscillation_v"]
    return v is not None and v <= max_line_v


def candidates(names: List[str], runs: List[Dict[str, Any]], margins: Dict[str, Dict], rule: str,
               max_line_v: float, floor: Tuple[float, float], cls: int = 0) -> List[str]:
    """The settings a rule admits in class ``cls`` (module docstring)."""
    low = set(below_floor(margins, *floor)) if "margins" in rule else set()
    return [n for n, m in zip(names, runs) if fh.acceptable(m) and quiet(m, rule, max_line_v, cls) and n not in low]


def entry(name: Any, m: Dict[str, Any], margins: Dict[str, Dict]) -> Dict[str, Any]:
    names = [name] if isinstance(name, str) else list(name)
    return dict(fh.summary(m), settings=names, class_eps_ave_um=m["class_eps_ave_um"], class_line_v=m["class_line_v"],
                chatter_v_per_sample=m["chatter_v_per_sample"], tracking_rms_um=m["tracking_rms_um"],
                margins=[margins[n] for n in names])


def study(factors: Sequence[float], shortlist: int, max_line_v: float, floor: Tuple[float, float],
          load_v: float = LOAD_V, kind: str = "cutting") -> Dict[str, Any]:
    case = circle_case(load_v, kind=kind)
    family = "machining" if kind == "cutting" else "disturbances"  # the class: the window's load on
    tuned = load_tuned_gains(fh.TUNED)
    table = rich_grid(tuned, factors)
    names = list(table)
    margins = setting_margins(table, bench_plant())
    const = fh.run_pairs(family, [case], [(n, n) for n in names], table, log=True)[0]
    by_name = dict(zip(names, const))
    out: Dict[str, Any] = {"case": case[0], "load_v": load_v, "load_kind": kind, "t_on_s": T_ON, "t_off_s": T_OFF,
                           "factors": list(factors), "n_settings": len(names), "shortlist": shortlist,
                           "max_line_v": max_line_v, "floor": {"gain_margin_db": floor[0], "phase_margin_deg": floor[1]},
                           "tuned": entry("x1", by_name["x1"], margins), "rules": {},
                           # every constant run, for the per-gain reading (um, V, dB, deg)
                           "constants": {n: {"eps_ave_um": m["contour_error_ave_um"], "air_um": m["class_eps_ave_um"][0],
                                             "cut_um": m["class_eps_ave_um"][1], "line_v": m["oscillation_v"],
                                             "air_line_v": m["class_line_v"][0], "cut_line_v": m["class_line_v"][1],
                                             "saturation": m["saturation_fraction"], "diverged": m["diverged"],
                                             "gain_margin_db": margins[n]["gain_margin_db"],
                                             "phase_margin_deg": margins[n]["phase_margin_deg"]}
                                         for n, m in by_name.items()}}
    for rule in RULES:
        ok_air, ok_cut = (candidates(names, const, margins, rule, max_line_v, floor, c) for c in (0, 1))
        ok = [n for n in ok_air if n in set(ok_cut)]
        best_c = min(ok, key=lambda n: by_name[n]["contour_error_ave_um"])
        air = sorted(ok_air, key=lambda n: by_name[n]["class_eps_ave_um"][0])[:shortlist]
        cut = sorted(ok_cut, key=lambda n: by_name[n]["class_eps_ave_um"][1])[:shortlist]
        pairs = [(a, c) for a in air for c in cut if a != c]
        runs = fh.run_pairs(family, [case], pairs, table, log=True)[0] if pairs else []
        # a schedule's own run must pass the rule's line test in both classes too
        pool = [((best_c, best_c), by_name[best_c])] + [
            (p, m) for p, m in zip(pairs, runs)
            if fh.acceptable(m) and ("per class" not in rule or (quiet(m, rule, max_line_v, 0)
                                                                and quiet(m, rule, max_line_v, 1)))]
        pair, _ = min(pool, key=lambda pm: pm[1]["contour_error_ave_um"])
        logged = fh.run_pairs(family, [case], [pair], table, log=True)[0][0]
        sched = entry(pair, logged, margins)
        best = entry(best_c, by_name[best_c], margins)
        out["rules"][rule] = {
            "n_candidates": len(ok), "n_air": len(ok_air), "n_cut": len(ok_cut), "best_constant": best, "schedule": sched,
            "best_in_air": entry(air[0], by_name[air[0]], margins), "best_in_cut": entry(cut[0], by_name[cut[0]], margins),
            "gain_pct": 100.0 * (1.0 - sched["contour_error_ave_um"] / best["contour_error_ave_um"]),
            "gain_vs_tuned_pct": 100.0 * (1.0 - sched["contour_error_ave_um"] / out["tuned"]["contour_error_ave_um"]),
            "gain_cost_pct": 100.0 * (1.0 - sched["cost"] / best["cost"])}
    return out


def _v(x: Any) -> str:
    return "-" if x is None else f"{x:.3g}"


def _row(label: str, e: Dict[str, Any]) -> str:
    air, cut = e["class_eps_ave_um"]
    mg = "; ".join(f"{m['gain_margin_db']:.1f} dB {m['phase_margin_deg']:.0f} deg" for m in e["margins"])
    return (f"| {label} | {' / '.join(e['settings'])} | {e['contour_error_ave_um']:.4g} | {air:.4g} | {cut:.4g} | "
            f"{e['contour_error_max_um']:.3g} | {e['oscillation_v']:.3g} ({_v(e['class_line_v'][0])} / "
            f"{_v(e['class_line_v'][1])}) | {e['saturation_fraction']:.3g} | "
            f"{e['cost']:.4g} | {mg} |")


def report(r: Dict[str, Any]) -> str:
    lines = [f"# Switching on the issue's circle: {r['case']}", "",
             f"{r['n_settings']} settings (tuned gains x {r['factors']} per gain, jointly); schedules among the "
             f"{r['shortlist']} best in the air x the {r['shortlist']} best in the cut. Line rule {r['max_line_v']:g} V; "
             f"margin floor {r['floor']['gain_margin_db']:g} dB / {r['floor']['phase_margin_deg']:g} deg (bench). "
             "eps* in um, lines in V.", ""]
    head = ("| row | setting(s) (air / cut) | eps*_ave | in the air | in the cut | eps*_max | line V (air / cut) | sat | "
            "cost | "
            "margins |")
    lines += [head, "|---|---|---|---|---|---|---|---|---|---|", _row("tuned gains", r["tuned"])]
    for rule, x in r["rules"].items():
        lines += [_row(f"{rule}: best constant", x["best_constant"]), _row(f"{rule}: best in the air", x["best_in_air"]),
                  _row(f"{rule}: best in the cut", x["best_in_cut"]), _row(f"{rule}: best schedule", x["schedule"])]
    lines += ["", "| rule | candidates (air, cut) | schedule vs best constant % | vs tuned % | in cost % |",
              "|---|---|---|---|---|"]
    for rule, x in r["rules"].items():
        lines.append(f"| {rule} | {x['n_candidates']} ({x['n_air']}, {x['n_cut']}) | {x['gain_pct']:.1f} | "
                     f"{x['gain_vs_tuned_pct']:.1f} | "
                     f"{x['gain_cost_pct']:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_out_arguments(p)
    p.add_argument("--factors", type=float, nargs="+", default=list(RICH_FACTORS))
    p.add_argument("--shortlist", type=int, default=12)
    p.add_argument("--load-v", type=float, default=LOAD_V, help="V per axis while the load is on")
    p.add_argument("--load-kind", choices=LOAD_KINDS, default="cutting",
                   help="cutting: against the feed (the kernel's cutting windows); fixed: a fixed direction")
    p.add_argument("--max-line-v", type=float, default=0.15)
    p.add_argument("--min-gain-margin-db", type=float, default=MIN_GAIN_MARGIN_DB)
    p.add_argument("--min-phase-margin-deg", type=float, default=MIN_PHASE_MARGIN_DEG)
    args = p.parse_args(argv)
    if not 1 <= args.shortlist <= 64:
        p.error(f"--shortlist = {args.shortlist!r} must be in [1, 64]")
    if not 0.0 < args.max_line_v <= 10.0:
        p.error(f"--max-line-v = {args.max_line_v!r} must be in (0, 10] V")
    try:
        check_floor(args.min_gain_margin_db, args.min_phase_margin_deg)
    except ValueError as e:
        p.error(str(e))
    record = open_record(p, args, module="benchmarks.studies.switch_circle", argv=argv, seeds={"noise_seed": 0})
    if not 0.0 <= args.load_v <= 9.0:
        p.error(f"--load-v = {args.load_v!r} must be in [0, 9] V (the rail is 10 V; 0: the control, the "
                "same windows and classes without the load)")
    r = study(args.factors, args.shortlist, args.max_line_v, (args.min_gain_margin_db, args.min_phase_margin_deg),
              args.load_v, args.load_kind)
    text = report(r)
    record.print(text)
    record.add_json("switch_circle.json", r)
    record.add_text("report.md", text)
    record.write()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
