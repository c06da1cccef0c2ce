"""Calibrate the bench preset to the paper's Fig. 13, with physics as a constraint.

Only the effects that Fig. 13 can identify are fitted: the CEE board's transport delay and the
servo drive's current-loop bandwidth (config.BENCH_FITTED). Their fit is a ridge (more delay
wants a faster drive), so the search is a full grid over both plausible ranges
(config.BENCH_EFFECTS), not a sampler that would wander along the ridge:

- the loss is the sum of squared residuals of the four Fig. 13 reductions (MF-ISMC against
  VG-CCC, eps*_max and eps*_ave on R_pi and R_2pi) in units of 15 points (the target);
- a candidate is rejected when its closed loop sings: a command spectral line of
  LIMIT_CYCLE_V or more between 50 Hz and 2 kHz (sim/spectrum.py) over the constant-feed part of
  any R_pi or R_2pi circle, under the paper's gains (MF-ISMC), VG-CCC or the tuned gains;
- every other bench effect is fixed at the representative value of config.BENCH_FIXED, and the
  script reports each effect's loss profile over its range at the best fit, so a reader sees
  which effects the figures identify (a profile that moves the loss by less than 0.1 does not).

The shipped fit is the quiet candidate with the widest margin from the limit cycle among those
whose loss ties the best quiet loss (within LOSS_TIE). When no quiet candidate reaches Fig. 13
within 15 points (loss <= 4), that one is still shipped and the frontier (the best loss per
delay, quiet and in all) is the stated miss.

    python -m benchmarks.calibration.calibrate_bench --out DIR            # grid, profiles, frontier
    python -m benchmarks.calibration.calibrate_bench --out DIR --write    # also write BENCH_CALIBRATION

Writes DIR/calibration.json (every grid point with its residuals and loudest line, the best fit's
every line, the frontier, the profiles), DIR/frontier.png, report.txt and meta.json, whole;
--write then replaces the BENCH_CALIBRATION literal in sim/config.py.
"""
import argparse
import json
import math
import os
import re
import sys
import time
from typing import Dict, List

import numpy as np

from contour_gym import contours
from contour_gym.kernels import layout as K
from baselines.study_record import add_out_arguments, open_record
from contour_gym.output_folder import write_file_whole
from contour_gym.paper import experiments as ps
from contour_gym.sim.batch import Batch, StageSpec
from contour_gym.sim.cases import REFERENCE_SETS
from contour_gym.sim.config import (BENCH_EFFECTS, BENCH_FITTED, BENCH_FIXED, ControllerConfig, FeedConfig,
                                    lab_plant)
from contour_gym.sim.trace_metrics import steady_oscillation

#: a command line this large (V, peak) between 50 Hz and 2 kHz is a limit cycle, not contouring
LIMIT_CYCLE_V = 0.15
#: the loss of a fit whose every reduction is within 15 points of the paper's
WITHIN_15_POINTS = 4.0
#: losses closer than this are a tie (one reduction 4 points off moves the loss by about 0.07 to 1)
LOSS_TIE = 1.0
SETS = ("R_pi", "R_2pi")
MODULE = "benchmarks.calibration.calibrate_bench"
CONFIG_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "contour_gym", "sim", "config.py")
TUNED_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "contour_gym", "shipped",
                          "tuned_gains.json")


def tuned_controller() -> ControllerConfig:
    """MF-ISMC with the shipped tuned gains (the gains every later figure starts from)."""
    with open(TUNED_PATH) as fh:
        gains = json.load(fh)["gains"]
    return ControllerConfig(kind="mf-ismc", gamma=gains["gamma"], a=gains["a"], b=gains["b"],
                            kappa=gains["kappa"], mu=gains["mu"])


CONTROLLERS = {"mf": lambda: ControllerConfig(kind="mf-ismc"), "vg": lambda: ControllerConfig(kind="vg-ccc"),
               "ismc": lambda: ControllerConfig(kind="ismc"), "tuned": tuned_controller}
#: the controllers whose closed loop must be quiet (ISMC is reported, not constrained)
QUIET = ("mf", "vg", "tuned")


def bench_fields(params: Dict) -> Dict:
    """The bench plant's fields for fitted values on top of the lab plant and BENCH_FIXED."""
    fields = dict(BENCH_FIXED)
    fields["cee_delay_samples"] = int(params["cee_delay_samples"])
    fields["drive_bandwidth"] = float(params["drive_bandwidth"])
    for name, value in params.items():  # a profile sets one more effect
        if name not in BENCH_FITTED:
            fields[name] = value
    return fields


