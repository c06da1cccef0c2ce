"""The `contour-gym` command: reproduce the paper, score a recorded trajectory, benchmark."""
import argparse
import functools
import json
import math
import os
import shlex
import sys
from typing import List, Optional

import numpy as np


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    reproduce(args.out, quick=args.quick, presets=args.presets, show_progress=not args.no_progress)
    return 0


def _contour_from_args(args: argparse.Namespace):
    from . import contours

    params = {}
    for name in ("radius", "a", "r", "n"):
        value = getattr(args, name)
        if value is not None:
            params[name] = value
    if args.points is not None:
        if not os.path.isfile(args.points):
            raise ValueError(f"--points {args.points!r} is not a file")
        params["points"] = np.loadtxt(args.points, delimiter=",", ndmin=2)
        params["closed"] = not args.open
    return contours.make(args.contour, **params)


def _score_target(args: argparse.Namespace):
    """(the path to score against, the default start interval excluded, s): the programmed
    path of a G-code pass (its metrics count from the first sample, as Toolpath-v0's), or a
    named contour (the envs' 0.25 s start ramp excluded)."""
    from . import contours
    from .config import FeedConfig

    if (args.gcode is None) == (args.contour is None):
        raise ValueError("give one of --contour NAME (with its parameters) or --gcode FILE.nc")
    if args.gcode is not None:
        if not os.path.isfile(args.gcode):
            raise ValueError(f"--gcode {args.gcode!r} is not a file")
        path = contours.from_gcode(args.gcode, pass_index=args.pass_index, blend_tolerance=0.0)
        return path, 0.0, f"{args.gcode} pass {args.pass_index} (programmed path)"
    contour = _contour_from_args(args)
    return contour, FeedConfig().ramp_time, str(contour.describe())


def _cmd_score(args: argparse.Namespace) -> int:
    from .log_score import apply_rigid, parse_log, read_text, register_rigid
    from .metrics import trajectory_metrics
    from .output_folder import check_out_dir

    target, default_exclude, described = _score_target(args)
    columns = args.columns.split(",") if args.columns else None
    out = check_out_dir(args.out, args.force) if args.out else None
    text, label = read_text(args.log)
    t, xy = parse_log(text, label, columns)
    exclude = default_exclude if args.exclude_before is None else args.exclude_before
    fit = None
    if args.register:
        fit = register_rigid(target, xy[t >= exclude] if np.any(t >= exclude) else xy)
        xy = apply_rigid(fit, xy)
    m = trajectory_metrics(target, t, xy, exclude_before=exclude)
    m["contour_error_max_um"] = m["contour_error_max"] * 1e3
    m["contour_error_ave_um"] = m["contour_error_ave"] * 1e3
    m["excluded_before_s"] = exclude
    m["contour"] = target.describe() if args.gcode is None else {"gcode": os.path.abspath(args.gcode),
                                                                  "pass_index": args.pass_index}
    if fit is not None:
        m["registration"] = {k: fit[k] for k in ("rotation_rad", "offset_x_mm", "offset_y_mm")}
    if out:
        _write_score(out, m, target, t, xy, exclude, f"{label} against {described}")
    if args.json:
        print(json.dumps(m))
        return 0
    print(f"{label}: {int(m['samples'])} samples from t = {exclude:g} s against {described}")
    if fit is not None:
        print(f"  registered: rotation {math.degrees(fit['rotation_rad']):.6g} deg, offset "
              f"({fit['offset_x_mm']:.6g}, {fit['offset_y_mm']:.6g}) mm")
    print(f"  {'contour error eps* ave':<28s} {m['contour_error_ave_um']:.4f} um")
    print(f"  {'contour error eps* max':<28s} {m['contour_error_max_um']:.4f} um")
    if out:
        print(f"wrote {out}/score.json, path_error.png and error_and_feed.png")
    return 0


