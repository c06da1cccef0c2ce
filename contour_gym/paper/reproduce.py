"""`contour-gym reproduce`: run the paper's experiments, print them beside the paper, write files.

Writes DIR/reproduce.json (errors in micrometres), one CSV per table and PNG plots. The Fig. 13
and astroid runs also carry what a machinist reads (paper/machinist.py): the path deviation
(two-sided, um), the command's largest line between 50 Hz and 2 kHz (V, Hz), and, per preset and
controller, the stability margins of the linearised axis loops (``margins``, margins.csv).
"""
import csv
import json
import os
import sys
import time
from typing import Callable, Dict, List, Optional, Sequence, TextIO

from .. import contours
from . import experiments as ps
from .cee_reading import FIGURE_READINGS
from . import figures
from . import machinist
from ..viz import paths
from ..output_folder import claimed_out_dir, whole_folder
from ..progress import Progress
from ..kernels import layout as K
from ..sim.config import FeedConfig


def _flatten(row: Dict, prefix: str = "") -> Dict:
    flat = {}
    for key, value in row.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def write_csv(path: str, rows: List[Dict]) -> None:
    flat = [_flatten(r) for r in rows]
    fields = list(dict.fromkeys(k for r in flat for k in r))
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows(flat)


def _fmt_value(v) -> str:
    if isinstance(v, (tuple, list)):
        return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def print_table(title: str, rows: List[Dict], columns: Sequence[str], out: Optional[TextIO] = None) -> None:
    out = sys.stdout if out is None else out  # read at the call: a test may have replaced it
    flat = [_flatten(r) for r in rows]
    cells = [[_fmt(r.get(c, "")) for c in columns] for r in flat]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    print(f"\n{title}", file=out)
    print("  ".join(c.ljust(w) for c, w in zip(columns, widths)), file=out)
    for row in cells:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths)), file=out)


#: a comparison of policies on the held-out suite, given the evaluation seeds per case; baselines/
#: supplies the shipped policies' (`baselines.reproduction`), as the library cannot load them
Comparison = Callable[[int], Dict]


def reproduce(out_dir: str, quick: bool = False, presets: Sequence[str] = ("ideal", "lab", "bench"),
              show_progress: bool = True, out: Optional[TextIO] = None,
              comparison: Optional[Comparison] = None, force: bool = False) -> Dict:
    """Run every experiment; return the dict written to out_dir/reproduce.json. With
    ``comparison``, its result on the held-out suite (1 seed per case with ``quick``, else 3) is
    the JSON's ``heldout_comparison``. ``out_dir`` is a new folder (a standing one is replaced
    only with ``force``, and only if contour-gym wrote it), checked before any experiment runs
    and written whole (contour_gym.output_folder)."""
    with claimed_out_dir(out_dir, force, "reproduce", option="out_dir"):
        return _reproduce(out_dir, quick, presets, show_progress, sys.stdout if out is None else out, comparison)


def _reproduce(out_dir: str, quick: bool, presets: Sequence[str], show_progress: bool, out: TextIO,
               comparison: Optional[Comparison]) -> Dict:
    iterations = [1, 2, 3, 5, 10, 20] if quick else list(range(1, 21))
    sweep_ks = [1, 4, 8] if quick else None
    sweep_lags = (0.1, 1.0, 5.0) if quick else (0.1, 0.5, 1.0, 2.0, 5.0)
    steps = len(presets) * (4 if quick else 5) + sum(p in ("ideal", "bench") for p in presets) * (not quick) \
        + 3 + (comparison is not None)
    bar = Progress(steps, "reproduce", enabled=show_progress)
    started = time.perf_counter()
    result: Dict = {"quick": quick, "paper": ps.PAPER, "readings": readings_report(),
                    "fig11": [], "fig12": [], "fig13": [], "astroid": []}
    if not quick:
        result["astroid_iterations"] = []
        result["guard_study"] = []
    traces = {}
    for preset in presets:
        bar.step(f"{preset}: Fig. 11")
        result["fig11"] += ps.fig11(preset, iterations)
        bar.step(f"{preset}: Fig. 12")
        result["fig12"] += ps.fig12(preset)
        bar.step(f"{preset}: Fig. 13-14")
        rows, logs13 = ps.fig13(preset, log_every=1, trace=True)  # every sample: the command spectrum
        result["fig13"] += rows
        bar.step(f"{preset}: astroid")
        rows, logs_ast = ps.astroid(preset, log_every=5, trace=True)
        result["astroid"] += rows
        traces[preset] = (logs13, logs_ast)
        if not quick:
            bar.step(f"{preset}: astroid, N and Hessian")
            result["astroid_iterations"] += ps.astroid_iterations(preset)
            if preset in ("ideal", "bench"):
                bar.step(f"{preset}: Newton guard study")
                result["guard_study"] += ps.guard_study(preset)
    bar.step("stability margins of the axis loops")
    result["margins"] = [row for preset in presets for row in machinist.margin_rows(preset)]
    bar.step("estimator sweep")
    result["cee_sweep"] = ps.cee_sweep(lags=sweep_lags, radii_ks=sweep_ks)
    if comparison is not None:
        bar.step("held-out comparison of the shipped policies")
        result["heldout_comparison"] = comparison(1 if quick else 3)
    result["summary"] = summarize(result, presets)
    result["feasibility"] = feasibility_report(presets)
    result["calibration"] = calibration_report()
    bar.step("files and plots")
    with whole_folder(out_dir, "reproduce") as tmp:
        _write_files(tmp, result, traces, presets)
        bar.close()
        result["elapsed_s"] = time.perf_counter() - started
        with open(os.path.join(tmp, "reproduce.json"), "w") as fh:
            json.dump(result, fh, indent=1)
    report(result, out)
    print(f"\nwrote {out_dir}/reproduce.json, CSV files and PNG plots in {result['elapsed_s']:.1f} s", file=out)
    return result


