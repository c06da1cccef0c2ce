"""Matplotlib figures of the reproduction (PNG files). Errors are drawn in micrometres.

Conventions shared by every figure:

* one colour per plant preset, one marker and line style per method, so three presets stay
  legible; the calibrated "bench" preset (the one shown beside the paper's numbers) is drawn
  boldest and underneath, so a thinner curve with the same values shows inside it;
* estimation errors under DELTA_FLOOR_UM (float64 round-off) are drawn *at* a labelled
  dashed floor line with hollow markers (Fig. 16: on lanes in a shaded strip under it),
  never hidden under a silent clamp;
* points that would sit on one another at the floor (or, in the estimator sweep, anywhere)
  are offset sideways a little, so every curve shows;
* paths: the error is magnified about the nearest contour point by a factor of the 1-2-5
  sequence chosen per panel, with a scale bar of a round length in micrometres.
"""
import math
from typing import Dict, List, Sequence, Tuple

import matplotlib.pyplot as plt  # matplotlib picks a headless backend itself where there is no display
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

from .kernels import layout as K

#: an estimation error below this (um) is float64 round-off (paper_suite.DELTA_FLOOR_UM)
FLOOR_UM = 1e-9
try:  # the one definition, where the experiments can be imported
    from .paper_suite import DELTA_FLOOR_UM as FLOOR_UM  # noqa: F811
except Exception:  # pragma: no cover - plots stay usable while the kernel is rebuilt
    pass

DPI = 110
FLOOR_COLOUR = "0.35"
_PRESET_ORDER = ("bench", "lab", "ideal")
_PRESET_COLOURS = {"bench": "tab:red", "lab": "tab:blue", "ideal": "tab:green"}
_PRESET_LABELS = {"bench": "bench (calibrated)"}
_SPARE_COLOURS = ("tab:purple", "tab:brown", "tab:olive", "tab:cyan", "tab:pink", "tab:orange")
#: marker, line style per method, in order of use
_STYLES = (("o", "-"), ("s", "--"), ("^", ":"), ("D", "-."), ("v", (0, (5, 1.5, 1, 1.5, 1, 1.5))),
           ("P", (0, (1, 1))))


# ------------------------------------------------------------------------------ helpers
def _save(fig, path_png: str, title: str = None) -> None:
    """Title, layout (the figure's constrained layout, which leaves room for the title), PNG, close."""
    if fig.get_layout_engine() is None:
        fig.set_layout_engine("constrained")
    if title:
        fig.suptitle(title)
        fig.get_layout_engine().set(h_pad=0.08)  # a little air between the title and the panels' titles
    fig.savefig(path_png, dpi=DPI)
    plt.close(fig)


def _figure(*args, **kwargs):
    return plt.subplots(*args, layout="constrained", **kwargs)


def _presets(rows: List[Dict]) -> List[str]:
    """The presets of rows, bench first, then lab, ideal, then any other in order of appearance."""
    seen = list(dict.fromkeys(r["preset"] for r in rows if "preset" in r))
    known = [p for p in _PRESET_ORDER if p in seen]
    return known + [p for p in seen if p not in known]


def _preset_colour(preset: str, presets: Sequence[str]) -> str:
    if preset in _PRESET_COLOURS:
        return _PRESET_COLOURS[preset]
    others = [p for p in presets if p not in _PRESET_COLOURS]
    return _SPARE_COLOURS[others.index(preset) % len(_SPARE_COLOURS)]


def _preset_label(preset: str) -> str:
    return _PRESET_LABELS.get(preset, preset)


def _emphasis(preset: str) -> Tuple[float, float, float]:
    """Line width, z-order and marker size: the bench runs (shown beside the paper) boldest, drawn
    under the others, so a thinner curve on the same values shows inside the bench's."""
    return (2.6, 3.0, 7.5) if preset == "bench" else (1.3, 3.5, 5.0)


