"""Benchmark the closed-loop kernel from a checkout: ``python benchmarks/bench_core.py [--json] [--quick]``.

A thin wrapper around :func:`contour_gym.bench.main` (the same as ``contour-gym bench``);
see benchmarks/README.md.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from contour_gym.bench import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
