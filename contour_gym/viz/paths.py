"""Paths with the contour error magnified about the nearest contour point (a 1-2-5 factor per
panel, a scale bar of a round length in um, optional marks such as where a run's gains began
to move), and errors against time. Positions in mm."""
import math
from dataclasses import dataclass
from typing import Dict, Optional

import numpy as np
from matplotlib.lines import Line2D

from ..contours import Contour
from ..kernels import layout as K
from .style import (new_figure, save_png)


# ------------------------------------------------------------------------------ paths
def nice_125(value: float, mode: str = "nearest") -> float:
    """A number of the 1-2-5 sequence (..., 0.5, 1, 2, 5, 10, 20, ...) near value: the nearest
    (in ratio), or the largest not above it (mode="down")."""
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"value = {value!r} must be a positive finite number")
    decade = 10.0 ** math.floor(math.log10(value))
    candidates = [m * decade for m in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)]
    if mode == "down":
        return max(c for c in candidates if c <= value * (1.0 + 1e-12))
    return min(candidates, key=lambda c: abs(math.log(c / value)))


def contour_size(contour: Contour) -> float:
    """The larger side of the contour's bounding box (mm)."""
    return float(np.ptp(contour.point(np.linspace(0, contour.period, 400)), axis=0).max())


def magnification(contour: Contour, max_error_mm: float, target_fraction: float = 0.06) -> float:
    """A factor of the 1-2-5 sequence that draws max_error_mm as about target_fraction of the
    contour's size (the nearest such factor, so the drawn error lies within x[0.63, 1.6] of it)."""
    factor = target_fraction * contour_size(contour) / max(float(max_error_mm), 1e-12)
    return nice_125(max(factor, 1e-12))


def error_magnification(contour: Contour, dist_mm: np.ndarray) -> float:
    """The drawing factor for errors ``dist_mm`` about ``contour``: from the 95th percentile,
    so one spike at a cusp does not flatten the rest of a smooth path; from the largest error
    on a toolpath, whose corners (a blend's rounding, the stage's lag) are the errors that
    matter and would otherwise be drawn as spikes across the drawing."""
    from ..contours import Toolpath

    if len(dist_mm) == 0:
        return magnification(contour, 1e-9)
    typical = float(np.max(dist_mm)) if isinstance(contour, Toolpath) else float(np.percentile(dist_mm, 95))
    return magnification(contour, max(typical, 1e-9))


def scale_bar_um(span_mm: float, factor: float, fraction: float = 0.25) -> float:
    """A round (1-2-5) error length in um whose magnified bar is at most fraction of span_mm
    (and at least 0.4 of that)."""
    return nice_125(fraction * span_mm / factor * 1e3, mode="down")


def _nearest(contour, log: np.ndarray):
    xy = log[:, [K.LOG_X, K.LOG_Y]]
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    theta, dist = contour.closest(xy)
    return xy, contour.point(theta), dist


@dataclass(frozen=True)
class PathMarks:
    """Points drawn on one panel of plot_paths, with one legend entry for them."""

    #: (m, 2) positions (mm), drawn where they are (not magnified: put them on the contour)
    xy_mm: np.ndarray
    #: the legend's text
    label: str
    color: str
    marker: str = "o"