def _offsets(n: int, xs: Sequence[float], logx: bool = False, fraction: float = 0.025) -> np.ndarray:
    """n sideways offsets centred on zero (in decades when logx): fraction of the x range apart,
    at most so far that the groups about neighbouring x values stay apart."""
    v = np.unique(np.log10(np.asarray(xs, dtype=float)) if logx else np.asarray(xs, dtype=float))
    if n < 2 or len(v) == 0:
        return np.zeros(max(n, 0))
    spread = float(v[-1] - v[0]) if len(v) > 1 else 1.0
    step = fraction * spread
    if len(v) > 1:
        step = min(step, 0.8 * float(np.diff(v).min()) / (n - 1))
    return (np.arange(n) - (n - 1) / 2.0) * step


def _percent(share: float) -> str:
    """A share in % that does not round a few samples away: 0 %, < 1 %, 37 %, > 99 %, 100 %."""
    if 0.0 < share < 1.0:
        return "< 1 %"
    if 99.0 < share < 100.0:
        return "> 99 %"
    return f"{share:.0f} %"


def _sci(value: float) -> str:
    """1e-09 -> '1e-9'."""
    mant, exp = f"{value:.0e}".split("e")
    return f"{mant}e{int(exp)}"


def _series(ax, x, y, colour, marker, ls, floor: float = None, dx: float = 0.0, dx_floor: float = None,
            logx: bool = False, lw: float = 1.3, z: float = 3.0, ms: float = 5.5) -> None:
    """One curve: filled markers on measured values, hollow markers where the value is below the
    floor (drawn at the floor). dx shifts the curve sideways, dx_floor (default dx) its points at
    the floor (in decades when logx)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    below = (y < floor) if floor is not None else np.zeros(len(y), dtype=bool)
    shift = np.where(below, dx if dx_floor is None else dx_floor, dx)
    xs = x * 10.0 ** shift if logx else x + shift
    yd = np.where(below, floor, y) if floor is not None else y
    ax.plot(xs, yd, ls=ls, color=colour, lw=lw, zorder=z)
    ax.plot(xs[~below], yd[~below], ls="none", marker=marker, ms=ms, color=colour, zorder=z + 0.5)
    ax.plot(xs[below], yd[below], ls="none", marker=marker, ms=ms, mfc="white", mew=1.3, color=colour,
            zorder=z + 0.6)


def _needs_floor(values: Sequence[float], floor: float = None) -> bool:
    """Whether a panel's values come near enough the floor (within 100 times) to draw it."""
    floor = FLOOR_UM if floor is None else floor
    v = np.asarray(list(values), dtype=float)
    return bool(len(v)) and bool(np.nanmin(v) < 100.0 * floor)


def _floor_line(ax, floor: float = None, text: bool = True) -> None:
    floor = FLOOR_UM if floor is None else floor
    ax.axhline(floor, color=FLOOR_COLOUR, ls=(0, (5, 3)), lw=1.1, zorder=1.5)
    if text:  # under the line, where no curve is drawn
        ax.text(0.99, floor / 1.5, f"round-off floor {_sci(floor)} um", transform=ax.get_yaxis_transform(),
                ha="right", va="top", fontsize=7, color=FLOOR_COLOUR, zorder=1.5)


def _floor_handles(floor: float = None) -> List[Line2D]:
    floor = FLOOR_UM if floor is None else floor
    return [Line2D([], [], color=FLOOR_COLOUR, ls=(0, (5, 3)), lw=1.1, label=f"round-off floor ({_sci(floor)} um)"),
            Line2D([], [], color=FLOOR_COLOUR, ls="none", marker="o", mfc="white", mew=1.3,
                   label=f"hollow: below {_sci(floor)} um, drawn at the floor")]


def _style_handles(names: Sequence[str], styles: Dict[str, Tuple[str, object]], colour: str = "0.15"):
    return [Line2D([], [], color=colour, marker=styles[n][0], ls=styles[n][1], lw=1.3, label=n) for n in names]