def _write_score(out: str, m, target, t, xy, exclude, title) -> None:
    from .output_folder import write_whole
    from .toolpath_plots import plot_error_and_feed, plot_toolpath_error, speed_from_positions, travelled

    keep = t >= exclude
    t, xy = t[keep], xy[keep]
    dist = target.distance(xy)
    s = travelled(xy)  # the foot's path length is ambiguous where a closed pass meets its start
    speed = speed_from_positions(t, xy)

    def write_json(p):
        with open(p, "w") as fh:
            json.dump(m, fh, indent=1)

    write_whole(out, {"score.json": write_json,
                      "path_error.png": lambda p: plot_toolpath_error(p, target, xy, title),
                      "error_and_feed.png": lambda p: plot_error_and_feed(
                          p, s, 1e3 * dist, None, speed, title, xlabel="distance travelled by the stage (mm)")})


def _cmd_run(args: argparse.Namespace) -> int:
    from .program_run import metrics_table, run_program

    result = run_program(args.program, args.out, policy=args.policy, plant=args.plant, pass_index=args.pass_index,
                         blend_tolerance=args.blend_tolerance, feedrate_override=args.feedrate_override,
                         seed=args.seed, force=args.force, command=args.command_line, log_every=args.log_every)
    print(f"{args.program} pass {args.pass_index} under {args.policy} on the {args.plant} plant:")
    print(metrics_table(result["metrics"], result["feed_profile"]))
    print(f"wrote {args.out}/run.json, trajectory.csv, path_error.png and error_and_feed.png")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from . import bench

    forwarded = (["--json"] if args.json else []) + (["--quick"] if args.quick else [])
    return bench.main(forwarded)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from baselines.evaluation import evaluate, print_summary, write_outputs
    from .output_folder import check_out_dir

    check_out_dir(args.out, args.force)  # before the evaluation runs, not after
    rows, traces = evaluate(args.policy, suite=args.suite, plant=args.plant, seeds=args.seeds,
                            record=not args.no_plots, show_progress=not args.no_progress)
    print_summary(rows)
    write_outputs(args.out, rows, traces)
    print(f"wrote {args.out}/evaluate.json, evaluate.csv" + ("" if args.no_plots else " and PNG plots"))
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from baselines.tune import tune

    if args.suite != "train":
        raise ValueError(f"suite = {args.suite!r}: the tuner searches on the training scenarios ('train') only")
    result = tune(args.trials, storage=args.storage, study_name=args.study, out_dir=args.out,
                  n_scenarios=args.scenarios, seed=args.seed, show_progress=not args.no_progress,
                  plant=args.plant)
    print(json.dumps(result, indent=1))
    return 0


#: the most numba threads `train --kernel-threads` takes (a pool beyond the cores only contends)
MAX_KERNEL_THREADS = 256


def _train_in_child_with_kernel_threads(args: argparse.Namespace) -> Optional[int]:
    """With --kernel-threads N, the training runs in a child process started with
    NUMBA_NUM_THREADS=N, and this returns its exit code; None when this process's numba already
    has N threads (no child needed).

    numba reads the variable once, when it is imported, and this process imported it with the
    package, before the arguments were parsed (`numba.set_num_threads` at run time did not
    help two runs side by side: benchmarks/training_concurrency.py)."""
    n = args.kernel_threads
    if n is None:
        return None
    if not 1 <= n <= MAX_KERNEL_THREADS:
        raise ValueError(f"--kernel-threads = {n} must be in [1, {MAX_KERNEL_THREADS}]")
    import subprocess

    import numba

    if numba.config.NUMBA_NUM_THREADS == n:
        return None

    env = dict(os.environ, NUMBA_NUM_THREADS=str(n))
    child = subprocess.Popen([sys.executable, "-m", "contour_gym", *args.argv], env=env)
    try:
        return child.wait()
    except KeyboardInterrupt:  # the child got it too (same process group): let it save and stop
        return child.wait()


