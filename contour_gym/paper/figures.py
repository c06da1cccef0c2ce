"""The reproduction's figures (Fig. 11-13, 16 and the estimator sweep) as PNG files, in the style of
contour_gym.viz.style (errors in um)."""
import math
from typing import Dict, List, Sequence

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, NullFormatter

from ..contours import Contour
from ..kernels import layout as K
from ..viz.style import (FLOOR_COLOUR, FLOOR_UM, STYLES, floor_handles, floor_line, floor_ylim,
    integer_ticks, log_ticks_plain, needs_floor, new_figure, percent_text, plot_series, preset_colour,
    preset_emphasis, preset_handles, presets_in, save_png, side_offsets, style_handles)


def plot_estimation_error_time(path_png: str, contour: Contour, log: np.ndarray, title: str,
                               labels: Sequence[str] = ("Newton CEE", "static CEE (monitor)")) -> None:
    """Fig. 16: delta = |CEE - eps*| of the controller's CEE and of the monitor CEE against time,
    one panel each on the same axes (so neither hides the other). Values under the round-off
    floor are drawn in a shaded strip under the labelled floor line."""
    ok = np.isfinite(log[:, K.LOG_T])
    t = log[ok, K.LOG_T]
    estar = log[ok, K.LOG_ESTAR]
    fig, axes = new_figure(2, 1, figsize=(8.5, 5.6), sharex=True, sharey=True)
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
        ax.set_title(f"{label}: under the round-off floor in {percent_text(share)} of samples", fontsize=10)
        ax.set_ylabel("delta (um)")
        ax.grid(alpha=0.3, which="major")
    axes[0].set_ylim(bottom, high * 3.0)
    # no tick labels inside the strip: its height is not a value
    for ax in axes:
        ax.yaxis.set_major_formatter(FuncFormatter(
            lambda v, _: "" if v < FLOOR_UM * 0.99 else f"$10^{{{int(round(math.log10(v)))}}}$"))
        ax.yaxis.set_minor_formatter(NullFormatter())
    axes[-1].set_xlabel("t (s)")
    handles = [floor_handles()[0], Patch(color="0.93", label="under the floor (round-off), drawn in the strip")]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    save_png(fig, path_png, f"{title}\nestimation error delta = |CEE - eps*|")


# ------------------------------------------------------------------------------ tables as figures
def _reading_label(rows: List[Dict]) -> str:
    """', NAME reading of the CEE' for the rows' reading(s) (cee_reading.py), or ''."""
    names = list(dict.fromkeys(r["reading"] for r in rows if r.get("reading")))
    return f", {' / '.join(names)} reading of the CEE" if names else ""


def plot_fig11(path_png: str, rows: List[Dict]) -> None:
    """Fig. 11: delta_max and delta_ave of the Newton CEE against N, one colour per preset."""
    presets = presets_in(rows)
    fig, axes = new_figure(1, 2, figsize=(10, 4.2), sharey=True)
    ns = [r["iterations"] for r in rows]
    dxs = side_offsets(len(presets), ns)
    for ax, key, name in zip(axes, ("delta_max_um", "delta_ave_um"), ("delta_max", "delta_ave")):
        for p, dx in zip(presets, dxs):
            sel = sorted((r for r in rows if r["preset"] == p), key=lambda r: r["iterations"])
            lw, z, ms = preset_emphasis(p)
            plot_series(ax, [r["iterations"] for r in sel], [r[key] for r in sel], preset_colour(p, presets),
                    "o", "-", floor=FLOOR_UM, dx_floor=dx, lw=lw, z=z, ms=ms)
        ax.set_yscale("log")
        floor_line(ax)
        integer_ticks(ax, ns)
        ax.set_xlabel("Newton iterations N")
        ax.set_title(name)
        ax.grid(alpha=0.3, which="major")
    axes[0].set_ylabel("estimation error (um)")
    floor_ylim(axes[0])
    handles = preset_handles(presets) + floor_handles()
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False,
               title="points at the floor offset sideways per preset so that none hides another", title_fontsize=7)
    save_png(fig, path_png, "Fig. 11: Newton CEE precision against the number of iterations N\n"
                         "circle r = 10 mm at 10 pi mm/s, plain ISMC (gamma = 0)" + _reading_label(rows))


