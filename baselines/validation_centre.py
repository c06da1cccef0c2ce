"""A centre for the agents' action box, chosen on the validation suite only.

    python benchmarks/validation_centre.py [--headroom benchmarks/results/headroom_validation.json]
        [--tuned contour_gym/shipped/tuned_gains.json] --out DIR

Reads the per-case best fixed gains that ``per_case_headroom.py --suite validation`` found
and writes two centres, each as DIR/NAME_centre.json in the tuner's file shape ({"gains": ...},
gamma -, a and b 1/s, kappa -, mu mm/s), so an env's ``controller`` and the evaluation's
``tuned:PATH`` policy both read them:

- ``validation``: each gain's median, in log space, over the validation cases' best gains
  (a median, so one odd case does not pull the centre);
- ``between``: the geometric mean of that and the tuned gains, halfway in log space, so the
  agent's box holds both clusters (the tuned gains' stiff one and the smooth one) near its middle.

Why: the tuned gains are the best single setting on the training distribution, where cusped
contours punish soft gains, but the smooth cases of the suites want gamma about 4x higher and
a and b 3-6x lower (headroom tables). An agent whose box is centred on the tuned gains has
to move all three at once to get there, and PPO's local search does not. Only the validation
suite is read: the test suite plays no part in choosing the centre.
"""
import argparse
import json
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from baselines.policies import load_tuned_gains  # noqa: E402
from contour_gym.envs.gains import GAIN_NAMES  # noqa: E402


def validation_centre(headroom: dict) -> dict:
    if headroom.get("suite") != "validation":
        raise ValueError(f"headroom suite = {headroom.get('suite')!r}: the centre may be chosen on the validation "
                         "suite only")
    logs = np.log([[case["gains"][g] for g in GAIN_NAMES] for case in headroom["cases"]])
    return {g: float(v) for g, v in zip(GAIN_NAMES, np.exp(np.median(logs, axis=0)))}


def between(first: dict, second: dict) -> dict:
    return {g: float(np.sqrt(first[g] * second[g])) for g in GAIN_NAMES}


def write_centres(folder: str, results: dict, sources: dict) -> None:
    """Each centre as folder/NAME_centre.json; the folder appears whole or not at all."""
    parent = os.path.dirname(os.path.abspath(folder))
    staging = tempfile.mkdtemp(prefix=".centres_", dir=parent)
    for name, gains in results.items():
        with open(os.path.join(staging, f"{name}_centre.json"), "w") as fh:
            json.dump({"gains": gains, "how": HOW[name], **sources}, fh, indent=1)
    os.replace(staging, folder)


#: how each centre is made, written beside its gains
HOW = {"validation": "per-gain median in log space of the validation cases' best fixed gains",
       "between": "geometric mean of the validation centre and the tuned gains"}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--headroom", default=os.path.join("benchmarks", "results", "headroom_validation.json"))
    p.add_argument("--tuned", default=os.path.join("contour_gym", "shipped", "tuned_gains.json"))
    p.add_argument("--out", required=True, help="a new folder")
    args = p.parse_args(argv)
    if os.path.exists(args.out):
        p.error(f"--out {args.out} exists; choose a new folder")
    try:
        with open(args.headroom) as fh:
            centre = validation_centre(json.load(fh))
    except (OSError, ValueError, KeyError) as exc:
        p.error(f"--headroom {args.headroom!r}: {exc}")
    try:
        tuned = load_tuned_gains(args.tuned)
    except ValueError as exc:
        p.error(f"--tuned {args.tuned!r}: {exc}")
    results = {"validation": centre, "between": between(centre, tuned)}
    write_centres(args.out, results, {"headroom": args.headroom, "tuned": args.tuned})
    for name, gains in results.items():
        print(f"{name:10s} " + ", ".join(f"{g} {v:.4g}" for g, v in gains.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