def _preset_handles(presets: Sequence[str]) -> List[Line2D]:
    return [Line2D([], [], color=_preset_colour(p, presets), lw=_emphasis(p)[0] + 1.0, label=_preset_label(p))
            for p in presets]


def _integer_ticks(ax, values: Sequence[float]) -> None:
    values = sorted(set(float(v) for v in values))
    if len(values) <= 10:
        ax.set_xticks(values)
        ax.set_xticklabels([f"{v:g}" for v in values])
    else:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True, steps=[1, 2, 5, 10]))
    ax.set_xlim(values[0] - 0.6, values[-1] + 0.6)


def _log_ticks_plain(ax, axis: str = "y") -> None:
    """Log axis ticks at 1, 2, 5 x 10^k with plain labels (for axes spanning a decade or two)."""
    a = ax.yaxis if axis == "y" else ax.xaxis
    a.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    a.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    a.set_minor_formatter(NullFormatter())


def _floor_ylim(ax, floor: float = None) -> None:
    """Room under the floor line for the hollow markers on it and the floor's label."""
    floor = FLOOR_UM if floor is None else floor
    low, high = ax.get_ylim()
    ax.set_ylim(min(low, floor / 8.0), max(high, floor * 20.0))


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


def contour_size(contour) -> float:
    """The larger side of the contour's bounding box (mm)."""
    return float(np.ptp(contour.point(np.linspace(0, contour.period, 400)), axis=0).max())


def magnification(contour, max_error_mm: float, target_fraction: float = 0.06) -> float:
    """A factor of the 1-2-5 sequence that draws max_error_mm as about target_fraction of the
    contour's size (the nearest such factor, so the drawn error lies within x[0.63, 1.6] of it)."""
    factor = target_fraction * contour_size(contour) / max(float(max_error_mm), 1e-12)
    return nice_125(max(factor, 1e-12))


def error_magnification(contour, dist_mm: np.ndarray) -> float:
    """The drawing factor for errors ``dist_mm`` about ``contour``: from the 95th percentile,
    so one spike at a cusp does not flatten the rest of a smooth path; from the largest error
    on a toolpath, whose corners (a blend's rounding, the stage's lag) are the errors that
    matter and would otherwise be drawn as spikes across the drawing."""
    from .contours import Toolpath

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


def plot_paths(path_png: str, contour, logs: Dict[str, np.ndarray], title: str) -> None:
    """Contour and actual paths, one panel per run, the error magnified about the nearest contour
    points by a 1-2-5 factor chosen for that panel, with a scale bar of a round length in um."""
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
    fig, axes = _figure(nrows, ncols, figsize=(panel_w * ncols + 0.4, panel_h * nrows + 0.7), squeeze=False)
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
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    _save(fig, path_png, title)


# ------------------------------------------------------------------------------ against time
def plot_error_time(path_png: str, logs: Dict[str, np.ndarray], title: str, column: int = K.LOG_ESTAR,
                    ylabel: str = "contour error eps* (um)") -> None:
    fig, ax = _figure(figsize=(8, 3.5))
    for i, (label, log) in enumerate(logs.items()):
        ok = np.isfinite(log[:, K.LOG_T])
        ax.plot(log[ok, K.LOG_T], 1e3 * log[ok, column], lw=0.8, label=label, zorder=3 + len(logs) - i)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(fontsize=8, loc="upper right")
    _save(fig, path_png)