def plot_fig12(path_png: str, rows: List[Dict]) -> None:
    """Fig. 12: static and Newton CEE delta against K on R_pi, colour per preset, style per CEE."""
    presets = presets_in(rows)
    static = next((r.get("static_cee") for r in rows if r.get("static_cee")), None)
    methods = {"static": f"static CEE ({static})" if static else "static CEE", "newton": "Newton CEE"}
    styles = {methods["static"]: ("o", "-"), methods["newton"]: ("s", "--")}
    fig, axes = new_figure(1, 2, figsize=(11, 4.4))
    series = [(p, m) for p in presets for m in methods]
    # at the floor: the Newton points one slot per preset about K, a static one halfway to the next slot
    slots = dict(zip(presets, side_offsets(len(presets), [r["K"] for r in rows], fraction=0.035)))
    step = float(np.diff(sorted(slots.values()))[0]) if len(slots) > 1 else 0.25
    dxs = {(p, m): slots[p] + (0.5 * step if m == "static" else 0.0) for p, m in series}
    for ax, key in zip(axes, ("delta_max_um", "delta_ave_um")):
        for p, m in series:
            sel = sorted((r for r in rows if r["preset"] == p), key=lambda r: r["K"])
            lw, z, ms = preset_emphasis(p)
            marker, ls = styles[methods[m]]
            # measured values: static a little left of K, Newton a little right, so where both CEEs
            # give the same delta both markers show
            newton = m == "newton"
            plot_series(ax, [r["K"] for r in sel], [r[m][key] for r in sel], preset_colour(p, presets), marker, ls,
                    floor=FLOOR_UM, dx=(0.4 if newton else -0.4) * step, dx_floor=dxs[(p, m)], lw=lw,
                    z=z + (0.2 if newton else 0.0), ms=ms)
        ax.set_yscale("log")
        floor_line(ax)
        floor_ylim(ax)
        integer_ticks(ax, [r["K"] for r in rows])
        ax.set_xlabel("K (feedrate 5 K pi mm/s, radius 5 K mm)")
        ax.set_ylabel(key.replace("_um", " (um)"))
        ax.set_title(key.replace("_um", ""))
        ax.grid(alpha=0.3, which="major")
    handles = preset_handles(presets) + style_handles(list(styles), styles) + floor_handles()
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles) if len(handles) <= 7 else 4,
               fontsize=8, frameon=False,
               title="points offset sideways per curve (at the floor per preset) so that none hides another",
               title_fontsize=7)
    save_png(fig, path_png, "Fig. 12: static against Newton CEE on R_pi (MF-ISMC, gamma = 20): "
                         "estimation error delta" + _reading_label(rows))


def plot_fig13(path_png: str, rows: List[Dict]) -> None:
    """Fig. 13: eps*_max and eps*_ave against K, colour per preset, style per controller (log axis,
    so the small errors of the ideal plant stay readable beside the lab's)."""
    presets = presets_in(rows)
    ctrls = {"mf": "MF-ISMC", "vg": "VG-CCC", "ismc": "plain ISMC"}
    styles = {lab: STYLES[i] for i, lab in enumerate(ctrls.values())}
    sets = [s for s in ("R_pi", "R_2pi") if any(r["set"] == s for r in rows)]
    fig, axes = new_figure(len(sets), 2, figsize=(11, 3.6 * len(sets) + 0.8), squeeze=False)
    for i, set_name in enumerate(sets):
        for j, key in enumerate(("contour_error_max_um", "contour_error_ave_um")):
            ax = axes[i, j]
            for p in presets:
                sel = sorted((r for r in rows if r["set"] == set_name and r["preset"] == p), key=lambda r: r["K"])
                lw, z, ms = preset_emphasis(p)
                for ctrl, lab in ctrls.items():
                    marker, ls = styles[lab]
                    plot_series(ax, [r["K"] for r in sel], [r[ctrl][key] for r in sel], preset_colour(p, presets),
                            marker, ls, lw=lw, z=z, ms=ms)
            ax.set_yscale("log")
            log_ticks_plain(ax)
            integer_ticks(ax, [r["K"] for r in rows if r["set"] == set_name])
            ax.set_xlabel("K" + (" (feedrate 5 K pi mm/s)" if set_name == "R_pi" else " (feedrate 10 K pi mm/s)"))
            ax.set_ylabel(key.replace("contour_error_", "eps*_").replace("_um", " (um)"))
            ax.set_title(f"{set_name}: " + key.replace("contour_error_", "eps*_").replace("_um", ""))
            ax.grid(alpha=0.3, which="both")
    handles = preset_handles(presets) + style_handles(list(styles), styles)
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    save_png(fig, path_png, "Fig. 13: contour error of MF-ISMC against VG-CCC and plain ISMC")