def readings_report() -> Dict[str, Dict]:
    """The reading of the CEE each figure uses (cee_reading.FIGURE_READINGS), as plain dicts."""
    return {fig: reading.as_dict() for fig, reading in FIGURE_READINGS.items()}


def feasibility_report(presets: Sequence[str]) -> List[Dict]:
    """Peak feedforward of every paper and held-out case under each preset (feasibility.py)."""
    from ..envs.suites import heldout_cases, paper_cases
    from ..sim.feasibility import feasibility

    rows = []
    for preset in presets:
        for suite, cases in (("paper", paper_cases()), ("heldout", heldout_cases())):
            for name, curve, feed in cases:
                f = feasibility(curve, feed, preset)
                rows.append({"preset": preset, "suite": suite, "case": name, "peak_fraction": f["peak_fraction"],
                             "peak_feedforward_v": f["peak_feedforward_v"], "feasible": f["feasible"]})
    return rows


def calibration_report() -> Dict:
    """The bench preset's fitted and fixed effects with their documented ranges."""
    from ..sim.config import BENCH_CALIBRATION, BENCH_EFFECTS, BENCH_FIXED

    def row(name, value):
        return {"value": value, "range": BENCH_EFFECTS[name][1], "reason": BENCH_EFFECTS[name][0]}

    return {"fitted": {k: row(k, v) for k, v in BENCH_CALIBRATION.items()},
            "fixed": {k: row(k, v) for k, v in BENCH_FIXED.items() if k not in BENCH_CALIBRATION}}


def summarize(result: Dict, presets: Sequence[str]) -> Dict:
    summary = {}
    for preset in presets:
        f11 = [r for r in result["fig11"] if r["preset"] == preset]
        f12 = [r for r in result["fig12"] if r["preset"] == preset]
        f13 = [r for r in result["fig13"] if r["preset"] == preset]
        factors = ps.fig12_factors(f12)
        summary[preset] = {
            "fig11_shape": ps.fig11_shape(f11),
            "fig12": factors,
            "fig12_verdict": ps.fig12_verdict(factors),
            "fig13_mf_vs_vg": {s: ps.fig13_reductions(f13, s, "vg") for s in ("R_pi", "R_2pi")},
            "fig13_mf_vs_ismc": {s: ps.fig13_reductions(f13, s, "ismc") for s in ("R_pi", "R_2pi")},
            "fig13_vg_vs_ismc_ave_pct": {
                s: ps.fig13_reductions([dict(r, mf=r["vg"]) for r in f13], s, "ismc").get("ave_reduction_pct")
                for s in ("R_pi", "R_2pi")},
        }
    return summary


def _reading_note(result: Dict, fig: str) -> str:
    r = result.get("readings", {}).get(fig)
    return (f"; {r['name']} reading: warm start {r['warm_start']}, beta {r['step_fraction']:g}, "
            f"static {r['static_cee']}") if r else ""


