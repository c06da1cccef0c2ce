"""The paper's contour-error metrics and the effort metrics, from the kernel's accumulators.

All in mm and V, over the samples after the feed's start ramp (the ramp is excluded
so every run is judged at its steady feedrate):

    contour_error_max / _ave     eps*_max, eps*_ave (37)-(38): eps* is the exact shortest
                                 distance from the measured (encoder) position to the contour
    contour_error_true_max/_ave  the same from the true table position (no quantization, no
                                 noise; with a structural mode, the table, not the motor)
    estimation_error_max / _ave  delta_max, delta_ave (34)-(35): delta = | |eps| - |eps*| |
                                 for the controller's CEE
    monitor_estimation_error_*   the same for the monitor CEE (when one is set)
    tracking_rms                 RMS over both axes of the axis error r_i - p_i (mm);
                                 tracking_rms_x, tracking_rms_y per axis
    tracking_rms_true            the same at the true table position
    effort                       mean |u| over samples and both axes (V)
    chatter                      mean |u[m] - u[m-1]| over samples and both axes (V per sample)
    saturation_fraction          share of samples (both axes) with the command at the rail +-u_max
    u_peak                       largest |u| (V)
    diverged                     1.0 if the stage was stopped (error limit or non-finite)

A run that ends with a stop (FeedConfig.stop_time > 0) also has, on the true (table)
position from the deceleration's start on:

    stop_overshoot               the largest distance past the end point along the path's
                                 direction there (mm; 0 if the stage never passes it)
    settle_time                  from the reference's rest to the stage's staying within 2
                                 encoder counts of the end point (s); a stage outside at the
                                 run's end has not settled: then the time left after rest
    settled                      1.0 if the stage was within the band at the run's end
From a log of every sample (trace_metrics.py, added where a caller keeps one):

    path_deviation_max / _mean   the two-sided (Hausdorff) distance between the traced (true)
                                 and the programmed path (mm): a corner or a cusp cut short counts
    oscillation_v, oscillation_hz  the largest command line between 50 Hz and 2 kHz over the
                                 constant-feed part (V peak, Hz)

and, for a gain setting on a plant, not a run (margins.py): gain_margin_db, phase_margin_deg,
crossover_hz of the worst linearised axis loop.

Report names (report_metrics): errors in um with the suffix _um, commands in V (_v); a figure
that does not exist for a run (oscillation over a window too short for a spectrum, a gain
margin without a phase crossover) is None. The
chatter's key is ``chatter_v_per_sample``: it is a mean change per sample, V per sample;
outputs written before it was named so call it ``chatter_v`` (the same number), and
``upgrade_report_keys`` reads those.
"""
import math
from typing import Dict, Iterable, Optional

import numpy as np

from ..contours import Contour
from ..kernels import layout as K

#: a delta below this (um) is float64 round-off: about 100 times the spacing of doubles near
#: 40 mm (9e-15 mm); ratios of deltas take at least this on both sides
DELTA_FLOOR_UM = 1e-9


def metrics_from_accumulators(acc: np.ndarray, state: np.ndarray) -> Dict[str, float]:
    n = max(acc[K.A_COUNT], 1.0)
    return {
        "contour_error_max": float(acc[K.A_ESTAR_MAX]),
        "contour_error_ave": float(acc[K.A_ESTAR_SUM] / n),
        "estimation_error_max": float(acc[K.A_DELTA_MAX]),
        "estimation_error_ave": float(acc[K.A_DELTA_SUM] / n),
        "monitor_estimation_error_max": float(acc[K.A_DMON_MAX]),
        "monitor_estimation_error_ave": float(acc[K.A_DMON_SUM] / n),
        "tracking_rms": float(np.sqrt((acc[K.A_TRK_SQ] + acc[K.A_TRK_SQ + 1]) / (2.0 * n))),
        "tracking_rms_x": float(np.sqrt(acc[K.A_TRK_SQ] / n)),
        "tracking_rms_y": float(np.sqrt(acc[K.A_TRK_SQ + 1] / n)),
        "contour_error_true_max": float(acc[K.A_ESTAR_TRUE_MAX]),
        "contour_error_true_ave": float(acc[K.A_ESTAR_TRUE_SUM] / n),
        "tracking_rms_true": float(np.sqrt(acc[K.A_TRK_TRUE_SQ] / (2.0 * n))),
        "effort": float(acc[K.A_ABSU_SUM] / (2.0 * n)),
        "chatter": float(acc[K.A_TV_U] / (2.0 * n)),
        "saturation_fraction": float(acc[K.A_SAT_COUNT] / (2.0 * n)),
        "u_peak": float(acc[K.A_UPEAK]),
        "samples": float(acc[K.A_COUNT]),
        "diverged": float(state[K.S_STATUS] != K.STATUS_RUNNING),
        **stop_metrics(acc, state),
    }


