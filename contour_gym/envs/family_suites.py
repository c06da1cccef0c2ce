"""The families' validation and test suites, drawn once from documented seeds and frozen.

Per family (envs/families.py) two fixed lists of cases, each drawn in order from
numpy's default_rng(seed) with the family's own draw:

    family          validation seed (cases)   test seed (cases)
    machining       2410 (8)                  2411 (16)
    disturbances    2420 (8)                  2421 (16)
    unknown-plant   2430 (8)                  2431 (16)
    disturbances-v1 2440 (8)                  2441 (16)

The records (plain data) are written to benchmarks/results/suites/FAMILY-SPLIT.json by
``python -m contour_gym.envs.family_suites --write [--family NAME ...]``; a suite's cases are built from that
file when it exists (the frozen definition; tests/test_families.py checks it equals a fresh
draw from the seed), from the seeded draw otherwise. The test suites are for the final
report only (docs/protocol.md): nothing is chosen on them.
"""
import argparse
import json
import os
from typing import Callable, Dict, List, Optional, Sequence

from .families import FAMILIES, Case, Record, case_of_record, draw_records

SEEDS = {"machining": {"validation": 2410, "test": 2411},
         "disturbances": {"validation": 2420, "test": 2421},
         "unknown-plant": {"validation": 2430, "test": 2431},
         "disturbances-v1": {"validation": 2440, "test": 2441}}
SIZES = {"validation": 8, "test": 16}
#: the suite names `evaluate --suite` takes: FAMILY-val and FAMILY-test
SPLIT_SUFFIX = {"validation": "val", "test": "test"}
SUITE_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                         "benchmarks", "results", "suites")


def suite_name(family: str, split: str) -> str:
    return f"{family}-{SPLIT_SUFFIX[split]}"


def suite_file(family: str, split: str, directory: Optional[str] = None) -> str:
    return os.path.join(directory or SUITE_DIR, f"{suite_name(family, split)}.json")


def fresh_records(family: str, split: str) -> List[Record]:
    """The suite's records drawn anew from its seed."""
    if family not in SEEDS or split not in SIZES:
        raise ValueError(f"suite {family!r} {split!r}: family one of {', '.join(SEEDS)}, split one of "
                         f"{', '.join(SIZES)}")
    return draw_records(family, SEEDS[family][split], SIZES[split])


def suite_records(family: str, split: str) -> List[Record]:
    """The frozen records (the JSON file), or a fresh draw where the file is absent."""
    path = suite_file(family, split)
    if os.path.exists(path):
        with open(path) as f:
            return json.load(f)["records"]
    return fresh_records(family, split)


def suite_cases(family: str, split: str) -> List[Case]:
    """(name, contour, feed, plant changes from the bench) of a family's suite."""
    return [case_of_record(r) for r in suite_records(family, split)]


def _loader(family: str, split: str) -> Callable[[], List[Case]]:
    return lambda: suite_cases(family, split)


#: suite name -> its cases (for envs/options.EVALUATION_CASES)
FAMILY_SUITES: Dict[str, Callable[[], List[Case]]] = {
    suite_name(f, s): _loader(f, s) for f in FAMILIES for s in SIZES}


def write_suites(directory: Optional[str] = None, families: Sequence[str] = tuple(FAMILIES)) -> List[str]:
    """Write every family's suites' records (JSON) to ``directory``; returns the files."""
    directory = directory or SUITE_DIR
    os.makedirs(directory, exist_ok=True)
    written = []
    for family in families:
        for split in SIZES:
            path = suite_file(family, split, directory)
            doc = {"family": family, "split": split, "seed": SEEDS[family][split],
                   "drawn_by": "contour_gym.envs.family_suites.fresh_records", "records": fresh_records(family, split)}
            with open(path, "w") as f:
                json.dump(doc, f, indent=1)
                f.write("\n")
            written.append(path)
    return written


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description="Write the families' frozen suites (JSON).")
    p.add_argument("--write", action="store_true", help="draw every suite from its seed and write it")
    p.add_argument("--dir", default=None)
    p.add_argument("--family", nargs="+", choices=list(FAMILIES), default=list(FAMILIES),
                   help="write only these families' suites (the others' files stay as they are)")
    args = p.parse_args(argv)
    if args.write:
        for path in write_suites(args.dir, args.family):
            print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
