"""The `train` command agents/ adds to `contour-gym` (entry-point group contour_gym.commands in
pyproject.toml)."""
import argparse
import json
import os
import sys
from typing import Optional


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
    from .train import train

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


def register(sub: argparse._SubParsersAction) -> None:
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
