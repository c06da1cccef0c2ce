"""The `contour-gym` command: reproduce the paper, score a recorded trajectory, evaluate, train, tune, run
G-code, measure speed.

The library's own command is `score`; agents/ and baselines/ add theirs through the entry-point
group ``contour_gym.commands`` (pyproject.toml), so the library never imports them."""
import argparse
import functools
import json
import math
import os
import shlex
import sys
from typing import Callable, Dict, List, Optional

import numpy as np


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
    from .sim.config import FeedConfig

    if (args.gcode is None) == (args.contour is None):
        raise ValueError("give one of --contour NAME (with its parameters) or --gcode FILE.nc")
    if args.gcode is not None:
        if not os.path.isfile(args.gcode):
            raise ValueError(f"--gcode {args.gcode!r} is not a file")
        path = contours.from_gcode(path=args.gcode, pass_index=args.pass_index, blend_tolerance=0.0)
        return path, 0.0, f"{args.gcode} pass {args.pass_index} (programmed path)"
    contour = _contour_from_args(args)
    return contour, FeedConfig().ramp_time, str(contour.describe())


def _cmd_score(args: argparse.Namespace) -> int:
    if not args.out:
        return _score(args)
    from .output_folder import claimed_out_dir

    with claimed_out_dir(args.out, args.force, "score", inputs=(args.log, args.gcode, args.points)):
        return _score(args)


def _score(args: argparse.Namespace) -> int:
    from .sim.log_score import apply_rigid, parse_log, read_text, register_rigid, registration_record, \
        registration_warning
    from .sim.metrics import trajectory_metrics

    target, default_exclude, described = _score_target(args)
    columns = args.columns.split(",") if args.columns else None
    out = os.path.abspath(args.out) if args.out else None  # checked and locked by _cmd_score
    text, label = read_text(args.log)
    t, xy = parse_log(text, label, columns)
    exclude = default_exclude if args.exclude_before is None else args.exclude_before
    fit = None
    if args.register:
        fit = register_rigid(target, xy[t >= exclude] if np.any(t >= exclude) else xy)
        xy = apply_rigid(fit, xy)
        if not fit["converged"]:  # on stderr, also under --json, and in score.json
            print(f"contour-gym score: warning: {registration_warning(fit)}", file=sys.stderr)
    m = trajectory_metrics(target, t, xy, exclude_before=exclude)
    m["contour_error_max_um"] = m["contour_error_max"] * 1e3
    m["contour_error_ave_um"] = m["contour_error_ave"] * 1e3
    m["excluded_before_s"] = exclude
    m["contour"] = target.describe() if args.gcode is None else {"gcode": os.path.abspath(args.gcode),
                                                                  "pass_index": args.pass_index}
    if fit is not None:
        m["registration"] = registration_record(fit)
    if out:
        _write_score(out, m, target, t, xy, exclude, f"{label} against {described}")
    if args.json:
        print(json.dumps(m))
        return 0
    print(f"{label}: {int(m['samples'])} samples from t = {exclude:g} s against {described}")
    if fit is not None:
        print(f"  registered: rotation {math.degrees(fit['rotation_rad']):.6g} deg, offset "
              f"({fit['offset_x_mm']:.6g}, {fit['offset_y_mm']:.6g}) mm; "
              + (f"converged in {fit['iterations']} iterations (last step {fit['final_step_mm']:.3g} mm)"
                 if fit["converged"] else f"NOT converged after {fit['iterations']} iterations (last step "
                                          f"{fit['final_step_mm']:.3g} mm): see the warning"))
    print(f"  {'contour error eps* ave':<28s} {m['contour_error_ave_um']:.4f} um")
    print(f"  {'contour error eps* max':<28s} {m['contour_error_max_um']:.4f} um")
    if out:
        print(f"wrote {out}/score.json, path_error.png and error_and_feed.png")
    return 0


def _write_score(out: str, m, target, t, xy, exclude, title) -> None:
    from .output_folder import write_whole
    from .viz.toolpath import plot_error_and_feed, plot_toolpath_error, speed_from_positions, travelled

    keep = t >= exclude
    t, xy = t[keep], xy[keep]
    dist = target.distance(xy)
    s = travelled(xy)  # the foot's path length is ambiguous where a closed pass meets its start
    speed = speed_from_positions(t, xy)

    def write_json(p):
        with open(p, "w") as fh:
            json.dump(m, fh, indent=1)

    write_whole(out, command="score", files={"score.json": write_json,
                      "path_error.png": lambda p: plot_toolpath_error(p, target, xy, title),
                      "error_and_feed.png": lambda p: plot_error_and_feed(
                          p, s, 1e3 * dist, None, speed, title, xlabel="distance travelled by the stage (mm)")})


#: the entry-point group through which agents/ and baselines/ add their commands (pyproject.toml)
COMMAND_GROUP = "contour_gym.commands"
#: the order of the commands in --help; a registered command not named here comes after them
COMMAND_ORDER = ("reproduce", "score", "evaluate", "train", "tune-gains", "run", "speed")


def _registered_commands() -> Dict[str, Callable[[argparse._SubParsersAction], None]]:
    """name -> register(subparsers), from the installed packages' entry points: the library never
    imports agents/ or baselines/ (docs/architecture.md), they add their commands here."""
    from importlib.metadata import entry_points

    return {ep.name: ep.load for ep in entry_points(group=COMMAND_GROUP)}


def _add_score(sub: argparse._SubParsersAction) -> None:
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
    p.add_argument("--force", action="store_true", help="replace --out if it exists and contour-gym wrote it")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object instead of a table")
    p.set_defaults(func=_cmd_score)



def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(prog="contour-gym", description=__doc__)
    parser.add_argument("--version", action="version", version=f"contour-gym {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    # every subcommand's --help shows each option's default
    sub.add_parser = functools.partial(sub.add_parser, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    registered = _registered_commands()
    registered["score"] = lambda: _add_score
    for name in sorted(registered, key=lambda n: (COMMAND_ORDER.index(n) if n in COMMAND_ORDER else len(COMMAND_ORDER), n)):
        registered[name]()(sub)
    return parser


def os_error_message(exc: OSError) -> str:
    """An OS error as a line naming the file(s): 'No space left on device: /path'."""
    what = exc.strerror or str(exc)
    files = [f for f in (exc.filename, getattr(exc, "filename2", None)) if f]
    return what + (": " + " -> ".join(os.fsdecode(f) for f in files) if files else "")


def run_command(parser: argparse.ArgumentParser, argv: List[str]) -> int:
    """Parse argv and run its command as `contour-gym` does: the command line recorded as typed
    (``args.command_line``, ``args.argv``); every failure a line ``contour-gym CMD: ...``: bad
    input (ValueError) exits 2, a file or disk error (OSError, naming the file) 1, running out of
    memory 1, an interrupt 130."""
    args = parser.parse_args(argv)
    args.command_line = "contour-gym " + shlex.join(argv)  # as typed, for the run's record
    args.argv = argv
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"contour-gym {args.command}: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"contour-gym {args.command}: {os_error_message(exc)}", file=sys.stderr)
        return 1
    except MemoryError:
        print(f"contour-gym {args.command}: out of memory (a smaller run, or fewer stages, needs less)",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"contour-gym {args.command}: interrupted; nothing half-written was left", file=sys.stderr)
        return 130


def main(argv: Optional[List[str]] = None) -> int:
    return run_command(build_parser(), sys.argv[1:] if argv is None else list(argv))


if __name__ == "__main__":
    sys.exit(main())