def plot_estimation_error_time(path_png: str, contour, log: np.ndarray, title: str,
                               labels: Sequence[str] = ("Newton CEE", "static CEE (monitor)")) -> None:
    """Fig. 16: delta = |CEE - eps*| of the controller's CEE and of the monitor CEE against time,
    one panel each on the same axes (so neither hides the other). Values under the round-off
    floor are drawn in a shaded strip under the labelled floor line."""
    ok = np.isfinite(log[:, K.LOG_T])
    t = log[ok, K.LOG_T]
    estar = log[ok, K.LOG_ESTAR]
    fig, axes = _figure(2, 1, figsize=(8.5, 5.6), sharex=True, sharey=True)
    lane = FLOOR_UM * 10.0 ** -0.4
    bottom = FLOOR_UM * 10.0 ** -0.85
    high = FLOOR_UM * 100.0
    for ax, col, label, colour in zip(axes, (K.LOG_EPS, K.LOG_EPS_MON), labels, ("tab:blue", "tab:orange")):
        delta = 1e3 * np.abs(log[ok, col] - estar)
        share = 100.0 * float(np.mean(delta < FLOOR_UM)) if len(delta) else 0.0
        ax.semilogy(t, np.where(delta < FLOOR_UM, lane, delta), color=colour, lw=0.9, zorder=3)
        if len(delta) and np.isfinite(delta).any():
            high = max(high, float(np.nanmax(delta)))
        ax.axhspan(bottom, FLOOR_UM, color="0.93", zorder=0)
        ax.axhline(FLOOR_UM, color=FLOOR_COLOUR, ls=(0, (5, 3)), lw=1.1, zorder=1.5)
        ax.set_title(f"{label}: under the round-off floor in {_percent(share)} of samples", fontsize=10)
        ax.set_ylabel("delta (um)")
        ax.grid(alpha=0.3, which="major")
    axes[0].set_ylim(bottom, high * 3.0)
    # no tick labels inside the strip: its height is not a value
    for ax in axes:
        ax.yaxis.set_major_formatter(FuncFormatter(
            lambda v, _: "" if v < FLOOR_UM * 0.99 else f"$10^{{{int(round(math.log10(v)))}}}$"))
        ax.yaxis.set_minor_formatter(NullFormatter())
    axes[-1].set_xlabel("t (s)")
    handles = [_floor_handles()[0], Patch(color="0.93", label="under the floor (round-off), drawn in the strip")]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    _save(fig, path_png, f"{title}\nestimation error delta = |CEE - eps*|")


# ------------------------------------------------------------------------------ tables as figures
def plot_fig11(path_png: str, rows: List[Dict]) -> None:
    """Fig. 11: delta_max and delta_ave of the Newton CEE against N, one colour per preset."""
    presets = _presets(rows)
    fig, axes = _figure(1, 2, figsize=(10, 4.2), sharey=True)
    ns = [r["iterations"] for r in rows]
    dxs = _offsets(len(presets), ns)
    for ax, key, name in zip(axes, ("delta_max_um", "delta_ave_um"), ("delta_max", "delta_ave")):
        for p, dx in zip(presets, dxs):
            sel = sorted((r for r in rows if r["preset"] == p), key=lambda r: r["iterations"])
            lw, z, ms = _emphasis(p)
            _series(ax, [r["iterations"] for r in sel], [r[key] for r in sel], _preset_colour(p, presets),
                    "o", "-", floor=FLOOR_UM, dx_floor=dx, lw=lw, z=z, ms=ms)
        ax.set_yscale("log")
        _floor_line(ax)
        _integer_ticks(ax, ns)
        ax.set_xlabel("Newton iterations N")
        ax.set_title(name)
        ax.grid(alpha=0.3, which="major")
    axes[0].set_ylabel("estimation error (um)")
    _floor_ylim(axes[0])
    handles = _preset_handles(presets) + _floor_handles()
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False,
               title="points at the floor offset sideways per preset so that none hides another", title_fontsize=7)
    _save(fig, path_png, "Fig. 11: Newton CEE precision against the number of iterations N\n"
                         "circle r = 10 mm at 10 pi mm/s, plain ISMC (gamma = 0)")


