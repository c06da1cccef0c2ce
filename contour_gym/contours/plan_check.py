"""The XY motion a feed plan asks of the stage, sample by sample (mm, s): what a machine would
run, against the limits the plan was given.

The reference at time t is r(theta(t)) with theta = sigma(t) / V (feed.py). Its XY velocity,
acceleration and jerk follow from the first three theta-derivatives of the toolpath's pieces
(exact for lines, arcs and the quintic blends) and sigma's time derivatives, at every sample
of the 10 kHz loop: the peak XY speed (also against the feed in force, the programmed F
times the override), acceleration and jerk, beside the stated limits; with the joins' story
(blends, stops, reversals, the blends' deviation) and the time the plan takes against the
time at the programmed feeds.
"""
from __future__ import annotations

from typing import Dict

import numpy as np

from ..kernels import layout as K
from ..kernels.geometry import PIECE_ARC, PIECE_LINE, TWO_PI
from .feed import DEFAULT_FEEDRATE, FeedProfile, piece_feeds, quintic_third
from .pieces import piece_eval
from .toolpath import Toolpath

CHUNK = 200_000  # samples evaluated at once: memory bounded whatever the run's length


def _derivatives(path: Toolpath, theta: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(k, 7) rows of the 1st, 2nd and 3rd theta-derivatives of r (x, y each; mm/rad^k) at
    non-decreasing theta, and the value of ``values`` (one per packed piece) where it lies."""
    out = np.zeros((theta.size, 7))
    pieces = path.packed_pieces
    lo = np.searchsorted(theta, np.array([p.t0 for p in pieces]), side="left")
    lo[0] = 0
    hi = np.append(lo[1:], theta.size)
    for p, a, b, value in zip(pieces, lo, hi, values):
        if b <= a:
            continue
        th = theta[a:b]
        e = piece_eval(p, th)
        out[a:b, 0:4] = e[:, 2:6]
        if p.kind == PIECE_ARC:
            w = p.coef[4]
            out[a:b, 4:6] = -w * w * e[:, 2:4]  # the third derivative of a circle: -w^2 r'
        elif p.kind != PIECE_LINE:
            out[a:b, 4:6] = quintic_third(p, th)
        out[a:b, 6] = value
    return out


def plan_kinematics(path: Toolpath, profile: FeedProfile, feedrate_override: float = 1.0,
                    feedrate: float = DEFAULT_FEEDRATE, dt: float = K.TAU_S) -> Dict[str, float]:
    """Peaks of the planned XY motion at every sample of ``dt`` s, with the stated limits:
    speed (mm/s; and its largest ratio to the feed in force), acceleration (mm/s^2), jerk
    (mm/s^3); the run's time against the programmed feeds' time (s), the stops and dwells,
    and the blends' largest deviation (mm)."""
    V = profile.speed_per_rad
    n = int(profile.duration / dt) + 2
    feeds = np.array(piece_feeds(path, feedrate, feedrate_override))
    peak = {"v": 0.0, "a": 0.0, "j": 0.0, "ratio": 0.0}
    for c0 in range(0, n, CHUNK):
        st = profile.state(np.minimum(dt * np.arange(c0, min(c0 + CHUNK, n)), profile.duration))
        s1, s2, s3 = st[:, 1], st[:, 2], st[:, 3]
        d = _derivatives(path, np.clip(st[:, 0] / V, 0.0, TWO_PI), feeds)
        d1, d2, d3 = d[:, 0:2] / V, d[:, 2:4] / V ** 2, d[:, 4:6] / V ** 3
        vel = d1 * s1[:, None]
        acc = d2 * (s1 * s1)[:, None] + d1 * s2[:, None]
        jrk = d3 * (s1 ** 3)[:, None] + 3.0 * d2 * (s1 * s2)[:, None] + d1 * s3[:, None]
        speed = np.hypot(vel[:, 0], vel[:, 1])
        peak["v"] = max(peak["v"], float(speed.max()))
        peak["ratio"] = max(peak["ratio"], float((speed / d[:, 6]).max()))
        peak["a"] = max(peak["a"], float(np.hypot(acc[:, 0], acc[:, 1]).max()))
        peak["j"] = max(peak["j"], float(np.hypot(jrk[:, 0], jrk[:, 1]).max()))
    programmed = path.programmed
    at_feed = float(sum((p.t1 - p.t0) * V / f for p, f in
                        zip(programmed.packed_pieces, piece_feeds(programmed, feedrate, feedrate_override))))
    joins = path.joins
    blends = [j.deviation for j in joins if j.kind == "blend"]
    return {
        "peak_xy_speed_mm_s": peak["v"], "peak_speed_over_feed": peak["ratio"],
        "peak_xy_accel_mm_s2": peak["a"], "peak_xy_jerk_mm_s3": peak["j"],
        "accel_limit_mm_s2": profile.accel, "jerk_limit_mm_s3": profile.jerk,
        "duration_s": float(profile.duration), "length_mm": float(profile.length),
        "time_at_programmed_feed_s": at_feed, "dwell_s": float(sum(d for _, d in path.stops())),
        "time_ratio": float(profile.duration) / at_feed,
        "joins": len(joins), "blends": len(blends),
        "stops": sum(1 for j in joins if j.stops), "reversals": sum(1 for j in joins if j.kind == "reversal"),
        "max_blend_deviation_mm": max(blends) if blends else 0.0,
        "time_note": _time_note(float(profile.duration) / at_feed, joins, _short_moves(programmed, V, feedrate,
                                                                                      feedrate_override,
                                                                                      profile.accel)),
    }


SLOW_RATIO = 3.0  # a plan this many times its programmed-F time says why


def _short_moves(programmed: Toolpath, V: float, feedrate: float, override: float, accel: float) -> float:
    """The share of the programmed pieces shorter than F^2 / A (mm), the distance a stop from the
    piece's feed F needs at least: moves that cannot reach their feed between two corners."""
    feeds = piece_feeds(programmed, feedrate, override)
    short = [(p.t1 - p.t0) * V < f * f / accel for p, f in zip(programmed.packed_pieces, feeds)]
    return sum(short) / len(short)


def _time_note(ratio: float, joins, short_share: float) -> str:
    """Why a plan takes over SLOW_RATIO times its time at the programmed feeds ('' if it does not):
    its stops, dwells, the corners whose curvature caps the speed, and moves too short for F."""
    if ratio <= SLOW_RATIO:
        return ""
    stops = sum(1 for j in joins if j.stops)
    dwell = sum(j.dwell for j in joins)
    blends = sum(1 for j in joins if j.kind == "blend")
    return (f"the plan takes {ratio:.3g} x its time at the programmed feeds: {stops} stops "
            f"({dwell:.3g} s of dwells), {blends} blended corners, whose curvature caps the speed under "
            f"the acceleration and jerk limits, and {100 * short_share:.3g} % of its moves shorter than F^2/A, "
            f"too short to reach their feed")