def report(result: Dict, out: Optional[TextIO] = None) -> None:
    out = sys.stdout if out is None else out
    readings = result.get("readings", {})
    if readings:
        print("\nReadings of the paper's CEE (contour_gym.paper.cee_reading; docs/reproduction.md)", file=out)
        for name in dict.fromkeys(r["name"] for r in readings.values()):
            figs = ", ".join(f for f, r in readings.items() if r["name"] == name)
            print(f"  {name} ({figs}): {next(r['why'] for r in readings.values() if r['name'] == name)}", file=out)
    print_table("Fig. 11 (paper: " + ps.PAPER["fig11"] + _reading_note(result, "fig11") + ")", result["fig11"],
                ["preset", "reading", "iterations", "delta_max_um", "delta_ave_um"], out)
    print_table("Fig. 12 (same run: Newton CEE in the loop, static CEE as monitor" + _reading_note(result, "fig12")
                + ")", result["fig12"],
                ["preset", "reading", "K", "static_cee", "static.delta_max_um", "static.delta_ave_um",
                 "newton.delta_max_um", "newton.delta_ave_um"], out)
    print_table("Fig. 13 (eps* in um" + _reading_note(result, "fig13") + ")", result["fig13"],
                ["preset", "reading", "set", "K", "mf.contour_error_max_um", "mf.contour_error_ave_um",
                 "vg.contour_error_max_um", "vg.contour_error_ave_um",
                 "ismc.contour_error_max_um", "ismc.contour_error_ave_um"], out)
    print_table("Astroid, Fig. 15-17 (paper: " + ps.PAPER["astroid"] + _reading_note(result, "astroid") + ")",
                result["astroid"], ["preset", "reading", "controller", "cee", "delta_max_um", "delta_ave_um", "contour_error_max_um",
                 "contour_error_ave_um", "monitor.delta_max_um", "diverged"], out)
    if result.get("guard_study"):
        print_table("Newton guard study (MF-ISMC for several windows against VG-CCC)", result["guard_study"],
                    ["preset", "contour", "omega", "controller", "window_mm", "contour_error_ave_um",
                     "contour_error_max_um", "contour_error_true_ave_um", "chatter_v_per_sample", "diverged"], out)
        from ..sim.config import NewtonConfig
        for w in ps.GUARD_WINDOWS_MM:
            v = ps.guard_verdict(result["guard_study"], w)
            mark = " (the default)" if w == NewtonConfig().window_mm else ""
            print(f"  window {w:g} mm{mark}: MF-ISMC beats VG-CCC in eps*_ave in "
                  f"{v['cases'] - len(v['mf_not_better'])} of {v['cases']} cases"
                  + (f"; not in: {', '.join(v['mf_not_better'])}" if v["mf_not_better"] else ""), file=out)
    print_table("Fig. 13 runs as a machinist reads them: path deviation (two-sided, um) and the largest "
                "command line, 50 Hz - 2 kHz (V, Hz)", result["fig13"],
                ["preset", "set", "K"] + [f"{c}.{k}" for c in ("mf", "vg", "ismc")
                                          for k in ("path_deviation_max_um", "oscillation_v", "oscillation_hz")], out)
    print_table("Astroid as a machinist reads it (eps* looks one way; the path deviation sees the cusps cut short)",
                result["astroid"], ["preset", "controller", "cee", "contour_error_true_max_um", "path_deviation_max_um",
                                    "path_deviation_mean_um", "oscillation_v", "oscillation_hz"], out)
    if result.get("margins"):
        worst = machinist.worst_margins(result["margins"])
        print_table("Stability margins of the linearised axis loops, the paper's gains (the worst loop; "
                    "margins.csv has every loop)",
                    [{"preset": p, "controller": c, **w} for (p, c), w in worst.items()],
                    ["preset", "controller", "gain_margin_db", "phase_margin_deg", "crossover_hz", "stable"], out)
    print_table("Estimator sweep (no controller)", result["cee_sweep"],
                ["contour", "lag_mm", "cee", "delta_max_um", "delta_ave_um"], out)
    comp = result.get("heldout_comparison")
    if comp:
        means = {}
        for row in comp["table"]:
            means.setdefault(row["policy"], []).append(row["contour_error_ave_um"])
        print(f"\nHeld-out suite, bench preset, {comp['seeds']} seed(s): mean eps*_ave over the contours (um)", file=out)
        for policy, values in means.items():
            print(f"  {policy:12s} {sum(values) / len(values):8.3f}", file=out)
    over = [r for r in result.get("feasibility", []) if not r["feasible"]]
    print(f"\nFeasibility: {len(result.get('feasibility', [])) - len(over)} of {len(result.get('feasibility', []))} "
          "paper and held-out cases need at most 90 % of u_max of feedforward", file=out)
    for r in over:
        print(f"  OVER THE LIMIT: {r['preset']} {r['suite']} {r['case']}: peak {100 * r['peak_fraction']:.0f} % of u_max",
              file=out)
    cal = result.get("calibration")
    if cal:
        print("\nBench calibration (benchmarks/calibration/calibrate_bench.py): fitted effects, with their documented ranges", file=out)
        for name, r in cal["fitted"].items():
            print(f"  {name:22s} {_fmt_value(r['value']):22s} range {r['range']}", file=out)
        print("  fixed (representative, not fitted): " + ", ".join(
            f"{k} = {_fmt_value(r['value'])}" for k, r in cal["fixed"].items()), file=out)
    print("\nSummary against the paper", file=out)
    paper13 = ps.PAPER["fig13"]
    for preset, s in result["summary"].items():
        shape = s.get("fig11_shape")
        if shape:
            marks = {k: "yes" if shape[k] else "no" for k in ("ave_near_zero_from_5", "max_falls_to_10",
                                                              "no_gain_beyond_10")}
            print(f"  {preset}: Fig. 11 delta_max at N = 1/5/10/20: "
                  + " / ".join(f"{v:.3g}" for v in shape["delta_max_um"].values())
                  + f" um; the paper's shape {'holds' if shape['holds'] else 'does not hold'} (delta_ave near zero "
                  f"from N = 5: {marks['ave_near_zero_from_5']}, delta_max falling to N = 10: "
                  f"{marks['max_falls_to_10']}, no gain beyond: {marks['no_gain_beyond_10']})", file=out)
        f12 = s["fig12"]
        verdict = s.get("fig12_verdict", {})
        within = ("; within x10 of both" if verdict.get("holds") else "; not within x10 of both") if verdict else ""
        print(f"  {preset}: Fig. 12 static/Newton delta_max x{f12['delta_max_factor']:.3g} (paper x37), "
              f"delta_ave x{f12['delta_ave_factor']:.3g} (paper x81){within}; Newton delta_max at the "
              f"{ps.DELTA_FLOOR_UM:g} um round-off floor in {f12['newton_at_floor']} of {f12['rows']} runs", file=out)
        for set_name in ("R_pi", "R_2pi"):
            red = s["fig13_mf_vs_vg"][set_name]
            if red:
                p = paper13[set_name]
                print(f"  {preset}: Fig. 13 {set_name}: MF lowers eps*_max by {red['max_reduction_pct']:.0f} % "
                      f"(paper {p['max_reduction_pct']:.0f} %) and eps*_ave by {red['ave_reduction_pct']:.0f} % "
                      f"(paper {p['ave_reduction_pct']:.0f} %) against VG; VG lowers eps*_ave by "
                      f"{s['fig13_vg_vs_ismc_ave_pct'][set_name]:.0f} % against plain ISMC", file=out)