def plot_fig12(path_png: str, rows: List[Dict]) -> None:
    """Fig. 12: static and Newton CEE delta against K on R_pi, colour per preset, style per CEE."""
    presets = _presets(rows)
    static = next((r.get("static_cee") for r in rows if r.get("static_cee")), None)
    methods = {"static": f"static CEE ({static})" if static else "static CEE", "newton": "Newton CEE"}
    styles = {methods["static"]: ("o", "-"), methods["newton"]: ("s", "--")}
    fig, axes = _figure(1, 2, figsize=(11, 4.4))
    series = [(p, m) for p in presets for m in methods]
    # at the floor: the Newton points one slot per preset about K, a static one halfway to the next slot
    slots = dict(zip(presets, _offsets(len(presets), [r["K"] for r in rows], fraction=0.035)))
    step = float(np.diff(sorted(slots.values()))[0]) if len(slots) > 1 else 0.25
    dxs = {(p, m): slots[p] + (0.5 * step if m == "static" else 0.0) for p, m in series}
    for ax, key in zip(axes, ("delta_max_um", "delta_ave_um")):
        for p, m in series:
            sel = sorted((r for r in rows if r["preset"] == p), key=lambda r: r["K"])
            lw, z, ms = _emphasis(p)
            marker, ls = styles[methods[m]]
            # measured values: static a little left of K, Newton a little right, so where both CEEs
            # give the same delta both markers show
            newton = m == "newton"
            _series(ax, [r["K"] for r in sel], [r[m][key] for r in sel], _preset_colour(p, presets), marker, ls,
                    floor=FLOOR_UM, dx=(0.4 if newton else -0.4) * step, dx_floor=dxs[(p, m)], lw=lw,
                    z=z + (0.2 if newton else 0.0), ms=ms)
        ax.set_yscale("log")
        _floor_line(ax)
        _floor_ylim(ax)
        _integer_ticks(ax, [r["K"] for r in rows])
        ax.set_xlabel("K (feedrate 5 K pi mm/s, radius 5 K mm)")
        ax.set_ylabel(key.replace("_um", " (um)"))
        ax.set_title(key.replace("_um", ""))
        ax.grid(alpha=0.3, which="major")
    handles = _preset_handles(presets) + _style_handles(list(styles), styles) + _floor_handles()
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles) if len(handles) <= 7 else 4,
               fontsize=8, frameon=False,
               title="points offset sideways per curve (at the floor per preset) so that none hides another",
               title_fontsize=7)
    _save(fig, path_png, "Fig. 12: static against Newton CEE on R_pi (MF-ISMC, gamma = 20): "
                         "estimation error delta")


def plot_fig13(path_png: str, rows: List[Dict]) -> None:
    """Fig. 13: eps*_max and eps*_ave against K, colour per preset, style per controller (log axis,
    so the small errors of the ideal plant stay readable beside the lab's)."""
    presets = _presets(rows)
    ctrls = {"mf": "MF-ISMC", "vg": "VG-CCC", "ismc": "plain ISMC"}
    styles = {lab: _STYLES[i] for i, lab in enumerate(ctrls.values())}
    sets = [s for s in ("R_pi", "R_2pi") if any(r["set"] == s for r in rows)]
    fig, axes = _figure(len(sets), 2, figsize=(11, 3.6 * len(sets) + 0.8), squeeze=False)
    for i, set_name in enumerate(sets):
        for j, key in enumerate(("contour_error_max_um", "contour_error_ave_um")):
            ax = axes[i, j]
            for p in presets:
                sel = sorted((r for r in rows if r["set"] == set_name and r["preset"] == p), key=lambda r: r["K"])
                lw, z, ms = _emphasis(p)
                for ctrl, lab in ctrls.items():
                    marker, ls = styles[lab]
                    _series(ax, [r["K"] for r in sel], [r[ctrl][key] for r in sel], _preset_colour(p, presets),
                            marker, ls, lw=lw, z=z, ms=ms)
            ax.set_yscale("log")
            _log_ticks_plain(ax)
            _integer_ticks(ax, [r["K"] for r in rows if r["set"] == set_name])
            ax.set_xlabel("K" + (" (feedrate 5 K pi mm/s)" if set_name == "R_pi" else " (feedrate 10 K pi mm/s)"))
            ax.set_ylabel(key.replace("contour_error_", "eps*_").replace("_um", " (um)"))
            ax.set_title(f"{set_name}: " + key.replace("contour_error_", "eps*_").replace("_um", ""))
            ax.grid(alpha=0.3, which="both")
    handles = _preset_handles(presets) + _style_handles(list(styles), styles)
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    _save(fig, path_png, "Fig. 13: contour error of MF-ISMC against VG-CCC and plain ISMC")


