"""Where a circle's sample spends its time: the kernel case of `contour-gym speed` with one part of
the controller changed at a time, in one process.

    python -m benchmarks.speed.kernel_ablations [--samples 200000] [--repeats 5]

The case: one stage, circle R = 10 mm at omega = pi rad/s, the ideal plant, the default controller
(speed_between_checkouts' kernel figure). Each variant runs ``--repeats`` timed advances of
``--samples`` samples after a 5000-sample warm-up and prints the median samples/s of the stepping
thread's CPU time and the ns per sample it implies beside the default's: the difference is what that
part costs (N = 1: one Newton iteration; window 0: no window in mm; tangent: a static CEE, no Newton).
"""
import argparse
import math
import statistics
import time
from typing import Optional, Sequence

from contour_gym import contours
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec
from contour_gym.sim.config import ControllerConfig, FeedConfig, NewtonConfig, PlantConfig

VARIANTS = {
    "default": ControllerConfig(),
    "Newton N = 1": ControllerConfig(newton=NewtonConfig(iterations=1)),
    "Newton N = 2": ControllerConfig(newton=NewtonConfig(iterations=2)),
    "window 0 mm": ControllerConfig(newton=NewtonConfig(window_mm=0.0)),
    "no dual start": ControllerConfig(newton=NewtonConfig(dual_start=False)),
    "tangent CEE (no Newton)": ControllerConfig(cee="tangent"),
    "plain ISMC": ControllerConfig(kind="ismc"),
}


def samples_per_s(controller: ControllerConfig, n: int, repeats: int) -> float:
    omega = math.pi
    revs = float(math.ceil((5000 + (repeats + 1) * n) * K.TAU_S * omega / (2 * math.pi)) + 1)
    spec = StageSpec(contours.make("circle", radius=10.0), feed=FeedConfig(omega=omega, revolutions=revs),
                     plant=PlantConfig(), controller=controller, seed=0)
    batch = Batch([spec], parallel=False)
    batch.advance(5000)
    rates = []
    for _ in range(repeats):
        t0 = time.thread_time()
        batch.advance(n)
        rates.append(n / (time.thread_time() - t0))
    return statistics.median(rates)


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--samples", type=int, default=200_000)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args(argv)
    if not 1000 <= args.samples <= 10_000_000:
        p.error(f"--samples = {args.samples} must be in [1000, 10000000]")
    if not 1 <= args.repeats <= 50:
        p.error(f"--repeats = {args.repeats} must be in [1, 50]")
    base = None
    for name, controller in VARIANTS.items():
        rate = samples_per_s(controller, args.samples, args.repeats)
        ns = 1e9 / rate
        base = ns if base is None else base
        print(f"{name:26s} {rate / 1e6:6.3f} M samples/s  {ns:6.1f} ns/sample  ({ns - base:+6.1f} ns against the default)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
