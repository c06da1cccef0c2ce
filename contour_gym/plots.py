"""Matplotlib figures of the reproduction (PNG files). Errors are drawn in micrometres."""
from typing import Dict, List, Sequence

import matplotlib.pyplot as plt  # matplotlib picks a headless backend itself where there is no display
import numpy as np

from .kernels import layout as K


def _save(fig, path_png: str, title: str = None) -> None:
    """Title, tight layout, write the PNG, free the figure."""
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def _nearest(contour, log: np.ndarray):
    xy = log[:, [K.LOG_X, K.LOG_Y]]
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    theta, dist = contour.closest(xy)
    return xy, contour.point(theta), dist


def magnification(contour, max_error_mm: float, target_fraction: float = 0.06) -> float:
    """A round factor that draws max_error_mm as about target_fraction of the contour's size."""
    size = np.ptp(contour.point(np.linspace(0, contour.period, 400)), axis=0).max()
    factor = target_fraction * size / max(max_error_mm, 1e-12)
    return float(10.0 ** np.floor(np.log10(factor)))


def plot_paths(path_png: str, contour, logs: Dict[str, np.ndarray], title: str) -> None:
    """Contour and actual paths, the error magnified about the nearest contour points by one
    factor for every panel, with a scale bar in micrometres."""
    near = {label: _nearest(contour, log) for label, log in logs.items()}
    # the 95th percentile, so one spike at a cusp does not flatten the rest of the path
    factor = magnification(contour, max(np.percentile(d, 95) for _, _, d in near.values()))
    fig, axes = plt.subplots(1, len(logs), figsize=(5 * len(logs), 5), squeeze=False)
    curve = contour.point(np.linspace(0, contour.period, 2000))
    span = np.ptp(curve, axis=0).max()
    bar_um = float(10.0 ** np.floor(np.log10(0.15 * span / factor * 1e3)))  # a round bar length
    for ax, (label, (xy, foot, _)) in zip(axes[0], near.items()):
        drawn = foot + factor * (xy - foot)
        ax.plot(curve[:, 0], curve[:, 1], "k-", lw=0.8, label="contour")
        ax.plot(drawn[:, 0], drawn[:, 1], "r-", lw=0.8, label=f"path, error x{factor:g}")
        x0, y0 = curve[:, 0].min(), curve[:, 1].min()
        ax.plot([x0, x0 + factor * bar_um * 1e-3], [y0, y0], "b-", lw=3)
        ax.text(x0, y0 + 0.03 * span, f"{bar_um:g} um of error", color="b", fontsize=8)
        ax.set_aspect("equal")
        ax.set_title(label)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.legend(loc="upper right", fontsize=8)
    _save(fig, path_png, title)


def plot_error_time(path_png: str, logs: Dict[str, np.ndarray], title: str, column: int = K.LOG_ESTAR,
                    ylabel: str = "contour error eps* (um)") -> None:
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for label, log in logs.items():
        ok = np.isfinite(log[:, K.LOG_T])
        ax.plot(log[ok, K.LOG_T], 1e3 * log[ok, column], lw=0.8, label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    _save(fig, path_png)


def plot_estimation_error_time(path_png: str, contour, log: np.ndarray, title: str,
                               labels: Sequence[str] = ("Newton CEE", "static CEE (monitor)")) -> None:
    """Fig. 16: delta of the controller's CEE and of the monitor CEE against time."""
    ok = np.isfinite(log[:, K.LOG_T])
    t = log[ok, K.LOG_T]
    estar = log[ok, K.LOG_ESTAR]
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for col, label in zip((K.LOG_EPS, K.LOG_EPS_MON), labels):
        ax.semilogy(t, np.maximum(1e3 * np.abs(log[ok, col] - estar), 1e-7), lw=0.8, label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("delta (um)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    _save(fig, path_png)


def plot_fig11(path_png: str, rows: List[Dict]) -> None:
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for preset in sorted({r["preset"] for r in rows}):
        sel = [r for r in rows if r["preset"] == preset]
        n = [r["iterations"] for r in sel]
        ax.semilogy(n, [max(r["delta_max_um"], 1e-9) for r in sel], "o-", label=f"{preset}: delta_max")
        ax.semilogy(n, [max(r["delta_ave_um"], 1e-9) for r in sel], "s--", label=f"{preset}: delta_ave")
    ax.set_xlabel("Newton iterations N")
    ax.set_ylabel("estimation error (um)")
    ax.set_title("Fig. 11: Newton CEE precision against N (circle r = 10 mm, 10 pi mm/s, gamma = 0)")
    ax.legend(fontsize=8)
    _save(fig, path_png)


def plot_fig12(path_png: str, rows: List[Dict]) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for ax, key in zip(axes, ("delta_max_um", "delta_ave_um")):
        for preset in sorted({r["preset"] for r in rows}):
            sel = [r for r in rows if r["preset"] == preset]
            k = [r["K"] for r in sel]
            ax.semilogy(k, [max(r["static"][key], 1e-9) for r in sel], "o-", label=f"{preset}: static")
            ax.semilogy(k, [max(r["newton"][key], 1e-9) for r in sel], "s--", label=f"{preset}: Newton")
        ax.set_xlabel("K (feedrate 5 K pi mm/s)")
        ax.set_ylabel(key.replace("_um", " (um)"))
        ax.legend(fontsize=8)
    _save(fig, path_png, "Fig. 12: static against Newton CEE on R_pi (MF-ISMC, gamma = 20)")


def plot_fig13(path_png: str, rows: List[Dict]) -> None:
    sets = [s for s in ("R_pi", "R_2pi") if any(r["set"] == s for r in rows)]
    fig, axes = plt.subplots(len(sets), 2, figsize=(10, 3.3 * len(sets)), squeeze=False)
    for i, set_name in enumerate(sets):
        for j, key in enumerate(("contour_error_max_um", "contour_error_ave_um")):
            ax = axes[i, j]
            for preset in sorted({r["preset"] for r in rows}):
                sel = [r for r in rows if r["set"] == set_name and r["preset"] == preset]
                k = [r["K"] for r in sel]
                for ctrl, style in (("mf", "o-"), ("vg", "s--"), ("ismc", "^:")):
                    ax.plot(k, [r[ctrl][key] for r in sel], style, label=f"{preset}: {ctrl}")
            ax.set_xlabel("K")
            ax.set_ylabel(key.replace("contour_error_", "eps*_").replace("_um", " (um)"))
            ax.set_title(set_name)
            ax.legend(fontsize=7)
    _save(fig, path_png, "Fig. 13: MF-ISMC against VG-CCC and plain ISMC")


def plot_cee_sweep(path_png: str, rows: List[Dict]) -> None:
    contours_ = list(dict.fromkeys(r["contour"] for r in rows))
    cees = list(dict.fromkeys(r["cee"] for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, pick in zip(axes, (contours_[0], contours_[-1])):
        for cee in cees:
            sel = [r for r in rows if r["contour"] == pick and r["cee"] == cee]
            ax.semilogy([r["lag_mm"] for r in sel], [max(r["delta_ave_um"], 1e-9) for r in sel], "o-", label=cee)
        ax.set_xlabel("lag behind the reference point (mm)")
        ax.set_ylabel("delta_ave (um)")
        ax.set_title(pick)
        ax.legend(fontsize=8)
    _save(fig, path_png, "Estimator sweep: positions lagging the reference point, 0.2 mm off the contour")
