"""A centre for the agents' action box, chosen on the validation suite only.

    python -m benchmarks.studies.validation_centre --out DIR [--force]
        [--headroom benchmarks/results/headroom_validation.json] [--tuned contour_gym/shipped/tuned_gains.json]

Reads the per-case best fixed gains that ``benchmarks.studies.per_case_headroom --suite validation``
found and writes two centres, each as DIR/NAME_centre.json in the tuner's file shape ({"gains": ...},
gamma -, a and b 1/s, kappa -, mu mm/s), so an env's ``controller`` and the evaluation's
``tuned:PATH`` policy both read them, with DIR/report.txt (what it prints) and DIR/meta.json:

- ``validation``: each gain's median, in log space, over the validation cases' best gains
  (a median, so one odd case does not pull the centre);
- ``between``: the geometric mean of that and the tuned gains, halfway in log space, so the
  agent's box holds both clusters (the tuned gains' stiff one and the smooth one) near its middle.

Why: the tuned gains are the best single setting on the training distribution, where cusped
contours punish soft gains, but the smooth cases of the suites want gamma about 4x higher and
a and b 3-6x lower (headroom tables). An agent whose box is centred on the tuned gains has
to move all three at once to get there, and PPO's local search does not. Only the validation
suite is read: the test suite plays no part in choosing the centre.

The shipped line agents' soft end (benchmarks/results/centres/validation_centre.json) is this
module's output; ``benchmarks/studies/validation_centre.py`` is its command line.
"""
import argparse
import json
import os
from typing import Dict, Optional, Sequence

import numpy as np

from baselines.policies import load_tuned_gains
from baselines.study_record import add_out_arguments, open_record
from contour_gym.envs.gains import GAIN_NAMES

MODULE = "benchmarks.studies.validation_centre"

#: how each centre is made, written beside its gains
HOW = {"validation": "per-gain median in log space of the validation cases' best fixed gains",
       "between": "geometric mean of the validation centre and the tuned gains"}


def validation_centre(headroom: dict) -> Dict[str, float]:
    """Each gain's median in log space over the cases of a validation-suite headroom table."""
    if headroom.get("suite") != "validation":
        raise ValueError(f"headroom suite = {headroom.get('suite')!r}: the centre may be chosen on the validation "
                         "suite only")
    logs = np.log([[case["gains"][g] for g in GAIN_NAMES] for case in headroom["cases"]])
    return {g: float(v) for g, v in zip(GAIN_NAMES, np.exp(np.median(logs, axis=0)))}


def between(first: dict, second: dict) -> Dict[str, float]:
    """The geometric mean of two gain settings (halfway in log space)."""
    return {g: float(np.sqrt(first[g] * second[g])) for g in GAIN_NAMES}


def centres(headroom: dict, tuned: dict) -> Dict[str, Dict[str, float]]:
    """{"validation": ..., "between": ...} from a validation headroom table and the tuned gains."""
    centre = validation_centre(headroom)
    return {"validation": centre, "between": between(centre, tuned)}


def centre_file(name: str, gains: dict, sources: dict) -> str:
    """The text of NAME_centre.json: the gains, how they were made and the files they came from."""
    return json.dumps({"gains": gains, "how": HOW[name], **sources}, indent=1)


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--headroom", default=os.path.join("benchmarks", "results", "headroom_validation.json"))
    p.add_argument("--tuned", default=os.path.join("contour_gym", "shipped", "tuned_gains.json"))
    add_out_arguments(p)
    args = p.parse_args(argv)
    try:
        with open(args.headroom) as fh:
            headroom = json.load(fh)
        validation_centre(headroom)
    except (OSError, ValueError, KeyError) as exc:
        p.error(f"--headroom {args.headroom!r}: {exc}")
    try:
        tuned = load_tuned_gains(args.tuned)
    except ValueError as exc:
        p.error(f"--tuned {args.tuned!r}: {exc}")
    record = open_record(p, args, module=MODULE, argv=argv, inputs=[args.headroom, args.tuned])
    results = centres(headroom, tuned)
    for name, gains in results.items():
        record.add_text(f"{name}_centre.json", centre_file(name, gains, {"headroom": args.headroom,
                                                                         "tuned": args.tuned}))
        record.print(f"{name:10s} " + ", ".join(f"{g} {v:.4g}" for g, v in gains.items()))
    record.write()
    return 0
