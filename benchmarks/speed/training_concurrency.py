"""Training throughput: one `contour-gym train` alone against two started together.

    python -m benchmarks.speed.training_concurrency [--minutes 2] [--repeats 2] [--algo ppo]
        [--env-kwargs JSON]

Each repeat runs one training alone, then one alone with `--kernel-threads 1`, then two at
once, then two at once with `--kernel-threads 1` each (the run in a child started with NUMBA_NUM_THREADS=1: a one-thread
pool for the simulation's parallel kernel), each for --minutes of wall time with
OMP_NUM_THREADS=1 (as the protocol's runs were started), on Randomized-v1 with the given env
kwargs (default: the vc_ppo runs' bench plant, preset, deadband and preview, centred on the
paper's gains) and the default evaluation and checkpoint intervals, so the figure is what a
user's run gets, evaluations included. Prints the env steps per minute of every run, the
medians, and the ratio of the pair's summed rate to the lone run's: above 1, two at once is
the better use of the machine; below 1, one after the other. Runs in a temporary folder,
removed at the end.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

DEFAULT_KWARGS = {"plant": "bench", "preset_gains": True, "target_deadband": 0.3, "program_preview": True}


def start(out: str, minutes: float, algo: str, seed: int, env_kwargs: dict, numba_threads=None) -> subprocess.Popen:
    cmd = ["contour-gym", "train", "--algo", algo, "--seed", str(seed), "--n-envs", "8", "--timesteps", "100000000",
           "--max-minutes", str(minutes), "--out", out, "--no-progress", "--env-kwargs", json.dumps(env_kwargs)]
    if numba_threads is not None:  # as a user asks for it: the command starts its run with NUMBA_NUM_THREADS
        cmd += ["--kernel-threads", str(numba_threads)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env.pop("NUMBA_NUM_THREADS", None)
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def rate(out: str) -> float:
    """env steps per minute of training wall time (the run's own status.json)."""
    with open(os.path.join(out, "status.json")) as fh:
        status = json.load(fh)
    return status["num_timesteps"] / status["train_minutes"]


def run_together(root: str, tag: str, count: int, args, env_kwargs, numba_threads=None) -> list:
    outs = [os.path.join(root, f"{tag}_{i}") for i in range(count)]
    procs = [start(o, args.minutes, args.algo, i, env_kwargs, numba_threads) for i, o in enumerate(outs)]
    for p in procs:
        if p.wait() != 0:
            raise SystemExit(f"a training run failed (exit {p.returncode}); rerun one by hand to see why")
    return [rate(o) for o in outs]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=2.0)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--algo", default="ppo", choices=["ppo", "sac", "td3"])
    p.add_argument("--env-kwargs", default=json.dumps(DEFAULT_KWARGS))
    args = p.parse_args(argv)
    if not 0.2 <= args.minutes <= 60 or args.repeats < 1:
        p.error(f"--minutes {args.minutes} must be in [0.2, 60] and --repeats {args.repeats} >= 1")
    env_kwargs = json.loads(args.env_kwargs)
    root = tempfile.mkdtemp(prefix="training_concurrency_")
    alone, alone1, pairs, pairs1 = [], [], [], []
    try:
        for r in range(args.repeats):
            t0 = time.perf_counter()
            alone += run_together(root, f"alone{r}", 1, args, env_kwargs)
            alone1 += run_together(root, f"alone1t{r}", 1, args, env_kwargs, numba_threads=1)
            pairs.append(run_together(root, f"pair{r}", 2, args, env_kwargs))
            pairs1.append(run_together(root, f"pair1t{r}", 2, args, env_kwargs, numba_threads=1))
            print(f"repeat {r}: alone {alone[-1]:,.0f} steps/min; alone with --kernel-threads 1 {alone1[-1]:,.0f}; "
                  f"pair {pairs[-1][0]:,.0f} + {pairs[-1][1]:,.0f}; "
                  f"pair with --kernel-threads 1 {pairs1[-1][0]:,.0f} + {pairs1[-1][1]:,.0f} steps/min "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f"median over {args.repeats} repeats: alone {np.median(alone):,.0f} steps/min; alone with "
          f"--kernel-threads 1 {np.median(alone1):,.0f} (ratio {np.median(alone1) / np.median(alone):.2f})")
    for label, runs in (("pair", pairs), ("pair, --kernel-threads 1", pairs1)):
        summed = [sum(pr) for pr in runs]
        print(f"  {label}: each {np.median([x for pr in runs for x in pr]):,.0f}; together {np.median(summed):,.0f}; "
              f"ratio together/alone {np.median(summed) / np.median(alone):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
