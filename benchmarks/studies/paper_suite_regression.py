"""Compare the paper suite's contour errors between two checkouts of the project.

    python benchmarks/paper_suite_regression.py snapshot --preset ideal > new.json   # in each checkout
    python benchmarks/paper_suite_regression.py compare old.json new.json            # worst changes first

A snapshot holds eps*_ave and eps*_max (um) of every Fig. 13 and astroid run (MF-ISMC, VG-CCC,
plain ISMC). It uses only the API both sides have (paper_suite.fig13 and .astroid).
"""
import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def snapshot(preset: str) -> dict:
    from contour_gym import paper_suite as ps

    out = {}
    rows, _ = ps.fig13(preset)
    for r in rows:
        for c in ("mf", "vg", "ismc"):
            out[f"{r['set']} K={r['K']} {c}"] = [r[c]["contour_error_ave_um"], r[c]["contour_error_max_um"]]
    rows, _ = ps.astroid(preset)
    for r in rows:
        out[f"astroid {r['controller']} {r['cee']}"] = [r["contour_error_ave_um"], r["contour_error_max_um"]]
    return out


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
    c = sub.add_parser("compare")
    c.add_argument("old")
    c.add_argument("new")
    args = parser.parse_args(argv)
    if args.cmd == "snapshot":
        print(json.dumps(snapshot(args.preset)))
        return 0
    with open(args.old) as fh:
        old = json.load(fh)
    with open(args.new) as fh:
        new = json.load(fh)
    worst = compare(old, new)
    print(f"worst change: {100 * worst:+.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