def constant_feed_lines(log: np.ndarray, feed: FeedConfig) -> Dict[str, float]:
    """The largest command line after the feed's start ramp (sim/trace_metrics); a run whose
    command turned non-finite, or too short for a spectrum, counts as infinitely loud."""
    finite = np.isfinite(log[:, K.LOG_T])
    if not np.all(np.isfinite(log[finite][:, [K.LOG_U1, K.LOG_U2]])):
        return {"oscillation_v": float("inf"), "oscillation_hz": float("nan"), "oscillation_axis": float("nan")}
    line = steady_oscillation(log, feed)
    if not np.isfinite(line["oscillation_v"]):
        line["oscillation_v"] = float("inf")
    return line


def figures(fields: Dict) -> Dict:
    """Fig. 13 reductions, every run's command line, and divergences for one bench plant."""
    plant = lab_plant(**fields)
    keys, specs = [], []
    for set_name in SETS:
        for k_, omega, radius in REFERENCE_SETS[set_name]:
            for short, make in CONTROLLERS.items():
                keys.append((set_name, k_, short))
                specs.append(StageSpec(contours.make("circle", radius=radius), FeedConfig(omega=omega), plant,
                                       make()))
    batch = Batch(specs, parallel=True)
    logs = batch.run(log_every=1)
    metrics = batch.metrics()
    rows: Dict = {}
    lines: List[Dict] = []
    diverged = 0
    for (set_name, k_, short), m, log, spec in zip(keys, metrics, logs, specs):
        row = rows.setdefault((set_name, k_), {"set": set_name, "K": k_})
        row[short] = {"contour_error_max_um": 1e3 * m["contour_error_max"],
                      "contour_error_ave_um": 1e3 * m["contour_error_ave"]}
        diverged += int(m["diverged"] > 0 and short in QUIET)
        line = constant_feed_lines(log, spec.feed)
        lines.append({"set": set_name, "K": k_, "controller": short, **line})
    rows = list(rows.values())
    reductions = {s: ps.fig13_reductions(rows, s, "vg") for s in SETS}
    loudest = max((ln for ln in lines if ln["controller"] in QUIET), key=lambda ln: ln["oscillation_v"])
    return {"reductions": reductions, "lines": lines, "loudest": loudest, "diverged": diverged}


def residuals(reductions: Dict) -> Dict[str, float]:
    paper13 = ps.PAPER["fig13"]
    return {f"{s} {key}": (reductions[s][key] - paper13[s][key]) / 15.0
            for s in SETS for key in ("max_reduction_pct", "ave_reduction_pct")}


def evaluate(params: Dict) -> Dict:
    """One candidate: its loss, residuals, loudest line and whether it is quiet."""
    fig = figures(bench_fields(params))
    res = residuals(fig["reductions"])
    loss = float(sum(r * r for r in res.values()))
    quiet = fig["loudest"]["oscillation_v"] < LIMIT_CYCLE_V and fig["diverged"] == 0
    return {"params": dict(params), "loss": loss, "residuals": res, "reductions": fig["reductions"],
            "loudest": fig["loudest"], "lines": fig["lines"], "diverged": fig["diverged"], "quiet": bool(quiet)}


def grid(delays: List[int], bandwidths: List[float]) -> List[Dict]:
    points = []
    for d in delays:
        for w in bandwidths:
            point = evaluate({"cee_delay_samples": d, "drive_bandwidth": w})
            points.append(point)
            loud = point["loudest"]
            print(f"delay {d} w {w:8.0f} rad/s ({w / (2 * math.pi):6.0f} Hz): loss {point['loss']:7.3f} "
                  f"loudest {loud['oscillation_v']:.3f} V at {loud['oscillation_hz']:.0f} Hz "
                  f"({loud['controller']} {loud['set']} K={loud['K']}) {'quiet' if point['quiet'] else 'SINGS'}",
                  flush=True)
    return points


