"""Evaluation figures: the paths side by side, the contour error against time, the gains chosen."""
import os
import re
from typing import Dict, List, Optional, Sequence, Tuple

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from contour_gym.envs.gains import GAIN_NAMES, PAPER_GAINS, GainMap
from contour_gym.kernels import layout as K
from contour_gym.viz.paths import PathMarks, plot_paths
from contour_gym.viz.style import DPI

#: y label (with units) per gain, as in contour_gym.envs.gains
GAIN_LABELS = {"gamma": "gamma (-)", "a": "a (1/s)", "b": "b (1/s)", "kappa": "kappa (-)", "mu": "mu (mm/s)"}
#: line style, marker per policy in order of appearance: constant gains that coincide (the
#: baselines all run the paper's) stay visible by their dashes and staggered markers
_POLICY_STYLES = (("-", "o"), ("--", "s"), ((0, (1, 1.5)), "^"), ("-.", "D"), ((0, (6, 2, 1, 2, 1, 2)), "v"),
                  ((0, (3, 1)), "P"))


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")


def _policy_styles(policies: Sequence[str]) -> Dict[str, Dict]:
    return {p: {"color": f"C{i % 10}", "ls": _POLICY_STYLES[i % len(_POLICY_STYLES)][0],
                "marker": _POLICY_STYLES[i % len(_POLICY_STYLES)][1]} for i, p in enumerate(policies)}


def _plain_log_ticks(ax) -> None:
    ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def plot_error(path_png: str, picks: Dict, styles: Dict[str, Dict], title: str) -> None:
    fig, ax = plt.subplots(figsize=(9, 3.8), layout="constrained")
    for i, (p, t) in enumerate(picks.items()):
        log = t["log"]
        ok = np.isfinite(log[:, K.LOG_T])
        ax.plot(log[ok, K.LOG_T], 1e3 * log[ok, K.LOG_ESTAR], lw=0.8, color=styles[p]["color"],
                label=f"{p} (ave {1e3 * np.nanmean(log[ok, K.LOG_ESTAR]):.3g} um)", zorder=3 + len(picks) - i)
    # log axis: the policies' errors differ by orders of magnitude; the floor of the axis is the
    # 5th percentile of the smallest error, so the sample-to-sample dips to zero do not stretch it
    ax.set_yscale("log")
    lows = [np.nanpercentile(1e3 * t["log"][:, K.LOG_ESTAR], 5) for t in picks.values()]
    lows = [v for v in lows if np.isfinite(v) and v > 0]
    highs = [np.nanmax(1e3 * t["log"][:, K.LOG_ESTAR]) for t in picks.values()]
    highs = [v for v in highs if np.isfinite(v) and v > 0]
    if lows and highs:
        ax.set_ylim(min(lows) / 2.0, max(highs) * 1.6)
    _plain_log_ticks(ax)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("contour error eps* (um)")
    ax.grid(alpha=0.3, which="major")
    ax.set_title(title)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.savefig(path_png, dpi=DPI)
    plt.close(fig)


def gain_steps(gains: np.ndarray, decision_period: float,
               log: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray]:
    """(time s, values) of one gain's staircase: each decision's gain is in force from the start
    of its period to the next one, and the last to the run's end where the log shows it ended
    sooner (a 10 s decision on a 2.5 s run is drawn to 2.5 s)."""
    time = np.arange(len(gains) + 1) * decision_period
    if not len(gains):
        return time[:0], gains
    logged = np.asarray(log)[:, K.LOG_T] if log is not None else np.array([])
    if np.isfinite(logged).any():
        time[-1] = min(time[-1], max(float(np.nanmax(logged)), time[-2]))
    return time, np.append(gains, gains[-1])


