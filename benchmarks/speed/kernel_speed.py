"""Benchmark the closed-loop kernel from a checkout's root: ``python -m benchmarks.speed.kernel_speed [--json] [--quick]``.

A thin wrapper around :func:`contour_gym.speed.kernel.main` (the same as ``contour-gym bench``);
see benchmarks/README.md.
"""
import sys

from contour_gym.speed.kernel import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
