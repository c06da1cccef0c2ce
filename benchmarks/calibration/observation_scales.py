"""Calibrate MDP v2's observation scales (kernels/observe_v2.py SC_*) on the training draws.

Steps Randomized-v1 training draws (fresh seeds, the v4 task's draws) with the zero action and
with uniform random actions, records each scaled entry's raw value (mm, mm/s, s, V) at every
step, and sets each scale to the 99.9 % quantile of |value| over both policies divided by
TARGET (so that quantile maps to TARGET = 5, half the +-10 bound), rounded up to 1, 2 or 5
times a power of ten. Writes contour_gym/shipped/observation_scales.json (read by the env) and
benchmarks/results/observation_scales/calibration.json (the quantiles and the clip shares).

    PYTHONPATH=$PWD python -m benchmarks.calibration.observation_scales [--episodes 48]
"""
import argparse
import json
import math
import os
from typing import Dict

import numpy as np

from contour_gym.envs.observation_scales import SCALES_PATH
from contour_gym.envs.options import build_task
from contour_gym.kernels.observe_v2 import SCALE_NAMES

TARGET = 5.0
QUANTILE = 0.999
# the raw columns of each scale, with the scales all RAW (observe_v2 divides by the scale)
COLUMNS = {"cee": [0], "cee_rate": [1], "tracking": [2, 3], "sigma": [4, 5], "window_mean": [6],
           "window_max": [7], "feedrate": "feed", "time_to_go": [11], "command": "u"}
RAW = 1e4  # every scale this large: the entries are raw / 1e4, far inside the bound


def nice_up(x: float) -> float:
    """The smallest of 1, 2, 5 times a power of ten at or above x (> 0)."""
    e = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10 ** e >= x * (1 - 1e-12):
            return m * 10 ** e
    return 10.0 ** (e + 1)


def sample(episodes: int, seed: int) -> Dict[str, np.ndarray]:
    """Raw values per scale over ``episodes`` runs of each policy (zero, random)."""
    out = {n: [] for n in SCALE_NAMES}
    rng = np.random.default_rng(seed)
    for policy in ("zero", "random"):
        task = build_task(num_stages=8, suite="randomized", mdp="v2")
        task.obs_scales = np.full(len(SCALE_NAMES), RAW)
        names = task.obs_names
        feed_cols = [i for i, n in enumerate(names) if n.startswith("feedrate")]
        u_cols = [names.index("command_x"), names.index("command_y")]
        for rep in range(episodes // 8):
            for i in range(8):
                task.reset_stage(i, seed + 1000 * rep + i + (0 if policy == "zero" else 10 ** 6))
            done = np.zeros(8, dtype=bool)
            while not done.all():
                act = np.zeros((8, task.action_size)) if policy == "zero" else rng.uniform(-1, 1, (8, task.action_size))
                _, term, trunc = task.step(act, active=~done)
                obs = task.obs[~done].astype(np.float64) * RAW
                for n, cols in COLUMNS.items():
                    cols = feed_cols if cols == "feed" else (u_cols if cols == "u" else cols)
                    out[n].append(np.abs(obs[:, cols]).ravel())
                done |= term | trunc
    return {n: np.concatenate(v) for n, v in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=48)
    parser.add_argument("--seed", type=int, default=20240)
    args = parser.parse_args()
    values = sample(args.episodes, args.seed)
    scales, report = {}, {}
    for n in SCALE_NAMES:
        v = values[n]
        q = float(np.quantile(v, QUANTILE))
        scales[n] = nice_up(max(q, 1e-9) / TARGET)
        report[n] = {"quantile_999": q, "median": float(np.median(v)), "max": float(v.max()), "scale": scales[n],
                     "clip_share": float(np.mean(v / scales[n] >= 10.0)), "n": int(v.size)}
        print(f"{n:12s} median {report[n]['median']:.4g}  q99.9 {q:.4g}  max {report[n]['max']:.4g}  "
              f"scale {scales[n]:g}  clip share {report[n]['clip_share']:.4%}")
    with open(SCALES_PATH, "w") as f:
        json.dump({"scales": scales, "note": "written by benchmarks/calibration/observation_scales.py "
                   f"(--episodes {args.episodes} --seed {args.seed}): each scale the 99.9 % quantile of |entry| "
                   f"on Randomized draws (zero and random actions) over {TARGET:g}, rounded up to 1-2-5"}, f, indent=1)
    os.makedirs("benchmarks/results/observation_scales", exist_ok=True)
    with open("benchmarks/results/observation_scales/calibration.json", "w") as f:
        json.dump({"episodes_per_policy": args.episodes, "seed": args.seed, "entries": report}, f, indent=1)


if __name__ == "__main__":
    main()
