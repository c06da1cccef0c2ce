"""The gain line's two ends as the line benchmarks take them, and the cusp flag they share.

`--soft` and `--stiff` name gain files (`load_tuned_gains`): by default the validation centre
(baselines.validation_centre) and the shipped tuned gains, the ends the line agents train on.
"""
import argparse
import json

from baselines.policies import load_tuned_gains

#: program_curvature_peak at its cap: 10 mm k / (1 + 10 mm k) for the sharpest curvature k is 1
#: where the speed vanishes at a cusp; 0.999 is a curvature radius under 0.01 mm, and the
#: suites' smooth cases read 0.21-0.68
CUSP_LEVEL = 0.999


def add_end_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--soft", default="benchmarks/results/centres/validation_centre.json")
    parser.add_argument("--stiff", default="contour_gym/shipped/tuned_gains.json")


def load_ends(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list:
    """[soft, stiff] gain dicts; an unreadable file is a parser error naming the option."""
    ends = []
    for option, path in (("--soft", args.soft), ("--stiff", args.stiff)):
        try:
            ends.append(load_tuned_gains(path))
        except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
            parser.error(f"{option} = {path!r} is not a readable gains file: {exc}")
    return ends