#: the metrics a run that ends with a stop adds
STOP_METRIC_KEYS = ("stop_overshoot", "settle_time", "settled")


def stop_metrics(acc: np.ndarray, state: np.ndarray) -> Dict[str, float]:
    """The stop's overshoot (mm), settling time (s) and whether it settled, for a run that ends
    with a stop (A_STOP_REST > 0); {} for one that does not."""
    t_rest = float(acc[K.A_STOP_REST])
    if t_rest <= 0.0:
        return {}
    samples_run = float(state[K.S_M])
    settled = state[K.S_STATUS] == K.STATUS_RUNNING and acc[K.A_SETTLE_OUT] < samples_run \
        and samples_run * K.TAU_S > t_rest
    last_out = acc[K.A_SETTLE_OUT] if settled else samples_run  # not settled: the whole time left
    return {"stop_overshoot": float(acc[K.A_OVERSHOOT]),
            "settle_time": float(max(last_out * K.TAU_S - t_rest, 0.0)),
            "settled": float(settled)}
#: report keys renamed since: old name -> new name (the value is the same)
LEGACY_REPORT_KEYS = {"chatter_v": "chatter_v_per_sample"}
#: the margins' report columns (margins.margin_summary)
MARGIN_KEYS = ("gain_margin_db", "phase_margin_deg", "crossover_hz")


def report_metrics(m: Dict[str, float]) -> Dict[str, float]:
    """A run's metrics for reports (reproduce.json, evaluate.json, run.json): errors in um (suffix
    _um), commands in V (_v), at the measured and the true position, with the smoothness of u;
    with the trace metrics (path deviation, oscillation) and the margins when ``m`` has them."""
    um = 1e3
    out = {
        "contour_error_max_um": um * m["contour_error_max"], "contour_error_ave_um": um * m["contour_error_ave"],
        "contour_error_true_max_um": um * m["contour_error_true_max"],
        "contour_error_true_ave_um": um * m["contour_error_true_ave"],
        "delta_max_um": um * m["estimation_error_max"], "delta_ave_um": um * m["estimation_error_ave"],
        "tracking_rms_um": um * m["tracking_rms"], "tracking_rms_true_um": um * m["tracking_rms_true"],
        "effort_v": m["effort"], "chatter_v_per_sample": m["chatter"], "saturation_fraction": m["saturation_fraction"],
        "u_peak_v": m["u_peak"], "diverged": bool(m["diverged"]),
        **({"stop_overshoot_um": um * m["stop_overshoot"], "settle_time_s": m["settle_time"],
            "settled": bool(m["settled"])} if "stop_overshoot" in m else {}),
    }
    # the figures that may not exist (a window too short for a spectrum, a loop with no phase
    # crossover) are None, so the files stay plain JSON
    if "path_deviation_max" in m:
        out["path_deviation_max_um"] = _defined(um * m["path_deviation_max"])
        out["path_deviation_mean_um"] = _defined(um * m["path_deviation_mean"])
    if "oscillation_v" in m:
        out["oscillation_v"] = _defined(m["oscillation_v"])
        out["oscillation_hz"] = _defined(m["oscillation_hz"])
    out.update({k: _defined(m[k]) for k in MARGIN_KEYS if k in m})
    return out


def _defined(x: float) -> Optional[float]:
    return float(x) if math.isfinite(x) else None


def mean_defined(values: Iterable[Optional[float]]) -> Optional[float]:
    """The mean of the values that are defined (not None, finite); None when none is."""
    kept = [float(v) for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(kept)) if kept else None


def upgrade_report_keys(report: Dict[str, float]) -> Dict[str, float]:
    """A report's metrics read back from a file, with any key of an earlier version under its
    present name (LEGACY_REPORT_KEYS); a copy."""
    out = dict(report)
    for old, new in LEGACY_REPORT_KEYS.items():
        if old in out and new not in out:
            out[new] = out.pop(old)
    return out


def trajectory_metrics(contour: Contour, t: np.ndarray, xy: np.ndarray,
                       exclude_before: float = 0.0) -> Dict[str, float]:
    """eps*_max and eps*_ave (mm) of a recorded trajectory (t in s, xy (n, 2) in mm) by exact distance."""
    keep = t >= exclude_before
    if not np.any(keep):
        raise ValueError(f"exclude_before = {exclude_before!r} leaves no sample of the trajectory")
    d = contour.distance(xy[keep])
    return {
        "contour_error_max": float(d.max()),
        "contour_error_ave": float(d.mean()),
        "samples": float(d.size),
    }