def plot_paths(path_png: str, contour: Contour, logs: Dict[str, np.ndarray], title: str,
               marks: Optional[Dict[str, PathMarks]] = None) -> None:
    """Contour and actual paths, one panel per run, the error magnified about the nearest contour
    points by a 1-2-5 factor chosen for that panel, with a scale bar of a round length in um;
    ``marks`` (by the runs' labels) adds points to a run's panel and an entry to the legend."""
    marks = {label: m for label, m in (marks or {}).items() if label in logs and len(m.xy_mm)}
    near = {label: _nearest(contour, log) for label, log in logs.items()}
    curve = contour.point(np.linspace(0, contour.period, 2000))
    span = float(np.ptp(curve, axis=0).max())
    panels = []
    for label, (xy, foot, dist) in near.items():
        factor = error_magnification(contour, dist)
        panels.append((label, factor, foot + factor * (xy - foot), dist))
    # one drawing box for every panel: the contour and the drawn paths, a spike reaching more
    # than 0.15 of the contour's size beyond the contour left cut (its size is in the panel title)
    pts = np.vstack([curve] + [d for _, _, d, _ in panels if len(d)])
    lo = np.maximum(pts.min(axis=0), curve.min(axis=0) - 0.15 * span)
    hi = np.minimum(pts.max(axis=0), curve.max(axis=0) + 0.15 * span)
    margin = 0.04 * span
    strip = 0.14 * span  # room under the drawing for the scale bar
    box_w = hi[0] - lo[0] + 2 * margin
    box_h = hi[1] - lo[1] + strip + 2 * margin
    n = len(panels)
    ncols = n if n <= 3 else int(math.ceil(n / 2.0))
    nrows = int(math.ceil(n / ncols))
    panel_w = 4.2
    # the axes get about 0.8 of the panel's width (tick labels, y label); + room for the two-line title
    panel_h = min(max(0.8 * panel_w * box_h / box_w, 1.4), 5.0) + 1.1
    fig, axes = new_figure(nrows, ncols, figsize=(panel_w * ncols + 0.4, panel_h * nrows + 0.7), squeeze=False)
    if nrows > 1:
        fig.get_layout_engine().set(hspace=0.06)  # keep a row's x label off the next row's title
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, (label, factor, drawn, dist) in zip(axes.flat, panels):
        bar_um = scale_bar_um(span, factor)
        ax.plot(curve[:, 0], curve[:, 1], color="k", lw=0.9, zorder=2)
        ax.plot(drawn[:, 0], drawn[:, 1], color="tab:red", lw=0.9, zorder=3)
        x0, y0 = lo[0], lo[1] - 0.09 * span
        ax.plot([x0, x0 + factor * bar_um * 1e-3], [y0, y0], color="tab:blue", lw=3, solid_capstyle="butt")
        ax.text(x0, y0 + 0.02 * span, f"{bar_um:g} um of error (x{factor:g})", color="tab:blue", fontsize=8,
                va="bottom")
        ax.set_xlim(lo[0] - margin, hi[0] + margin)
        ax.set_ylim(lo[1] - strip - margin, hi[1] + margin)
        if label in marks:
            m = marks[label]
            ax.plot(m.xy_mm[:, 0], m.xy_mm[:, 1], ls="none", marker=m.marker, ms=7, color=m.color, mec="k",
                    mew=0.8, zorder=5)
        ax.set_aspect("equal")
        stats = (f"error drawn x{factor:g}; eps* ave {1e3 * float(np.mean(dist)):.3g} um, "
                 f"max {1e3 * float(np.max(dist)):.3g} um") if len(dist) else "no samples"
        ax.set_title(f"{label}\n{stats}", fontsize=9)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.tick_params(labelsize=8)
    handles = [Line2D([], [], color="k", lw=0.9, label="contour"),
               Line2D([], [], color="tab:red", lw=0.9, label="actual path, error magnified (factor per panel)"),
               Line2D([], [], color="tab:blue", lw=3, label="scale bar: error length in um")]
    handles += [Line2D([], [], ls="none", marker=m.marker, ms=7, color=m.color, mec="k", mew=0.8, label=m.label)
                for m in marks.values()]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    save_png(fig, path_png, title)


# ------------------------------------------------------------------------------ against time
def plot_error_time(path_png: str, logs: Dict[str, np.ndarray], title: str, column: int = K.LOG_ESTAR,
                    ylabel: str = "contour error eps* (um)") -> None:
    fig, ax = new_figure(figsize=(8, 3.5))
    for i, (label, log) in enumerate(logs.items()):
        ok = np.isfinite(log[:, K.LOG_T])
        ax.plot(log[ok, K.LOG_T], 1e3 * log[ok, column], lw=0.8, label=label, zorder=3 + len(logs) - i)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(fontsize=8, loc="upper right")
    save_png(fig, path_png)
