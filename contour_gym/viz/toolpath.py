"""Plots of a run on a toolpath: the path with its error magnified and coloured by contour
error, and the error and the feed against path length (mm, um, mm/s)."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from ..contours import Contour  # noqa: E402
from .paths import error_magnification, scale_bar_um  # noqa: E402


def plot_toolpath_error(path_png: str, programmed: Contour, xy: np.ndarray, title: str) -> None:
    """The programmed path (black) and the stage's path (mm), its error about the nearest
    programmed point magnified by a 1-2-5 factor and coloured by the contour error (um).

    The factor draws the largest error at about 6 % of the path's size: on a toolpath the
    largest errors are the corners' (the blend and the stage's own lag), and a factor for
    the typical error would draw each corner as a spike across the drawing."""
    theta, dist = programmed.closest(xy)
    foot = programmed.point(theta)
    factor = error_magnification(programmed, dist)
    drawn = foot + factor * (xy - foot)
    curve = programmed.point(np.linspace(0.0, programmed.period, 4000))
    span = float(np.ptp(curve, axis=0).max())
    # a figure of the drawing's own proportions (the scale bar's strip below included), so a long
    # slot is not lost in a square of white
    pts = np.vstack([curve, drawn])
    w, h = np.ptp(pts, axis=0) + 1e-9
    height = float(np.clip(7.0 * (h + 0.12 * span) / w, 2.8, 7.5))
    fig, ax = plt.subplots(figsize=(8.5, height + 1.0), layout="constrained")
    ax.plot(curve[:, 0], curve[:, 1], color="k", lw=0.8, label="programmed path")
    segments = np.stack([drawn[:-1], drawn[1:]], axis=1)
    um = 1e3 * 0.5 * (dist[:-1] + dist[1:])
    lines = LineCollection(segments, cmap="viridis", linewidths=1.4)
    lines.set_array(um)
    ax.add_collection(lines)
    bar = fig.colorbar(lines, ax=ax, shrink=0.9, aspect=25)
    bar.set_label("contour error eps* (um)")
    bar_um = scale_bar_um(span, factor)
    lo = curve.min(axis=0)
    x0, y0 = lo[0], lo[1] - 0.08 * span
    ax.plot([x0, x0 + factor * bar_um * 1e-3], [y0, y0], color="tab:blue", lw=3, solid_capstyle="butt")
    ax.text(x0, y0 + 0.015 * span, f"{bar_um:g} um of error (x{factor:g})", color="tab:blue", fontsize=8,
            va="bottom")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(f"{title}\nerror drawn x{factor:g}; eps* ave {1e3 * float(dist.mean()):.3g} um, "
                 f"max {1e3 * float(dist.max()):.3g} um", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    ax.autoscale_view()
    fig.savefig(path_png, dpi=120)
    plt.close(fig)


def speed_from_positions(t: np.ndarray, xy: np.ndarray, window: float = 1e-3) -> np.ndarray:
    """Path speed (mm/s) by central differences over about ``window`` s: a 0.1 ms difference
    of encoder positions steps by a count per sample (1.25 mm/s at 8,000 counts/mm)."""
    if len(t) < 3:
        return np.zeros(len(t))
    dt = float(np.median(np.diff(t)))
    k = max(1, int(round(0.5 * window / dt))) if dt > 0 else 1
    i = np.arange(len(t))
    lo, hi = np.clip(i - k, 0, len(t) - 1), np.clip(i + k, 0, len(t) - 1)
    span = t[hi] - t[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(span > 0, np.hypot(*(xy[hi] - xy[lo]).T) / span, 0.0)


def travelled(xy: np.ndarray) -> np.ndarray:
    """The distance the stage has travelled (mm) at each row."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])


def plot_error_and_feed(path_png: str, s_ref: np.ndarray, error_um: np.ndarray, planned_speed: np.ndarray,
                        stage_speed: np.ndarray, title: str, xlabel: str = "path length along the program (mm)") -> None:
    """Contour error (um) and feed (mm/s, the plan's, if known, and the stage's) against path
    length (mm): the reference's along the program (a run), or the distance travelled (a log)."""
    fig, (ax_e, ax_f) = plt.subplots(2, 1, figsize=(8.5, 5.5), sharex=True, layout="constrained")
    ax_e.plot(s_ref, error_um, color="tab:red", lw=0.8)
    ax_e.set_ylabel("contour error eps* (um)")
    ax_e.set_ylim(bottom=0.0)
    ax_e.grid(alpha=0.3)
    ax_e.set_title(title, fontsize=10)
    if planned_speed is not None:
        ax_f.plot(s_ref, planned_speed, color="k", lw=1.0, label="planned feed")
    ax_f.plot(s_ref, stage_speed, color="tab:blue", lw=0.7, alpha=0.8, label="stage speed (measured, 1 ms differences)")
    ax_f.set_xlabel(xlabel)
    ax_f.set_ylabel("path speed (mm/s)")
    ax_f.set_ylim(bottom=0.0)
    ax_f.grid(alpha=0.3)
    ax_f.legend(fontsize=8, loc="lower right")
    fig.savefig(path_png, dpi=120)
    plt.close(fig)
