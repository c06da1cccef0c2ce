"""Compare the paper suite's contour errors between two checkouts of the project.

    python -m benchmarks.studies.paper_suite_regression snapshot --preset ideal --out DIR   # in each checkout
    python -m benchmarks.studies.paper_suite_regression compare OLD NEW                    # worst changes first

A snapshot holds eps*_ave and eps*_max (um) of every Fig. 13 and astroid run (MF-ISMC, VG-CCC,
plain ISMC), written as DIR/snapshot.json with DIR/meta.json. It uses only the API both sides
have (paper_suite.fig13 and .astroid). OLD and NEW are snapshot folders or JSON files (an older
checkout's script printed its snapshot to stdout).
"""
import argparse
import json
import os
import sys

from baselines.study_record import add_out_arguments, open_record

MODULE = "benchmarks.studies.paper_suite_regression"


def snapshot(preset: str) -> dict:
    from contour_gym.paper import experiments as ps

    out = {}
    rows, _ = ps.fig13(preset)
    for r in rows:
        for c in ("mf", "vg", "ismc"):
            out[f"{r['set']} K={r['K']} {c}"] = [r[c]["contour_error_ave_um"], r[c]["contour_error_max_um"]]
    rows, _ = ps.astroid(preset)
    for r in rows:
        out[f"astroid {r['controller']} {r['cee']}"] = [r["contour_error_ave_um"], r["contour_error_max_um"]]
    return out


def read_snapshot(path: str) -> dict:
    """A snapshot from its folder (DIR/snapshot.json) or a JSON file."""
    if os.path.isdir(path):
        path = os.path.join(path, "snapshot.json")
    with open(path) as fh:
        return json.load(fh)


def compare(old: dict, new: dict, show: int = 10) -> float:
    changes = []
    for key in sorted(set(old) & set(new)):
        for i, label in enumerate(("eps*_ave", "eps*_max")):
            changes.append((new[key][i] / old[key][i] - 1.0, key, label, old[key][i], new[key][i]))
    changes.sort(reverse=True)
    for change, key, label, a, b in changes[:show]:
        print(f"{100 * change:+6.1f} %  {key:40s} {label}: {a:.4g} -> {b:.4g} um")
    return changes[0][0]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("snapshot")
    s.add_argument("--preset", default="ideal", choices=["ideal", "lab", "bench"])
    add_out_arguments(s)
    c = sub.add_parser("compare")
    c.add_argument("old", help="a snapshot folder or JSON file")
    c.add_argument("new", help="a snapshot folder or JSON file")
    args = parser.parse_args(argv)
    if args.cmd == "snapshot":
        record = open_record(s, args, module=MODULE, argv=argv)
        record.add_json("snapshot.json", snapshot(args.preset))
        print(f"wrote {record.write()}")
        return 0
    old, new = (read_snapshot(path) for path in (args.old, args.new))
    worst = compare(old, new)
    print(f"worst change: {100 * worst:+.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
