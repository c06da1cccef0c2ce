"""The issue-4 comparison: trained agents against tuned fixed gains, the paper's gains, VG-CCC and ISMC.

    python benchmarks/agents_vs_baselines.py --runs RUNS_DIR --tuned TUNED.json --out DIR [--seeds 3]

RUNS_DIR holds `contour-gym train` folders named ALGO_sSEED (e.g. ppo_s0, sac_s2). Every policy
runs the held-out suite in the bench preset for evaluation seeds 0..seeds-1. An agent's figure
is its mean over contours and evaluation seeds; the table gives, per algorithm, the mean and
the spread (standard deviation) over its training seeds; fixed policies give the spread over
evaluation seeds. Writes DIR/comparison.json and DIR/comparison.md (a table for the README).
"""
import argparse
import glob
import json
import os
import re
import sys
from collections import defaultdict

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from baselines.evaluation import evaluate  # noqa: E402

KEYS = ("contour_error_ave_um", "contour_error_max_um", "tracking_rms_um")


def per_policy_means(rows):
    """policy -> seed -> mean over contours of each key."""
    acc = defaultdict(lambda: defaultdict(list))
    for r in rows:
        acc[r["policy"]][r["seed"]].append(r["metrics"])
    out = {}
    for policy, by_seed in acc.items():
        out[policy] = {seed: {k: float(np.mean([m[k] for m in ms])) for k in KEYS} |
                       {"diverged": int(sum(m["diverged"] for m in ms))} for seed, ms in by_seed.items()}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", required=True)
    p.add_argument("--tuned", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", type=int, default=3)
    args = p.parse_args(argv)
    runs = sorted(d for d in glob.glob(os.path.join(args.runs, "*_s*")) if os.path.isfile(os.path.join(d, "config.json")))
    policies = [f"agent:{d}" for d in runs] + [f"tuned:{args.tuned}", "reference", "vg-ccc", "ismc"]
    rows, _ = evaluate(policies, suite="heldout", plant="bench", seeds=args.seeds)
    means = per_policy_means(rows)
    groups = defaultdict(list)  # algorithm or fixed policy -> list of per-run (or per-eval-seed) figures
    for policy, by_seed in means.items():
        m = re.search(r"/([a-z0-9_]+?)_s(\d+)$", policy)
        if m:  # an agent: one figure per training run, the mean over evaluation seeds
            groups[m.group(1)].append({k: float(np.mean([v[k] for v in by_seed.values()])) for k in KEYS} |
                                      {"diverged": sum(v["diverged"] for v in by_seed.values()), "run": policy})
        else:
            name = "tuned" if policy.startswith("tuned:") else policy
            groups[name] += [dict(v, run=policy) for v in by_seed.values()]
    table = []
    for name, items in groups.items():
        entry = {"policy": name, "n": len(items), "diverged": int(sum(i["diverged"] for i in items))}
        for k in KEYS:
            v = np.array([i[k] for i in items])
            entry[k] = float(v.mean())
            entry[k + "_std"] = float(v.std(ddof=1)) if len(v) > 1 else 0.0
        table.append(entry)
    ref = next(t for t in table if t["policy"] == "reference")
    tuned = next(t for t in table if t["policy"] == "tuned")
    for t in table:
        t["ave_vs_tuned_pct"] = 100.0 * (t["contour_error_ave_um"] / tuned["contour_error_ave_um"] - 1.0)
        t["tracking_vs_reference_pct"] = 100.0 * (t["tracking_rms_um"] / ref["tracking_rms_um"] - 1.0)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "comparison.json"), "w") as fh:
        json.dump({"table": table, "rows": rows, "runs": runs}, fh, indent=1)
    lines = ["| policy | runs or seeds | eps*_ave (um) | eps*_max (um) | tracking RMS (um) | eps*_ave vs tuned | "
             "tracking vs reference | diverged |", "|---|---|---|---|---|---|---|---|"]
    for t in sorted(table, key=lambda t: t["contour_error_ave_um"]):
        lines.append(f"| {t['policy']} | {t['n']} | {t['contour_error_ave_um']:.2f} +- {t['contour_error_ave_um_std']:.2f} "
                     f"| {t['contour_error_max_um']:.1f} +- {t['contour_error_max_um_std']:.1f} "
                     f"| {t['tracking_rms_um']:.1f} +- {t['tracking_rms_um_std']:.1f} | {t['ave_vs_tuned_pct']:+.1f} % "
                     f"| {t['tracking_vs_reference_pct']:+.1f} % | {t['diverged']} |")
    text = "\n".join(lines)
    with open(os.path.join(args.out, "comparison.md"), "w") as fh:
        fh.write(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
