"""Calibrate the bench preset to the paper's experiments (Fig. 13; Fig. 12 is reported).

Fits at most five of the bench effects (config.BENCH_EFFECTS), each inside its documented
range, so that the simulated MF-ISMC against VG-CCC reductions of eps*_max and eps*_ave on
R_pi and R_2pi come near the paper's (-29 %, -60 %, -27 %, -65 %). The loss is the sum of
squared residuals in units of 15 points (the target); a run that diverges is charged on top.

Fig. 12's static/Newton factors (x37, x81) are printed but not fitted: none of these effects
moves them. The estimation error compares an estimate with eps* of the position it was made
from, and on the closed-loop circles the Newton estimate is exact to round-off and the static
(Koren-Lo) one errs by at most about 1e-4 um: the simulated stage tracks far closer than the
paper's, and a static estimate errs only with the square of the tracking lag. The factors
are then 1e3-1e5, bounded only by round-off.

    python -m benchmarks.calibration.calibrate_bench --trials 120            # search, print the best and its residuals
    python -m benchmarks.calibration.calibrate_bench --trials 120 --write    # also write config.BENCH_CALIBRATION

Needs optuna (the `rl` extra). The other bench effects keep the values in
config.BENCH_FIXED: they are representative of such a stage, not fitted.
"""
import argparse
import os
import re
import sys
import time


from contour_gym.paper import experiments as ps
from contour_gym.sim.config import BENCH_EFFECTS, BENCH_FIXED, lab_plant
from contour_gym.output_folder import write_file_whole

FITTED = ("stiction_excess", "drive_bandwidth", "cee_delay_samples", "force_ripple", "friction_ripple")


def plant_from(params):
    """The bench plant for fitted parameter values (on top of the lab plant and BENCH_FIXED)."""
    fields = dict(BENCH_FIXED)
    for name in FITTED:
        value = params[name]
        if name == "cee_delay_samples":
            fields[name] = int(value)
        elif name == "drive_bandwidth":
            fields[name] = float(value)
        else:  # the same on both axes
            fields[name] = (float(value), float(value))
    return fields


def figures(fields):
    """Fig. 12 factors and Fig. 13 reductions for a bench plant given by its fields."""
    plant = lab_plant(**fields)
    f12 = ps.fig12_factors(ps.fig12(plant))
    rows13, _ = ps.fig13(plant)
    red = {s: ps.fig13_reductions(rows13, s, "vg") for s in ("R_pi", "R_2pi")}
    diverged = sum(r[c]["diverged"] for r in rows13 for c in ("mf", "vg", "ismc"))
    return f12, red, diverged


def residuals(red):
    paper13 = ps.PAPER["fig13"]
    res = {}
    for s in ("R_pi", "R_2pi"):
        for key in ("max_reduction_pct", "ave_reduction_pct"):
            res[f"{s} {key}"] = (red[s][key] - paper13[s][key]) / 15.0
    return res


def loss(fields):
    f12, red, diverged = figures(fields)
    res = residuals(red)
    return float(sum(r * r for r in res.values()) + 10.0 * diverged), f12, red, res


def write_calibration(fields, path):
    """Replace the BENCH_CALIBRATION literal in config.py (between its marker comments)."""
    text = open(path).read()
    body = "".join(f"    {k!r}: {v!r},\n" for k, v in fields.items() if k in FITTED)
    new = re.sub(r"(# calibration begins\n).*?(# calibration ends)", lambda m: m.group(1) + "BENCH_CALIBRATION: Dict[str, Any] = {\n" + body + "}\n" + m.group(2), text, flags=re.S)
    if not re.search(r"# calibration begins\n.*?# calibration ends", text, flags=re.S):
        raise SystemExit(f"no calibration markers found in {path}")
    write_file_whole(path, new)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=120)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--write", action="store_true", help="write the best fit into config.BENCH_CALIBRATION")
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error(f"--trials {args.trials} must be at least 1")
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)

    def objective(trial):
        params = {}
        for name in FITTED:
            low, high = BENCH_EFFECTS[name][1]
            if name == "cee_delay_samples":
                params[name] = trial.suggest_int(name, int(low), int(high))
            elif name == "drive_bandwidth":
                params[name] = trial.suggest_float(name, low, high, log=True)
            else:
                params[name] = trial.suggest_float(name, low, high)
        value, f12, red, res = loss(plant_from(params))
        print(f"trial {trial.number:3d} loss {value:8.3f} " + " ".join(f"{k}={v:.4g}" for k, v in params.items()),
              flush=True)
        return value

    started = time.perf_counter()
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=args.seed))
    study.optimize(objective, n_trials=args.trials)
    best = plant_from(study.best_params)
    value, f12, red, res = loss(best)
    print(f"\nbest of {args.trials} trials in {time.perf_counter() - started:.0f} s: loss {value:.3f}")
    for k in FITTED:
        print(f"  {k:20s} {best[k]!r:28s} range {BENCH_EFFECTS[k][1]}")
    paper13 = ps.PAPER["fig13"]
    for s in ("R_pi", "R_2pi"):
        for key in ("max_reduction_pct", "ave_reduction_pct"):
            print(f"  Fig. 13 {s} {key}: {red[s][key]:6.1f} (paper {paper13[s][key]:.0f})")
    for key in ("delta_max_factor", "delta_ave_factor"):
        print(f"  Fig. 12 {key}: x{f12[key]:.3g} (paper x{ps.PAPER['fig12'][key]:.0f}; not fitted, "
              f"Newton delta_max at round-off in {f12['newton_at_floor']} of {f12['rows']} runs)")
    if args.write:
        path = os.path.join(os.path.dirname(__file__), "..", "..", "contour_gym", "sim", "config.py")
        write_calibration(best, os.path.abspath(path))
        print(f"wrote BENCH_CALIBRATION into {os.path.abspath(path)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
