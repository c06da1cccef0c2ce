"""Evaluation figures: the paths side by side, the contour error against time, the gains chosen."""
import os
import re
from typing import Dict

import matplotlib.pyplot as plt
import numpy as np

from contour_gym.kernels import layout as K
from contour_gym.plots import plot_paths


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")


def plot_evaluation(out_dir: str, traces: Dict) -> None:
    """One set of figures per contour, for the first seed of each policy."""
    contours_seen = dict.fromkeys((c, s) for (_, c, s) in traces)
    first_seed = {}
    for contour, seed in contours_seen:
        first_seed.setdefault(contour, seed)
    for contour, seed in first_seed.items():
        picks = {p: t for (p, c, s), t in traces.items() if c == contour and s == seed}
        curve = next(iter(picks.values()))["contour"]
        slug = _slug(contour)
        plot_paths(os.path.join(out_dir, f"paths_{slug}.png"), curve, {p: t["log"] for p, t in picks.items()},
                   f"{contour}, seed {seed}")
        fig, ax = plt.subplots(figsize=(8, 3.5))
        for p, t in picks.items():
            ax.plot(t["log"][:, K.LOG_T], 1e3 * t["log"][:, K.LOG_ESTAR], lw=0.8, label=p)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("contour error eps* (um)")
        ax.set_title(contour)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, f"error_{slug}.png"), dpi=110)
        plt.close(fig)
        fig, axes = plt.subplots(1, 5, figsize=(15, 3), sharex=True)
        for p, t in picks.items():
            steps = np.arange(1, len(t["gains"]) + 1) * t["decision_period"]
            for j, name in enumerate(t["gain_names"]):
                ax = axes[("gamma", "a", "b", "kappa", "mu").index(name)]
                ax.plot(steps, t["gains"][:, j], lw=0.9, label=p)
                ax.set_title(name)
        for ax in axes:
            ax.set_xlabel("t (s)")
        axes[0].legend(fontsize=7)
        fig.suptitle(f"gains in force: {contour}")
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, f"gains_{slug}.png"), dpi=110)
        plt.close(fig)
