"""The jitted loop's speed on one stage per contour family (bench plant, samples/s).

    python -m benchmarks.speed.loop_speed_by_contour [--samples 40000] [--repeats 5]

Median of the repeats after a warm-up, on the serial kernel. The circle's contour error is
closed form; the other families run the exact contour error's search (and its certificate,
kernels/certificate.py). To compare two checkouts, run this in each (e.g. a `git worktree`
of the older one with PYTHONPATH pointing at it and NUMBA_CACHE_DIR at a folder of its own).
"""
import argparse
import math
import statistics
import time

from contour_gym import contours
from contour_gym.sim.config import ControllerConfig, FeedConfig, bench_plant
from contour_gym.sim.batch import Batch, StageSpec

FAMILIES = {"circle r=10": ("circle", {"radius": 10.0}), "astroid a=25": ("astroid", {"a": 25.0}),
            "hypocycloid n=6 r=4": ("hypocycloid", {"r": 4.0, "n": 6}), "lemniscate a=30": ("lemniscate", {"a": 30.0}),
            "spline (5 points)": ("spline", {"points": [[0, 0], [20, 5], [30, 25], [10, 35], [-10, 20]]})}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--samples", type=int, default=40_000)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args(argv)
    for label, (name, params) in FAMILIES.items():
        spec = StageSpec(contours.make(name, **params), FeedConfig(omega=math.pi, revolutions=50), bench_plant(),
                         ControllerConfig())
        batch = Batch([spec], parallel=False)
        batch.advance(2000)
        rates = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            batch.advance(args.samples)
            rates.append(args.samples / (time.perf_counter() - t0))
        print(f"{label:22s} {statistics.median(rates) / 1e6:6.3f} M samples/s (repeats {min(rates) / 1e6:.3f}-"
              f"{max(rates) / 1e6:.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
