"""The robustness suite's table: each policy's errors unloaded and under each load, and their ratio.

`evaluate --suite robustness` runs the test suite's cases three times (envs/suites.py
robustness_cases: unloaded, a 1 V load step at 1 s, friction x1.5 from 1 s); a row's contour
is named "CASE | VARIANT". Per policy and variant this module gives the mean over cases and
seeds of eps*_max and eps*_true_max (um) and, when the metrics carry it,
path_deviation_max_um (the two-sided distance of the traced path; the column is left out
while the core does not report it), with the worst and the mean over cases of the ratio
loaded / unloaded of eps*_max (the issue's target: the tuned gains within 2x).
"""
from typing import Dict, List

import numpy as np

#: the errors the table reports, when the rows' metrics have them (um)
ERROR_KEYS = ("contour_error_max_um", "contour_error_true_max_um", "path_deviation_max_um")
UNLOADED = "unloaded"
SEPARATOR = " | "


def split_case(contour: str) -> List[str]:
    """(case, variant) of a robustness row's contour name; a name without a variant is unloaded."""
    case, _, variant = contour.partition(SEPARATOR)
    return [case, variant or UNLOADED]


def robustness_table(rows: List[Dict]) -> List[Dict]:
    """Per policy and variant: runs, diverged, the mean of each ERROR_KEYS metric present, and
    eps*_max's ratio to the same case and seed unloaded (worst and mean over the runs)."""
    keys = [k for k in ERROR_KEYS if rows and all(k in r["metrics"] for r in rows)]
    unloaded = {(r["policy"], split_case(r["contour"])[0], r["seed"]): r["metrics"] for r in rows
                if split_case(r["contour"])[1] == UNLOADED}
    out = []
    for policy in dict.fromkeys(r["policy"] for r in rows):
        for variant in dict.fromkeys(split_case(r["contour"])[1] for r in rows):
            sel = [r for r in rows if r["policy"] == policy and split_case(r["contour"])[1] == variant]
            if not sel:
                continue
            entry = {"policy": policy, "variant": variant, "runs": len(sel),
                     "diverged": int(sum(bool(r["metrics"]["diverged"]) for r in sel))}
            for k in keys:
                entry[k] = float(np.mean([r["metrics"][k] for r in sel]))
            ratios = [r["metrics"]["contour_error_max_um"] / base["contour_error_max_um"]
                      for r in sel for base in [unloaded.get((policy, split_case(r["contour"])[0], r["seed"]))]
                      if base is not None and base["contour_error_max_um"] > 0.0]
            entry["eps_max_ratio_worst"] = float(max(ratios)) if ratios else float("nan")
            entry["eps_max_ratio_mean"] = float(np.mean(ratios)) if ratios else float("nan")
            out.append(entry)
    return out


def print_robustness(rows: List[Dict]) -> None:
    """The robustness table, one line per policy and variant (um; ratios to unloaded)."""
    table = robustness_table(rows)
    if not table:
        return
    print("\nRobustness, mean over cases and seeds (um); eps*_max loaded / unloaded, worst and mean:")
    if "path_deviation_max_um" not in table[0]:
        print("  (path_deviation_max is not in these metrics yet: eps*_max and eps*_true_max only)")
    for e in table:
        extra = f"  path dev max {e['path_deviation_max_um']:8.2f}" if "path_deviation_max_um" in e else ""
        print(f"  {e['policy']:14s} {e['variant']:24s} eps*_max {e['contour_error_max_um']:8.2f}  "
              f"eps*_true_max {e['contour_error_true_max_um']:8.2f}{extra}  ratio worst "
              f"{e['eps_max_ratio_worst']:5.2f} mean {e['eps_max_ratio_mean']:5.2f}  "
              f"diverged {e['diverged']}/{e['runs']}")