def choose(points: List[Dict]) -> Dict:
    """The shipped fit: among the quiet candidates whose loss is within LOSS_TIE of the best quiet
    loss (the figures cannot tell them apart), the one with the quietest loudest line (the widest
    margin from the limit cycle, so a randomized plant drawn around it does not straddle it)."""
    quiet = [p for p in points if p["quiet"]]
    if not quiet:
        raise SystemExit("no candidate of the grid is quiet: widen the ranges or lower the gains")
    best_loss = min(p["loss"] for p in quiet)
    tied = [p for p in quiet if p["loss"] <= best_loss + LOSS_TIE]
    return min(tied, key=lambda p: p["loudest"]["oscillation_v"])


def profiles(best: Dict, points: int) -> Dict[str, List[Dict]]:
    """Each bench effect's loss over its plausible range with the rest at the best fit."""
    out = {}
    base = dict(best["params"])
    for name, (_, (low, high)) in BENCH_EFFECTS.items():
        pair = isinstance(getattr(lab_plant(), name), tuple)
        rows = []
        for value in np.linspace(low, high, points):
            params = dict(base)
            if name == "cee_delay_samples":
                params[name] = int(round(value))
            else:
                params[name] = (float(value), float(value)) if pair else float(value)
            point = evaluate(params)
            rows.append({"value": float(value), "loss": point["loss"], "quiet": point["quiet"],
                         "loudest_v": point["loudest"]["oscillation_v"]})
        span = max(r["loss"] for r in rows) - min(r["loss"] for r in rows)
        out[name] = {"rows": rows, "loss_span": span, "fitted": name in BENCH_FITTED}
        print(f"profile {name:24s} loss span {span:7.3f} over {low:g}..{high:g}"
              f" ({'fitted' if name in BENCH_FITTED else 'fixed at ' + repr(BENCH_FIXED.get(name))})", flush=True)
    return out


def frontier(points: List[Dict]) -> List[Dict]:
    """Per delay: the best loss over all bandwidths and over the quiet ones."""
    out = []
    for d in sorted({p["params"]["cee_delay_samples"] for p in points}):
        at = [p for p in points if p["params"]["cee_delay_samples"] == d]
        quiet = [p for p in at if p["quiet"]]
        best = min(at, key=lambda p: p["loss"])
        best_quiet = min(quiet, key=lambda p: p["loss"]) if quiet else None
        out.append({"cee_delay_samples": d, "best_loss": best["loss"],
                    "best_bandwidth": best["params"]["drive_bandwidth"], "best_is_quiet": best["quiet"],
                    "best_quiet_loss": best_quiet["loss"] if best_quiet else None,
                    "best_quiet_bandwidth": best_quiet["params"]["drive_bandwidth"] if best_quiet else None})
    return out