def _write_files(out_dir: str, result: Dict, traces: Dict, presets: Sequence[str]) -> None:
    for key in ("fig11", "fig12", "fig13", "astroid", "cee_sweep", "astroid_iterations", "guard_study", "margins"):
        if result.get(key):
            write_csv(os.path.join(out_dir, f"{key}.csv"), result[key])
    if result.get("heldout_comparison"):
        write_csv(os.path.join(out_dir, "heldout_comparison.csv"), result["heldout_comparison"]["table"])
    figures.plot_fig11(os.path.join(out_dir, "fig11.png"), result["fig11"])
    figures.plot_fig12(os.path.join(out_dir, "fig12.png"), result["fig12"])
    figures.plot_fig13(os.path.join(out_dir, "fig13.png"), result["fig13"])
    figures.plot_cee_sweep(os.path.join(out_dir, "cee_sweep.png"), result["cee_sweep"])
    curve = contours.make("astroid", a=ps.ASTROID_A)
    for preset in presets:
        logs13, logs_ast = traces[preset]
        for set_name, k_ in (("R_pi", 8), ("R_2pi", 4)):
            pick = {lab: logs13[(set_name, k_, short)] for short, lab in (("mf", "MF-ISMC"), ("vg", "VG-CCC"))
                    if (set_name, k_, short) in logs13}
            if pick:
                paths.plot_error_time(os.path.join(out_dir, f"fig14_{preset}_{set_name}.png"), pick,
                                      f"Fig. 14 ({preset}): {set_name}, K = {k_}")
                figures.plot_command_spectrum(os.path.join(out_dir, f"spectrum_{preset}_{set_name}.png"), pick,
                                              f"Command spectrum ({preset}): {set_name}, K = {k_}, after the "
                                              f"start ramp", FeedConfig().ramp_time)
        newton_mf = logs_ast[("mf-ismc", "newton (approx Hessian)")]
        figures.plot_estimation_error_time(os.path.join(out_dir, f"fig16_{preset}.png"), curve, newton_mf,
                                         f"Fig. 16 ({preset}): astroid, MF-ISMC run")
        pick = {"MF-ISMC (Newton CEE)": newton_mf, "VG-CCC (Koren CEE)": logs_ast[("vg-ccc", "koren")]}
        # on the tables' window: the samples after the start ramp, as every metric
        steady = {label: log[log[:, K.LOG_T] >= FeedConfig().ramp_time] for label, log in pick.items()}
        paths.plot_paths(os.path.join(out_dir, f"fig17_{preset}.png"), curve, steady,
                         f"Fig. 17 ({preset}): astroid, A = 40 mm, one turn in 2 s, after the start ramp")
        paths.plot_error_time(os.path.join(out_dir, f"astroid_error_{preset}.png"), pick,
                              f"Astroid contour error ({preset})")
