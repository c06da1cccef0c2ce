"""The `contour-gym` command: reproduce the paper, score a recorded trajectory, benchmark."""
import argparse
import json
import shlex
import sys
from typing import List, Optional

import numpy as np


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    reproduce(args.out, quick=args.quick, presets=args.presets, show_progress=not args.no_progress)
    return 0


def read_trajectory(path: str):
    """A CSV with a header naming the columns t, x, y (s, mm, mm); other columns are ignored."""
    with open(path) as fh:
        header = [h.strip() for h in fh.readline().strip().split(",")]
    missing = [c for c in ("t", "x", "y") if c not in header]
    if missing:
        raise ValueError(f"{path}: the header {header} lacks the column(s) {missing}; it needs t, x, y")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    cols = [header.index(c) for c in ("t", "x", "y")]
    t, x, y = (data[:, c] for c in cols)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError(f"{path}: t, x, y must all be finite numbers")
    return t, np.column_stack([x, y])


def _contour_from_args(args: argparse.Namespace):
    from . import contours

    params = {}
    for name in ("radius", "a", "r", "n"):
        value = getattr(args, name)
        if value is not None:
            params[name] = int(value) if name == "n" else value
    if args.points is not None:
        params["points"] = np.loadtxt(args.points, delimiter=",", ndmin=2)
        params["closed"] = not args.open
    return contours.make(args.contour, **params)


def _cmd_score(args: argparse.Namespace) -> int:
    from .metrics import trajectory_metrics

    contour = _contour_from_args(args)
    t, xy = read_trajectory(args.log)
    m = trajectory_metrics(contour, t, xy, exclude_before=args.exclude_before)
    m["contour_error_max_um"] = m["contour_error_max"] * 1e3
    m["contour_error_ave_um"] = m["contour_error_ave"] * 1e3
    m["contour"] = contour.describe()
    if args.json:
        print(json.dumps(m))
    else:
        print(f"{args.log}: {int(m['samples'])} samples against {contour.describe()}")
        print(f"  eps*_max = {m['contour_error_max_um']:.4f} um")
        print(f"  eps*_ave = {m['contour_error_ave_um']:.4f} um")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from .program_run import metrics_table, run_program

    result = run_program(args.program, args.out, policy=args.policy, plant=args.plant, pass_index=args.pass_index,
                         blend_tolerance=args.blend_tolerance, feedrate_override=args.feedrate_override,
                         seed=args.seed, force=args.force, command=args.command_line)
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


def _cmd_train(args: argparse.Namespace) -> int:
    from agents.train import train

    env_kwargs = json.loads(args.env_kwargs) if args.env_kwargs else None
    summary = train(args.algo, env_id=args.env, timesteps=args.timesteps, seed=args.seed, n_envs=args.n_envs,
                    env_kwargs=env_kwargs,
                    out=args.out, config=args.config, resume=args.resume, checkpoint_freq=args.checkpoint_freq,
                    eval_freq=args.eval_freq, progress_bar=not args.no_progress, max_minutes=args.max_minutes,
                    force=args.force, command_line=args.command_line)
    print(json.dumps({k: summary[k] for k in ("algo", "env_id", "num_timesteps", "command")}, indent=1))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="contour-gym", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("reproduce", help="run the paper's experiments and write tables and plots")
    p.add_argument("--quick", action="store_true", help="fewer points per experiment (under a minute)")
    p.add_argument("--out", default="reproduce_out", help="output folder (default: reproduce_out)")
    p.add_argument("--presets", nargs="+", default=["ideal", "lab", "bench"], choices=["ideal", "lab", "bench"])
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("score", help="contour-error metrics of a recorded trajectory (CSV with t, x, y in s, mm)")
    p.add_argument("log", help="CSV file with a header naming t, x, y")
    p.add_argument("--contour", required=True, help="circle, astroid, lemniscate, hypocycloid or spline")
    p.add_argument("--radius", type=float, help="circle radius (mm)")
    p.add_argument("--a", type=float, help="astroid or lemniscate size (mm)")
    p.add_argument("--r", type=float, help="hypocycloid rolling radius (mm)")
    p.add_argument("--n", type=float, help="hypocycloid cusps")
    p.add_argument("--points", help="spline points: a CSV of x,y rows (mm)")
    p.add_argument("--open", action="store_true", help="an open spline (default closed)")
    p.add_argument("--exclude-before", type=float, default=0.0, help="ignore samples before this time (s)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_score)

    p = sub.add_parser("evaluate", help="run policies over a suite of contours and seeds")
    p.add_argument("--policy", nargs="+", default=["reference"],
                   help="reference, ismc, vg-ccc, tuned, tuned:PATH, agent:PATH or pretrained (several allowed)")
    p.add_argument("--suite", default="test", help="test (held out; heldout is another name for it), validation "
                   "(the suite that chooses models), paper, or all (paper and test)")
    p.add_argument("--plant", default="bench",
                   help="bench (the calibrated bench preset, default), lab or ideal")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--out", default="evaluate_out")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("train", help="train a stable-baselines3 agent on the native vector env")
    p.add_argument("--algo", default="ppo", help="ppo, sac or td3")
    p.add_argument("--env", default="contour_gym/Randomized-v1")
    p.add_argument("--timesteps", type=int, default=None,
                   help="environment steps in all (default 100,000; on --resume, the run's own target)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-envs", type=int, default=8)
    p.add_argument("--out", default="runs/agent")
    p.add_argument("--config", default=None, help="a hyperparameter TOML file (default agents/hyperparams/ALGO.toml)")
    p.add_argument("--resume", default=None, help="a run folder to continue from its newest checkpoint")
    p.add_argument("--force", action="store_true", help="replace a run that already stands in --out")
    p.add_argument("--checkpoint-freq", type=int, default=20_000)
    p.add_argument("--eval-freq", type=int, default=20_000)
    p.add_argument("--max-minutes", type=float, default=None, help="stop training after this wall time")
    p.add_argument("--env-kwargs", default=None,
                   help='JSON keyword arguments of the env, e.g. \'{"controller": {"gamma": 5.2, "a": 80}}\'')
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("tune-gains", help="search constant gains with Optuna on the training scenarios")
    p.add_argument("--suite", default="train")
    p.add_argument("--trials", type=int, default=50)
    p.add_argument("--storage", default=None, help="an Optuna storage URL (default: sqlite file in --out)")
    p.add_argument("--study", default="contour-gym-fixed-gains")
    p.add_argument("--scenarios", type=int, default=16)
    p.add_argument("--plant", default="bench",
                   help="the training scenarios' plant: bench (default), lab, ideal, or randomized "
                        "(Randomized-v1's own plant draws around the bench preset)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="tune_out")
    p.add_argument("--no-progress", action="store_true")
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
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("bench", help="measure the kernel's and the environments' speed")
    p.add_argument("--json", action="store_true")
    p.add_argument("--quick", action="store_true")
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.command_line = "contour-gym " + shlex.join(argv)  # as typed, for the run's record
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"contour-gym {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