def plot_cee_sweep(path_png: str, rows: List[Dict]) -> None:
    """Estimator sweep: delta_max and delta_ave of every CEE against the lag, for the smallest and
    the largest circle and the astroid. One style per CEE (and one colour per preset, if the rows
    carry presets)."""
    contours_ = list(dict.fromkeys(r["contour"] for r in rows))
    circles = [c for c in contours_ if c.startswith("circle")]
    others = [c for c in contours_ if not c.startswith("circle")]
    picks = list(dict.fromkeys(([circles[0], circles[-1]] if circles else []) + others)) or contours_[:1]
    cees = list(dict.fromkeys(r["cee"] for r in rows))
    presets = _presets(rows)
    styles = {c: _STYLES[i % len(_STYLES)] for i, c in enumerate(cees)}
    cee_colours = {c: f"C{i}" for i, c in enumerate(cees)}
    series = [(p, c) for p in (presets or [None]) for c in cees]
    dxs = dict(zip(series, _offsets(len(series), [r["lag_mm"] for r in rows], logx=True, fraction=0.025)))
    fig, axes = _figure(2, len(picks), figsize=(4.3 * len(picks) + 0.6, 7.4), squeeze=False, sharex=True)
    for j, pick in enumerate(picks):
        for i, key in enumerate(("delta_max_um", "delta_ave_um")):
            ax = axes[i, j]
            for p, cee in series:
                sel = sorted((r for r in rows if r["contour"] == pick and r["cee"] == cee
                              and (p is None or r.get("preset") == p)), key=lambda r: r["lag_mm"])
                if not sel:
                    continue
                colour = cee_colours[cee] if p is None else _preset_colour(p, presets)
                lw, z, ms = (1.3, 3.0, 5.0) if p is None else _emphasis(p)
                marker, ls = styles[cee]
                _series(ax, [r["lag_mm"] for r in sel], [r[key] for r in sel], colour, marker, ls,
                        floor=FLOOR_UM, dx=dxs[(p, cee)], logx=True, lw=lw, z=z, ms=ms)
            ax.set_xscale("log")
            ax.set_yscale("log")
            if _needs_floor([r[key] for r in rows if r["contour"] == pick]):
                _floor_line(ax)
                _floor_ylim(ax)
            lags = sorted({r["lag_mm"] for r in rows})
            ax.set_xticks(lags)
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_ylabel(key.replace("_um", " (um)"))
            if i == 1:
                ax.set_xlabel("lag behind the reference point (mm)")
            ax.set_title(f"{pick}: {key.replace('_um', '')}", fontsize=10)
            ax.grid(alpha=0.3, which="major")
    if presets:
        handles = _preset_handles(presets) + _style_handles(cees, styles)
    else:
        handles = [Line2D([], [], color=cee_colours[c], marker=styles[c][0], ls=styles[c][1], lw=1.3, label=c)
                   for c in cees]
    handles += _floor_handles()
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 7), fontsize=8, frameon=False,
               title="points offset sideways per estimator so that none hides another", title_fontsize=7)
    _save(fig, path_png, "Estimator sweep (no controller): positions lagging the reference point, "
                         "up to 0.2 mm off the contour")