def _cmd_train(args: argparse.Namespace) -> int:
    from agents.train import train

    code = _train_in_child_with_kernel_threads(args)
    if code is not None:
        return code
    env_kwargs = json.loads(args.env_kwargs) if args.env_kwargs else None
    summary = train(args.algo, env_id=args.env, timesteps=args.timesteps, seed=args.seed, n_envs=args.n_envs,
                    env_kwargs=env_kwargs,
                    out=args.out, config=args.config, resume=args.resume, checkpoint_freq=args.checkpoint_freq,
                    eval_freq=args.eval_freq, progress_bar=not args.no_progress, max_minutes=args.max_minutes,
                    force=args.force, command_line=args.command_line)
    print(json.dumps({k: summary[k] for k in ("algo", "env_id", "num_timesteps", "command")}, indent=1))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(prog="contour-gym", description=__doc__)
    parser.add_argument("--version", action="version", version=f"contour-gym {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    # every subcommand's --help shows each option's default
    sub.add_parser = functools.partial(sub.add_parser, formatter_class=argparse.ArgumentDefaultsHelpFormatter)

    p = sub.add_parser("reproduce", help="run the paper's experiments and write tables and plots")
    p.add_argument("--quick", action="store_true", help="fewer points per experiment (under a minute)")
    p.add_argument("--out", default="reproduce_out", help="output folder (default: reproduce_out)")
    p.add_argument("--presets", nargs="+", default=["ideal", "lab", "bench"], choices=["ideal", "lab", "bench"],
                   help="the plant presets to run the experiments on")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("score", help="contour-error metrics of a recorded trajectory (CSV: time, x, y in s, mm)")
    p.add_argument("log", help="CSV file with a header naming time, x, y (t/time/time_s, x/x_mm, y/y_mm); - reads "
                   "standard input")
    p.add_argument("--gcode", help="score against this G-code program's programmed path")
    p.add_argument("--pass-index", type=int, default=0, help="the program's cutting pass (with --gcode)")
    p.add_argument("--contour", help="or a named contour: circle, astroid, lemniscate, hypocycloid or spline")
    p.add_argument("--radius", type=float, help="circle radius (mm)")
    p.add_argument("--a", type=float, help="astroid or lemniscate size (mm)")
    p.add_argument("--r", type=float, help="hypocycloid rolling radius (mm)")
    p.add_argument("--n", type=int, help="hypocycloid cusps (an integer >= 3)")
    p.add_argument("--points", help="spline points: a CSV of x,y rows (mm)")
    p.add_argument("--open", action="store_true", help="an open spline (default closed)")
    p.add_argument("--columns", help="the time, x and y column names, e.g. T,X,Y")
    p.add_argument("--register", action="store_true", help="fit a rigid rotation and offset of the log to the path")
    p.add_argument("--exclude-before", type=float, default=None,
                   help="ignore samples before this time (s); default as the envs' metrics: 0 for a program, "
                        "the 0.25 s start ramp for a named contour")
    p.add_argument("--out", help="a new folder for score.json and the plots")
    p.add_argument("--force", action="store_true", help="replace --out if it exists")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object instead of a table")
    p.set_defaults(func=_cmd_score)

    p = sub.add_parser("evaluate", help="run policies over a suite of contours and seeds")
    p.add_argument("--policy", nargs="+", default=["reference"],
                   help="reference, ismc, vg-ccc, tuned, tuned:PATH, agent:PATH or pretrained (several allowed)")
    p.add_argument("--suite", default="test", help="test (held out; heldout is another name for it), validation "
                   "(the suite that chooses models), toolpath (the held-out G-code programs), paper, or all "
                   "(paper and test)")
    p.add_argument("--plant", default="bench",
                   help="bench (the calibrated bench preset), lab or ideal")
    p.add_argument("--seeds", type=int, default=3, help="evaluation seeds per case (0 .. seeds - 1)")
    p.add_argument("--out", default="evaluate_out", help="a new folder (refused if it exists, unless --force)")
    p.add_argument("--force", action="store_true", help="replace --out if it exists (whole: no stale files stay)")
    p.add_argument("--no-plots", action="store_true", help="write the tables only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("train", help="train a stable-baselines3 agent on the native vector env")
    p.add_argument("--algo", default="ppo", help="ppo, sac or td3")
    p.add_argument("--env", default="contour_gym/Randomized-v1", help="the registered env id to train on")
    p.add_argument("--timesteps", type=int, default=None,
                   help="environment steps in all (default 100,000; on --resume, the run's own target)")
    p.add_argument("--seed", type=int, default=0, help="the training seed (model, env draws)")
    p.add_argument("--n-envs", type=int, default=8, help="stages of the native vector env")
    p.add_argument("--out", default="runs/agent", help="the run folder (refused if it holds a run; see --force)")
    p.add_argument("--config", default=None, help="a hyperparameter TOML file (default agents/hyperparams/ALGO.toml)")
    p.add_argument("--resume", default=None, help="a run folder to continue from its newest checkpoint")
    p.add_argument("--force", action="store_true", help="replace a run that already stands in --out")
    p.add_argument("--checkpoint-freq", type=int, default=20_000, help="env steps between checkpoints")
    p.add_argument("--eval-freq", type=int, default=20_000, help="env steps between validation-suite evaluations")
    p.add_argument("--max-minutes", type=float, default=None, help="stop training after this wall time")
    p.add_argument("--env-kwargs", default=None,
                   help='JSON keyword arguments of the env, e.g. \'{"controller": {"gamma": 5.2, "a": 80}}\'')
    p.add_argument("--kernel-threads", type=int, default=None,
                   help="numba threads of the simulation's parallel kernel (NUMBA_NUM_THREADS; default one per "
                        "core). 1 for each of two runs side by side on two cores")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("tune-gains", help="search constant gains with Optuna on the training scenarios")
    p.add_argument("--suite", default="train", help="the scenarios searched on: train (the training draws) only")
    p.add_argument("--trials", type=int, default=50, help="more trials to run (a study of the same name resumes); 0 reads the study's best back "
                   "into --out/tuned_gains.json without running any")
    p.add_argument("--storage", default=None, help="an Optuna storage URL, e.g. postgresql://user@host/db for workers on several "
                   "machines (default: the journal file tune.journal in --out, safe for several processes here)")
    p.add_argument("--study", default="contour-gym-fixed-gains", help="the Optuna study's name")
    p.add_argument("--scenarios", type=int, default=16, help="fixed training draws each trial simulates")
    p.add_argument("--plant", default="bench",
                   help="the training scenarios' plant: bench (default), lab, ideal, or randomized "
                        "(Randomized-v1's own plant draws around the bench preset)")
    p.add_argument("--seed", type=int, default=0, help="the sampler's seed (mixed with the host and process id, so workers differ)")
    p.add_argument("--out", default="tune_out", help="folder of tuned_gains.json (and of the default journal study)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_tune)

    p = sub.add_parser("run", help="simulate a G-code program (one cutting pass) under a policy")
    p.add_argument("program", help="a G-code file (G0-G3, G17, G20/G21, G90/G91, F)")
    p.add_argument("--policy", default="reference",
                   help="reference, tuned, pretrained, agent:PATH, tuned:PATH, vg-ccc or ismc")
    p.add_argument("--plant", default="bench", help="bench (default), lab or ideal")
    p.add_argument("--out", required=True, help="a new folder for run.json, trajectory.csv and the plots")
    p.add_argument("--force", action="store_true", help="replace --out if it exists")
    p.add_argument("--pass-index", type=int, default=0, help="which cutting pass (rapid moves separate passes)")
    p.add_argument("--blend-tolerance", type=float, default=0.01, help="corner blending tolerance (mm; 0 = stop)")
    p.add_argument("--feedrate-override", type=float, default=1.0, help="scale of the programmed F")
    p.add_argument("--seed", type=int, default=0, help="the position noise's seed")
    p.add_argument("--log-every", type=int, default=10, help="samples per trajectory row (10: 1 kHz; 1: 10 kHz)")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("bench", help="measure the kernel's and the environments' speed")
    p.add_argument("--json", action="store_true", help="print every figure as JSON")
    p.add_argument("--quick", action="store_true", help="shorter repeats (less precise)")
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.command_line = "contour-gym " + shlex.join(argv)  # as typed, for the run's record
    args.argv = argv
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"contour-gym {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
