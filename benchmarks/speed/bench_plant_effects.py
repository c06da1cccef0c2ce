"""What the bench preset's effects cost in speed: ``python -m benchmarks.speed.bench_plant_effects [--repeats 7]``.

In one run, with the repeats of every case interleaved (so a machine that is busy with other
work slows all cases alike), the jitted loop's samples/s for one stage (advance_serial) on the
ideal, lab and bench presets, on a circle (closed-form contour error) and an astroid (the
global distance search), MF-ISMC with the paper's gains; and env-steps/s of the native vector
env of Randomized-v1 (8 stages, random actions, autoresets included) with its bench-centred
plant draws. Prints medians and each preset's ratio to ideal.
"""
import argparse
import math
import statistics
import sys
import time

import numpy as np

from contour_gym import contours
from contour_gym.sim.config import ControllerConfig, FeedConfig, plant_preset
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec

PRESETS = ("ideal", "lab", "bench")
SAMPLES = 100_000  # per timed repeat, after a warm-up past the feed ramp


def kernel_rate(curve, preset: str) -> float:
    feed = FeedConfig(omega=math.pi, revolutions=50.0)  # long enough that no repeat reaches the end
    batch = Batch([StageSpec(curve, feed, plant_preset(preset), ControllerConfig())], parallel=False)
    batch.advance(5000)
    m0 = batch.S[0, K.S_M]
    t0 = time.perf_counter()
    batch.advance(SAMPLES)
    dt = time.perf_counter() - t0
    if batch.status[0] != K.STATUS_RUNNING:
        raise RuntimeError(f"{preset} on {curve.name} stopped (status {batch.status[0]}): not a speed figure")
    return (batch.S[0, K.S_M] - m0) / dt


def randomized_env_rate(steps: int = 300) -> float:
    import gymnasium as gym

    import contour_gym  # noqa: F401  (registers the ids)

    venv = gym.make_vec("contour_gym/Randomized-v1", num_envs=8, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, (steps,) + venv.action_space.shape).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)
    dt = time.perf_counter() - t0
    venv.close()
    return steps * 8 / dt


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=11)
    args = parser.parse_args(argv)
    if args.repeats < 3:
        parser.error(f"--repeats {args.repeats} must be at least 3")
    cases = {"circle r=10": contours.make("circle", radius=10.0), "astroid A=40": contours.make("astroid", a=40.0)}
    for name, curve in cases.items():  # compile and warm every path once
        for preset in PRESETS:
            kernel_rate(curve, preset)
    rates = {(c, p): [] for c in cases for p in PRESETS}
    for _ in range(args.repeats):
        for name, curve in cases.items():
            for preset in PRESETS:
                rates[(name, preset)].append(kernel_rate(curve, preset))
    print(f"jitted loop, one stage, MF-ISMC, {args.repeats} interleaved repeats of {SAMPLES:,} samples: "
          "median (and best, the figure least disturbed by other work on the machine)")
    for name in cases:
        base = statistics.median(rates[(name, "ideal")])
        best_base = max(rates[(name, "ideal")])
        for preset in PRESETS:
            med = statistics.median(rates[(name, preset)])
            best = max(rates[(name, preset)])
            print(f"  {name:14s} {preset:6s} {med / 1e6:6.2f} M samples/s {med / base:5.2f} x ideal"
                  f"   (best {best / 1e6:5.2f} M, {best / best_base:5.2f} x ideal)")
    randomized_env_rate(50)  # warm
    env = [randomized_env_rate() for _ in range(args.repeats)]
    print(f"Randomized-v1 native vector env, 8 stages, autoresets: {statistics.median(env):,.0f} env-steps/s "
          f"(median of {args.repeats})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
