"""A centre for the agents' action box, chosen on the validation suite only: the command line of
:mod:`baselines.validation_centre` (see there).

    python -m benchmarks.studies.validation_centre --out DIR [--force]
        [--headroom benchmarks/results/headroom_validation.json] [--tuned contour_gym/shipped/tuned_gains.json]
"""
import sys

from baselines.validation_centre import main

if __name__ == "__main__":
    sys.exit(main())
