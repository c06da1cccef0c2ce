"""Trained agents against tuned fixed gains, the paper's gains, VG-CCC and ISMC, with rliable:
the command line of :mod:`baselines.comparison` (see there).

    python -m benchmarks.studies.agents_vs_baselines --runs RUNS_DIR --tuned TUNED.json --out DIR
        [--suite test] [--seeds 3] [--reps 2000] [--results benchmarks/results] [--force]
        [--fixed NAME=GAINS.json ...]
"""
import sys

from baselines.comparison import main

if __name__ == "__main__":
    sys.exit(main())
