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
from typing import Any, Dict, List, Sequence, Tuple, Union

import matplotlib.pyplot as plt  # matplotlib picks a headless backend itself where there is no display
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

from ..sim.metrics import DELTA_FLOOR_UM

#: an estimation error below this (um) is float64 round-off (its one definition is in sim.metrics)
FLOOR_UM = DELTA_FLOOR_UM

DPI = 110
FLOOR_COLOUR = "0.35"
PRESET_ORDER = ("bench", "lab", "ideal")
PRESET_COLOURS = {"bench": "tab:red", "lab": "tab:blue", "ideal": "tab:green"}
PRESET_LABELS = {"bench": "bench (calibrated)"}
SPARE_COLOURS = ("tab:purple", "tab:brown", "tab:olive", "tab:cyan", "tab:pink", "tab:orange")
#: marker, line style per method, in order of use
STYLES = (("o", "-"), ("s", "--"), ("^", ":"), ("D", "-."), ("v", (0, (5, 1.5, 1, 1.5, 1, 1.5))),
           ("P", (0, (1, 1))))


# ------------------------------------------------------------------------------ helpers
def save_png(fig: Figure, path_png: str, title: str = None) -> None:
    """Title, layout (the figure's constrained layout, which leaves room for the title), PNG, close."""
    if fig.get_layout_engine() is None:
        fig.set_layout_engine("constrained")
    if title:
        fig.suptitle(title)
        fig.get_layout_engine().set(h_pad=0.08)  # a little air between the title and the panels' titles
    fig.savefig(path_png, dpi=DPI)
    plt.close(fig)


def new_figure(*args: Any, **kwargs: Any) -> Tuple[Figure, Any]:
    return plt.subplots(*args, layout="constrained", **kwargs)


def presets_in(rows: List[Dict]) -> List[str]:
    """The presets of rows, bench first, then lab, ideal, then any other in order of appearance."""
    seen = list(dict.fromkeys(r["preset"] for r in rows if "preset" in r))
    known = [p for p in PRESET_ORDER if p in seen]
    return known + [p for p in seen if p not in known]


def preset_colour(preset: str, presets: Sequence[str]) -> str:
    if preset in PRESET_COLOURS:
        return PRESET_COLOURS[preset]
    others = [p for p in presets if p not in PRESET_COLOURS]
    return SPARE_COLOURS[others.index(preset) % len(SPARE_COLOURS)]


def preset_label(preset: str) -> str:
    return PRESET_LABELS.get(preset, preset)


def preset_emphasis(preset: str) -> Tuple[float, float, float]:
    """Line width, z-order and marker size: the bench runs (shown beside the paper) boldest, drawn
    under the others, so a thinner curve on the same values shows inside the bench's."""
    return (2.6, 3.0, 7.5) if preset == "bench" else (1.3, 3.5, 5.0)


def side_offsets(n: int, xs: Sequence[float], logx: bool = False, fraction: float = 0.025) -> np.ndarray:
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


def percent_text(share: float) -> str:
    """A share in % that does not round a few samples away: 0 %, < 1 %, 37 %, > 99 %, 100 %."""
    if 0.0 < share < 1.0:
        return "< 1 %"
    if 99.0 < share < 100.0:
        return "> 99 %"
    return f"{share:.0f} %"


def sci_text(value: float) -> str:
    """1e-09 -> '1e-9'."""
    mant, exp = f"{value:.0e}".split("e")
    return f"{mant}e{int(exp)}"


def plot_series(ax: Axes, x: Sequence[float], y: Sequence[float], colour: str, marker: str, ls: Union[str, tuple],
                floor: float = None, dx: float = 0.0, dx_floor: float = None, logx: bool = False, lw: float = 1.3,
                z: float = 3.0, ms: float = 5.5) -> None:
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


def needs_floor(values: Sequence[float], floor: float = None) -> bool:
    """Whether a panel's values come near enough the floor (within 100 times) to draw it."""
    floor = FLOOR_UM if floor is None else floor
    v = np.asarray(list(values), dtype=float)
    return bool(len(v)) and bool(np.nanmin(v) < 100.0 * floor)


def floor_line(ax: Axes, floor: float = None, text: bool = True) -> None:
    floor = FLOOR_UM if floor is None else floor
    ax.axhline(floor, color=FLOOR_COLOUR, ls=(0, (5, 3)), lw=1.1, zorder=1.5)
    if text:  # under the line, where no curve is drawn
        ax.text(0.99, floor / 1.5, f"round-off floor {sci_text(floor)} um", transform=ax.get_yaxis_transform(),
                ha="right", va="top", fontsize=7, color=FLOOR_COLOUR, zorder=1.5)


def floor_handles(floor: float = None) -> List[Line2D]:
    floor = FLOOR_UM if floor is None else floor
    return [Line2D([], [], color=FLOOR_COLOUR, ls=(0, (5, 3)), lw=1.1, label=f"round-off floor ({sci_text(floor)} um)"),
            Line2D([], [], color=FLOOR_COLOUR, ls="none", marker="o", mfc="white", mew=1.3,
                   label=f"hollow: below {sci_text(floor)} um, drawn at the floor")]


def style_handles(names: Sequence[str], styles: Dict[str, Tuple[str, object]],
                  colour: str = "0.15") -> List[Line2D]:
    return [Line2D([], [], color=colour, marker=styles[n][0], ls=styles[n][1], lw=1.3, label=n) for n in names]


def preset_handles(presets: Sequence[str]) -> List[Line2D]:
    return [Line2D([], [], color=preset_colour(p, presets), lw=preset_emphasis(p)[0] + 1.0, label=preset_label(p))
            for p in presets]


def integer_ticks(ax: Axes, values: Sequence[float]) -> None:
    values = sorted(set(float(v) for v in values))
    if len(values) <= 10:
        ax.set_xticks(values)
        ax.set_xticklabels([f"{v:g}" for v in values])
    else:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True, steps=[1, 2, 5, 10]))
    ax.set_xlim(values[0] - 0.6, values[-1] + 0.6)


def log_ticks_plain(ax: Axes, axis: str = "y") -> None:
    """Log axis ticks at 1, 2, 5 x 10^k with plain labels (for axes spanning a decade or two)."""
    a = ax.yaxis if axis == "y" else ax.xaxis
    a.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    a.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    a.set_minor_formatter(NullFormatter())


def floor_ylim(ax: Axes, floor: float = None) -> None:
    """Room under the floor line for the hollow markers on it and the floor's label."""
    floor = FLOOR_UM if floor is None else floor
    low, high = ax.get_ylim()
    ax.set_ylim(min(low, floor / 8.0), max(high, floor * 20.0))