def plot_cee_sweep(path_png: str, rows: List[Dict]) -> None:
    """Estimator sweep: delta_max and delta_ave of every CEE against the lag, for the smallest and
    the largest circle and the astroid. One style per CEE (and one colour per preset, if the rows
    carry presets)."""
    contours_ = list(dict.fromkeys(r["contour"] for r in rows))
    circles = [c for c in contours_ if c.startswith("circle")]
    others = [c for c in contours_ if not c.startswith("circle")]
    picks = list(dict.fromkeys(([circles[0], circles[-1]] if circles else []) + others)) or contours_[:1]
    cees = list(dict.fromkeys(r["cee"] for r in rows))
    presets = presets_in(rows)
    styles = {c: STYLES[i % len(STYLES)] for i, c in enumerate(cees)}
    cee_colours = {c: f"C{i}" for i, c in enumerate(cees)}
    series = [(p, c) for p in (presets or [None]) for c in cees]
    dxs = dict(zip(series, side_offsets(len(series), [r["lag_mm"] for r in rows], logx=True, fraction=0.025)))
    fig, axes = new_figure(2, len(picks), figsize=(4.3 * len(picks) + 0.6, 7.4), squeeze=False, sharex=True)
    for j, pick in enumerate(picks):
        for i, key in enumerate(("delta_max_um", "delta_ave_um")):
            ax = axes[i, j]
            for p, cee in series:
                sel = sorted((r for r in rows if r["contour"] == pick and r["cee"] == cee
                              and (p is None or r.get("preset") == p)), key=lambda r: r["lag_mm"])
                if not sel:
                    continue
                colour = cee_colours[cee] if p is None else preset_colour(p, presets)
                lw, z, ms = (1.3, 3.0, 5.0) if p is None else preset_emphasis(p)
                marker, ls = styles[cee]
                plot_series(ax, [r["lag_mm"] for r in sel], [r[key] for r in sel], colour, marker, ls,
                        floor=FLOOR_UM, dx=dxs[(p, cee)], logx=True, lw=lw, z=z, ms=ms)
            ax.set_xscale("log")
            ax.set_yscale("log")
            if needs_floor([r[key] for r in rows if r["contour"] == pick]):
                floor_line(ax)
                floor_ylim(ax)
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
        handles = preset_handles(presets) + style_handles(cees, styles)
    else:
        handles = [Line2D([], [], color=cee_colours[c], marker=styles[c][0], ls=styles[c][1], lw=1.3, label=c)
                   for c in cees]
    handles += floor_handles()
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 7), fontsize=8, frameon=False,
               title="points offset sideways per estimator so that none hides another", title_fontsize=7)
    save_png(fig, path_png, "Estimator sweep (no controller): positions lagging the reference point, "
                         "up to 0.2 mm off the contour")


def plot_command_spectrum(path_png: str, logs: Dict[str, np.ndarray], title: str, ramp_time: float) -> None:
    """The command's amplitude spectrum (V, a sine's peak) of each run over its constant-feed part
    (after the start ramp), both axes, with the oscillation metric's band and its 0.15 V line:
    a limit cycle shows as a line standing out of the band, contouring stays below 10 Hz."""
    from ..sim.spectrum import BAND_HZ, amplitude_spectrum, command_line

    fig, axes = new_figure(1, 2, figsize=(11, 3.8), squeeze=False)
    for j, (col, axis_name) in enumerate(((K.LOG_U1, "x"), (K.LOG_U2, "y"))):
        ax = axes[0, j]
        ax.axvspan(BAND_HZ[0], BAND_HZ[1], color="0.93", zorder=0)
        ax.axhline(0.15, color="k", ls=":", lw=1)
        for i, (label, log) in enumerate(logs.items()):
            keep = np.isfinite(log[:, K.LOG_T]) & (log[:, K.LOG_T] >= ramp_time)
            step = float(np.median(np.diff(log[keep, K.LOG_T])))
            if not math.isclose(step, K.TAU_S, rel_tol=1e-6):
                raise ValueError(f"the log of {label!r} has a row every {step!r} s: a spectrum to 2 kHz needs "
                                 f"every sample ({K.TAU_S} s, log_every = 1)")
            u = log[keep, col]
            freqs, amp = amplitude_spectrum(u, K.TAU_S)
            line_v, line_hz = command_line(u, K.TAU_S)
            sel = (freqs >= 1.0) & (freqs <= 4000.0)
            ax.plot(freqs[sel], np.maximum(amp[sel], 1e-6), lw=0.8, color=f"C{i}",
                    label=f"{label}: {line_v:.3f} V at {line_hz:.0f} Hz")
        ax.set(xscale="log", yscale="log", xlabel="frequency (Hz)", ylabel=f"u_{axis_name} amplitude (V)",
               title=f"axis {axis_name}; shaded: the oscillation band, dotted: 0.15 V", ylim=(1e-5, 10.0))
        ax.legend(fontsize=7, title="largest line in the band", title_fontsize=7)
    save_png(fig, path_png, title)