def plot_frontier(points: List[Dict], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    delays = sorted({p["params"]["cee_delay_samples"] for p in points})
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    cmap = plt.get_cmap("viridis")
    for i, d in enumerate(delays):
        at = sorted((p for p in points if p["params"]["cee_delay_samples"] == d),
                    key=lambda p: p["params"]["drive_bandwidth"])
        hz = [p["params"]["drive_bandwidth"] / (2 * math.pi) for p in at]
        colour = cmap(i / max(len(delays) - 1, 1))
        axes[0].plot(hz, [p["loss"] for p in at], "-", color=colour, label=f"delay {d}")
        axes[0].plot([h for h, p in zip(hz, at) if not p["quiet"]], [p["loss"] for p in at if not p["quiet"]],
                     "x", color=colour)
        axes[1].plot(hz, [p["loudest"]["oscillation_v"] for p in at], "-", color=colour, label=f"delay {d}")
    axes[0].axhline(WITHIN_15_POINTS, color="k", ls=":", lw=1)
    axes[0].set(xscale="log", yscale="log", xlabel="drive current-loop bandwidth (Hz)",
                ylabel="Fig. 13 loss (residuals in 15 points, squared)",
                title="Fit to Fig. 13 (x: the loop sings; dotted: within 15 points)")
    axes[1].axhline(LIMIT_CYCLE_V, color="k", ls=":", lw=1)
    axes[1].set(xscale="log", yscale="log", xlabel="drive current-loop bandwidth (Hz)",
                ylabel="largest command line 50 Hz-2 kHz (V)",
                title="Loudest line (paper's gains, VG-CCC, tuned gains)")
    axes[0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def write_calibration(params: Dict, path: str) -> None:
    """Replace the BENCH_CALIBRATION literal in config.py (between its marker comments)."""
    text = open(path).read()
    if not re.search(r"# calibration begins\n.*?# calibration ends", text, flags=re.S):
        raise SystemExit(f"no calibration markers found in {path}")
    body = "".join(f"    {k!r}: {params[k]!r},\n" for k in BENCH_FITTED)
    new = re.sub(r"(# calibration begins\n).*?(# calibration ends)",
                 lambda m: m.group(1) + "BENCH_CALIBRATION: Dict[str, Any] = {\n" + body + "}\n" + m.group(2),
                 text, flags=re.S)
    write_file_whole(path, new)


def _strip_lines(point: Dict) -> Dict:
    return {k: v for k, v in point.items() if k != "lines"}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bandwidths", type=int, default=13, help="grid points over the bandwidth range (log)")
    parser.add_argument("--profile-points", type=int, default=5, help="points per effect's loss profile")
    parser.add_argument("--write", action="store_true", help="write the best quiet fit into BENCH_CALIBRATION")
    add_out_arguments(parser)
    args = parser.parse_args(argv)
    for name in ("bandwidths", "profile_points"):
        if getattr(args, name) < 2:
            parser.error(f"--{name.replace('_', '-')} {getattr(args, name)} must be at least 2")
    record = open_record(parser, args, module=MODULE, argv=argv, seeds={"noise_seed": 0}, inputs=[TUNED_PATH])
    started = time.perf_counter()
    d_lo, d_hi = BENCH_EFFECTS["cee_delay_samples"][1]
    w_lo, w_hi = BENCH_EFFECTS["drive_bandwidth"][1]
    delays = list(range(int(d_lo), int(d_hi) + 1))
    bandwidths = [float(w) for w in np.geomspace(w_lo, w_hi, args.bandwidths)]
    points = grid(delays, bandwidths)
    best = choose(points)
    prof = profiles(best, args.profile_points)
    front = frontier(points)
    result = {
        "best": _strip_lines(best), "best_lines": best["lines"], "loss_tie": LOSS_TIE,
        "within_15_points": best["loss"] <= WITHIN_15_POINTS,
        "best_loud": _strip_lines(min(points, key=lambda p: p["loss"])),
        "frontier": front, "profiles": prof, "grid": [_strip_lines(p) for p in points],
        "limit_cycle_v": LIMIT_CYCLE_V, "fixed": {k: v for k, v in BENCH_FIXED.items() if k not in BENCH_FITTED},
        "paper_fig13": ps.PAPER["fig13"], "elapsed_s": time.perf_counter() - started,
    }
    record.add_json("calibration.json", result)
    record.add_file("frontier.png", lambda path: plot_frontier(points, path))
    record.print(f"shipped fit (quiet, widest margin among the tied): delay {best['params']['cee_delay_samples']} samples, drive "
                 f"{best['params']['drive_bandwidth']:.0f} rad/s: loss {best['loss']:.3f} "
                 f"({'within' if result['within_15_points'] else 'NOT within'} 15 points)")
    paper13 = ps.PAPER["fig13"]
    for s in SETS:
        for key in ("max_reduction_pct", "ave_reduction_pct"):
            record.print(f"  Fig. 13 {s} {key}: {best['reductions'][s][key]:6.1f} (paper {paper13[s][key]:.0f})")
    loud = best["loudest"]
    record.print(f"  loudest line {loud['oscillation_v']:.3f} V at {loud['oscillation_hz']:.0f} Hz "
                 f"({loud['controller']} {loud['set']} K={loud['K']})")
    record.print("frontier (best loss per delay over the bandwidth grid, and the best quiet one):")
    for row in front:
        q = row["best_quiet_loss"]
        record.print(f"  delay {row['cee_delay_samples']}: {row['best_loss']:.3f} at {row['best_bandwidth']:.0f} rad/s"
                     f" {'(quiet)' if row['best_is_quiet'] else '(sings)'}; quiet best "
                     + (f"{q:.3f} at {row['best_quiet_bandwidth']:.0f} rad/s" if q is not None else "none"))
    for name, p in prof.items():
        record.print(f"  profile {name:24s} loss span {p['loss_span']:.3f} ({'fitted' if p['fitted'] else 'fixed'})")
    record.write()
    if args.write:
        write_calibration(best["params"], os.path.abspath(CONFIG_PATH))
        print(f"wrote BENCH_CALIBRATION into {os.path.abspath(CONFIG_PATH)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
