"""The `speed` command (alias `bench`) agents/ adds to `contour-gym` (entry-point group
contour_gym.commands in pyproject.toml): the library's kernel and env figures
(contour_gym.speed) plus the training throughput, which needs stable-baselines3."""
import argparse


def _cmd_speed(args: argparse.Namespace) -> int:
    from contour_gym.speed import report

    from .speed_training import run_training_benchmarks

    forwarded = (["--json"] if args.json else []) + (["--quick"] if args.quick else [])
    section = ("training throughput: stable-baselines3 PPO and SAC on 8 native stages of Randomized-v1",
               run_training_benchmarks)
    return report.main(forwarded, sections=[section])


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("speed", aliases=["bench"],
                       help="measure the kernel's, the environments' and training's speed (alias: bench)")
    p.add_argument("--json", action="store_true", help="print every figure as JSON")
    p.add_argument("--quick", action="store_true", help="shorter repeats (less precise)")
    p.set_defaults(func=_cmd_speed)
