"""The `contour-gym train` command, registered from outside the library: contour_gym's command
line finds ``register`` through the entry-point group ``contour_gym.commands`` and calls it with
its subparsers, so the library never imports agents/.

``contour-gym train --config NAME --seed 1 --out DIR`` trains the named configuration
agents/configs/NAME.toml (or a TOML file at a path); the options given beside it override the
file's values, and the run's config.json records which (agents/configs.py).
"""
import argparse
import json
import os
import sys
from typing import Any, List, Optional

#: the most numba threads `train --kernel-threads` takes (a pool beyond the cores only contends)
MAX_KERNEL_THREADS = 256


def _train_in_child_with_kernel_threads(args: argparse.Namespace) -> Optional[int]:
    """With --kernel-threads N, the training runs in a child process started with
    NUMBA_NUM_THREADS=N, and this returns its exit code; None when this process's numba already
    has N threads (no child needed).

    numba reads the variable once, when it is imported, and this process imported it with the
    package, before the arguments were parsed (`numba.set_num_threads` at run time did not
    help two runs side by side: benchmarks/speed/training_concurrency.py)."""
    n = args.kernel_threads
    if n is None:
        return None
    if not 1 <= n <= MAX_KERNEL_THREADS:
        raise ValueError(f"--kernel-threads = {n} must be in [1, {MAX_KERNEL_THREADS}]")
    import subprocess

    import numba

    if numba.config.NUMBA_NUM_THREADS == n:
        return None

    import signal

    env = dict(os.environ, NUMBA_NUM_THREADS=str(n))
    # the child has its own process group, so a Ctrl-C at the terminal reaches this process only,
    # which passes it on once (the child stops after its step with a checkpoint; a second Ctrl-C
    # stops it at once); it gets SIGTERM should this process die without passing anything on
    child = subprocess.Popen([sys.executable, "-m", "contour_gym", *args.argv], env=env, process_group=0,
                             preexec_fn=_terminate_with_parent)

    def forward(signum: int, frame: Any) -> None:
        child.send_signal(signum)

    old = {sig: signal.signal(sig, forward) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return child.wait()
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _terminate_with_parent() -> None:
    """In the child, before it runs: SIGTERM when the parent dies (Linux prctl PR_SET_PDEATHSIG)."""
    import signal

    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def _cmd_train(args: argparse.Namespace) -> int:
    from agents.train import train

    if getattr(args, "argv", None) is None:  # set by contour_gym.cli.main; sys.argv when called otherwise
        args.argv = sys.argv[1:]
    code = _train_in_child_with_kernel_threads(args)
    if code is not None:
        return code
    env_kwargs = getattr(args, "env_kwargs", None)
    env_kwargs = json.loads(env_kwargs) if env_kwargs else None
    out = getattr(args, "out", None)
    if out is None and not args.resume:
        out = "runs/agent"
    summary = train(getattr(args, "algo", None), env_id=getattr(args, "env", None),
                    timesteps=getattr(args, "timesteps", None), seed=getattr(args, "seed", None),
                    n_envs=getattr(args, "n_envs", None), env_kwargs=env_kwargs, out=out, config=args.config,
                    resume=args.resume,
                    checkpoint_freq=getattr(args, "checkpoint_freq", None), eval_freq=getattr(args, "eval_freq", None),
                    progress_bar=not args.no_progress, max_minutes=getattr(args, "max_minutes", None),
                    force=args.force, command_line=getattr(args, "command_line", None),
                    history=getattr(args, "history", None))
    print(json.dumps({k: summary[k] for k in ("algo", "env_id", "num_timesteps", "command")}, indent=1))
    stopped_by = summary.get("stopped_by")
    if stopped_by in ("SIGINT", "SIGTERM"):  # stopped cleanly, but short of its target: the shell's code
        import signal

        print(f"contour-gym train: stopped by {stopped_by} at {summary['num_timesteps']} steps, with a checkpoint; "
              f"continue with --resume {args.resume or out}", file=sys.stderr)
        return 128 + int(getattr(signal, stopped_by))
    return 0


def register(subparsers: Any) -> None:
    """Add the `train` subcommand to an argparse subparsers object (contour_gym.cli's, through the
    entry-point group contour_gym.commands). The options a configuration file sets are absent
    from the parsed arguments unless given, so that only the given ones override the file."""
    unset = argparse.SUPPRESS
    p = subparsers.add_parser("train", help="train a stable-baselines3 agent on the native vector env")
    p.add_argument("--config", default=None,
                   help="a named training configuration (NAME of agents/configs/NAME.toml, e.g. preset2_ppo, the "
                        "shipped agent's) or a path to a TOML file: a training configuration, or hyperparameters "
                        "only as agents/hyperparams/ALGO.toml (default: agents/hyperparams/ALGO.toml). The options "
                        "below override the file's values; config.json records which")
    p.add_argument("--algo", default=unset,
                   help="ppo, sac, td3 or recurrent_ppo (sb3-contrib's RecurrentPPO, an LSTM policy) (default: the "
                        "configuration's, else ppo; another algorithm than the configuration's runs its "
                        "agents/hyperparams/ALGO.toml)")
    p.add_argument("--env", default=unset,
                   help="the registered env id to train on (default: the configuration's, else "
                        "contour_gym/Randomized-v1)")
    p.add_argument("--history", type=int, default=unset,
                   help="the agent sees its last K observations side by side, oldest first, zeros before a run's "
                        "start (agents/history.py) (default: the configuration's, else 1: the present one only)")
    p.add_argument("--timesteps", type=int, default=unset,
                   help="environment steps in all (default: the configuration's, else 100,000; on --resume, the "
                        "run's own target)")
    p.add_argument("--seed", type=int, default=unset, help="the training seed (model, env draws; default 0)")
    p.add_argument("--n-envs", type=int, default=unset,
                   help="stages of the native vector env (default: the configuration's, else 8)")
    p.add_argument("--out", default=unset,
                   help="the run folder, new (default runs/agent): refused if it stands, unless --force")
    p.add_argument("--resume", default=None,
                   help="a run folder to continue from its newest checkpoint, with its own configuration: "
                        "--timesteps (a new target) and --max-minutes (this session's limit) may be given, an "
                        "option that would change the run (--config, --algo, --env, --history, --env-kwargs, --n-envs, --seed, "
                        "--checkpoint-freq, --eval-freq, another --out) is refused")
    p.add_argument("--force", action="store_true",
                   help="replace the run in --out; only a folder contour-gym wrote (it holds .contour-gym.json)")
    p.add_argument("--checkpoint-freq", type=int, default=unset,
                   help="env steps between checkpoints (default: the configuration's, else 20,000)")
    p.add_argument("--eval-freq", type=int, default=unset,
                   help="env steps between validation-suite evaluations (default: the configuration's, else 20,000)")
    p.add_argument("--max-minutes", type=float, default=unset,
                   help="stop training after this wall time (default: the configuration's, else none)")
    p.add_argument("--env-kwargs", default=unset,
                   help='JSON keyword arguments of the env, e.g. \'{"controller": {"gamma": 5.2, "a": 80}}\'; '
                        "with a configuration, its top-level keys replace the file's")
    p.add_argument("--kernel-threads", type=int, default=None,
                   help="numba threads of the simulation's parallel kernel (NUMBA_NUM_THREADS; default one per "
                        "core). 1 for each of two runs side by side on two cores")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_train)


def main(argv: Optional[List[str]] = None) -> int:
    """`python -m agents.commands train ...`: the train command on its own parser, run as
    contour_gym.cli.main runs a command."""
    from contour_gym.cli import run_command

    parser = argparse.ArgumentParser(prog="contour-gym")
    register(parser.add_subparsers(dest="command", required=True))
    return run_command(parser, sys.argv[1:] if argv is None else list(argv))


if __name__ == "__main__":
    sys.exit(main())