def plot_gains(path_png: str, picks: Dict, styles: Dict[str, Dict], title: str) -> None:
    """The gains in force against time, one log-scaled panel per gain, with the allowed range
    (the env's action box) shaded and the paper's value as a reference line."""
    names = [g for g in GAIN_NAMES if any(g in t["gain_names"] for t in picks.values())]
    fig, axes = plt.subplots(1, len(names), figsize=(3.3 * len(names) + 0.5, 3.9), sharex=True, squeeze=False,
                             layout="constrained")
    axes = axes[0]
    default_map = GainMap(tuple(names))
    default = default_map.bounds()
    own_boxes: Dict[str, float] = {}  # policy -> span of its own box, where it is not the default one
    for ax, name in zip(axes, names):
        lo, hi = default[name]
        ax.axhspan(lo, hi, color="0.88", zorder=0)
        ax.axhline(PAPER_GAINS[name], color="k", lw=3.0, alpha=0.25, zorder=1)
        y_all = [lo, hi]
        for p, t in picks.items():
            if name not in t["gain_names"]:
                continue
            j = list(t["gain_names"]).index(name)
            g = np.asarray(t["gains"])[:, j]
            time, values = gain_steps(g, t["decision_period"], t.get("log"))
            st = styles[p]
            k = list(picks).index(p)
            every = max(len(time) // 6, 1)
            ax.plot(time, values, drawstyle="steps-post", color=st["color"], ls=st["ls"], lw=1.2, zorder=3 + k,
                    marker=st["marker"], ms=5, markevery=(int(k * every / max(len(picks), 1)) % every, every),
                    mfc="white", mew=1.2)
            y_all += [float(np.min(g)), float(np.max(g))] if len(g) else []
            box = (t.get("gain_bounds") or {}).get(name)
            if box is not None and not np.allclose(box, (lo, hi), rtol=1e-6):
                own_boxes[p] = float(np.sqrt(box[1] / box[0]))
                for edge in box:
                    ax.axhline(edge, color=st["color"], ls=(0, (2, 2)), lw=1.0, zorder=2)
                y_all += list(box)
        ax.set_yscale("log")
        ax.set_ylim(min(y_all) / 1.35, max(y_all) * 1.35)
        _plain_log_ticks(ax)
        ax.set_ylabel(GAIN_LABELS.get(name, name))
        ax.set_title(name)
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3, which="major")
    handles: List = [Line2D([], [], color=styles[p]["color"], ls=styles[p]["ls"], marker=styles[p]["marker"],
                            mfc="white", mew=1.2, lw=1.2, label=p) for p in picks]
    span = f"{default_map.span:g}"
    handles += [Line2D([], [], color="k", lw=3.0, alpha=0.25, label="paper's gain"),
                Patch(color="0.88", label=f"allowed range (env action box): paper's gain x[1/{span}, {span}]")]
    for p, sp in own_boxes.items():
        handles.append(Line2D([], [], color=styles[p]["color"], ls=(0, (2, 2)), lw=1.0,
                              label=f"{p}'s own range: its base gains x[1/{sp:.3g}, {sp:.3g}]"))
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 3), fontsize=8, frameon=False)
    fig.suptitle(title)
    fig.savefig(path_png, dpi=DPI)
    plt.close(fig)


def switch_marks(label: str, trace: Dict, style: Dict) -> Optional[PathMarks]:
    """Where a run's gains began to move (its gain_switch_times_s): the reference position (mm)
    at each switch's time, read from the run's log, in the policy's colour and marker; None for
    a run without switches."""
    times = np.asarray(trace.get("gain_switch_times_s") or [], dtype=float)
    log = trace["log"]
    ok = np.isfinite(log[:, K.LOG_T])
    if not len(times) or not ok.any():
        return None
    t = log[ok, K.LOG_T]
    xy = np.column_stack([np.interp(times, t, log[ok, K.LOG_XR]), np.interp(times, t, log[ok, K.LOG_YR])])
    count = f"{len(times)} gain switch" + ("" if len(times) == 1 else "es")
    return PathMarks(xy, f"{label} ({count}: where, on the reference)", style["color"], style["marker"])


def period_label(seconds: float) -> str:
    """A decision period for a title: ms below a second, s from one up (10 ms, 0.1 s is 100 ms, 10 s)."""
    return f"{1e3 * seconds:g} ms" if seconds < 1.0 else f"{seconds:g} s"


def plot_evaluation(out_dir: str, traces: Dict) -> None:
    """One set of figures per contour, for the first seed of each policy."""
    contours_seen = dict.fromkeys((c, s) for (_, c, s) in traces)
    first_seed = {}
    for contour, seed in contours_seen:
        first_seed.setdefault(contour, seed)
    styles = _policy_styles(list(dict.fromkeys(p for (p, _, _) in traces)))
    for contour, seed in first_seed.items():
        picks = {p: t for (p, c, s), t in traces.items() if c == contour and s == seed}
        curve = next(iter(picks.values()))["contour"]
        slug = _slug(contour)
        marks = {p: m for p, t in picks.items() if (m := switch_marks(p, t, styles[p])) is not None}
        plot_paths(os.path.join(out_dir, f"paths_{slug}.png"), curve, {p: t["log"] for p, t in picks.items()},
                   f"Paths: {contour}, seed {seed}", marks)
        plot_error(os.path.join(out_dir, f"error_{slug}.png"), picks, styles,
                   f"Contour error against time: {contour}, seed {seed}")
        plot_gains(os.path.join(out_dir, f"gains_{slug}.png"), picks, styles,
                   f"Gains in force (one decision every {period_label(next(iter(picks.values()))['decision_period'])}): "
                   f"{contour}, seed {seed}")
