"""Feed profiles along a toolpath: a jerk-limited motion plan over the whole pass (mm, s).

The reference moves along sigma, the programmed path's arc length (sigma = V theta with
V = L / 2 pi, the toolpath's |r'| on its lines and arcs; on a blend, which is shorter than
the corner it replaces, the true path speed is at most sigma's rate). The plan:

1. A speed cap along the path: each piece's programmed feed F (mm/s; ``feedrate`` where a
   piece has none, ``feedrate_override`` scales all), and on arcs and blends the speeds
   whose centripetal acceleration v^2 kappa and centripetal jerk v^3 kappa^2 stay within
   the acceleration and jerk limits (kappa sampled over each blend, exact on an arc). A
   sharp corner (blend tolerance 0) caps the speed at 0: the feed stops there.
2. Speeds at the boundaries of the cap intervals by a backward then a forward pass, so
   that every change of speed fits its interval (look-ahead over the whole pass, so the
   feed can always stop by the end, where it comes to rest).
3. In each interval the highest peak speed, under its cap, reachable from the entry
   speed and back down to the exit speed; the rest of the interval at that peak.
4. Every change of speed is an S-curve of constant-jerk phases: jerk +-J to the
   acceleration limit A (or less, for a small change), constant A, jerk back to zero.
   Acceleration is zero at the start and end of every change, so the tangential
   acceleration stays within A and the jerk within J exactly (not time-optimal across
   cap boundaries, where a time-optimal planner would blend changes).

Defaults for the bench stage: A = 1000 mm/s^2 (the weaker x axis, k = 28.2 mm/(V s) and
tau = 0.121 s, needs (tau A + v) / k + friction = 6.97 V of its 10 V at 50 mm/s), and
J = 50,000 mm/s^3 (A in 20 ms, 30 times the 0.12 s axis time constant's rate).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from ..kernels import layout as K
from ..kernels.geometry import PIECE_ARC, PIECE_QUINTIC, TWO_PI
from .blend import join_jumps
from .gcode import MAX_FEED_MM_S, MIN_FEED_MM_S
from .pieces import piece_eval
from .toolpath import Toolpath

DEFAULT_ACCEL = 1000.0     # mm/s^2
DEFAULT_JERK = 50_000.0    # mm/s^3
DEFAULT_FEEDRATE = 10.0    # mm/s, for pieces the program gave no F (600 mm/min)
# feeds (a piece's F, ``feedrate``, and either times ``feedrate_override``) must lie in
# [MIN_FEED_MM_S, MAX_FEED_MM_S] = [0.01, 10,000] mm/s, the programs' range (gcode.py)
_BISECTIONS = 60


def change_distance(v1: float, v2: float, accel: float, jerk: float) -> float:
    """Distance (mm) of the S-curve from speed v1 to v2 (mm/s), at rest acceleration at both ends."""
    dv = abs(v2 - v1)
    if dv == 0.0:
        return 0.0
    return (v1 + v2) * 0.5 * change_time(dv, accel, jerk)


def change_time(dv: float, accel: float, jerk: float) -> float:
    """Duration (s) of an S-curve speed change by dv (mm/s)."""
    if dv >= accel * accel / jerk:
        return dv / accel + accel / jerk
    return 2.0 * math.sqrt(dv / jerk)


def _highest(v_from: float, room: float, cap: float, accel: float, jerk: float, v_to: Optional[float] = None) -> float:
    """The highest speed <= cap reachable from v_from within room mm (and back to v_to, if given)."""
    def need(v):
        d = change_distance(v_from, v, accel, jerk)
        return d + (change_distance(v, v_to, accel, jerk) if v_to is not None else 0.0)

    lo = max(v_from, v_to if v_to is not None else 0.0)
    if need(cap) <= room:
        return cap
    hi = cap
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if need(mid) <= room:
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class FeedProfile:
    """A planned feed: the reference's sigma(t) (programmed arc length, mm) as constant-jerk
    segments, and theta = sigma / speed_per_rad on the toolpath."""

    segments: Tuple[Tuple[float, float, float, float, float], ...]  # (t0 s, sigma0 mm, v0 mm/s, a0 mm/s^2, j mm/s^3)
    speed_per_rad: float  # V = L / 2 pi (mm/rad)
    length: float  # programmed length L (mm)
    accel: float
    jerk: float
    peak_feed: float  # mm/s, the highest speed of the plan
    ramp_time: float = 0.0  # no start interval excluded: the plan starts from rest, smoothly
    revolutions: float = 1.0  # one pass, start to end
    theta0: float = 0.0  # the path's start (rad)

    @property
    def duration(self) -> float:
        """Run length (s): the pass, from rest to rest."""
        return self.segments[-1][0]  # the last segment is the rest at the end

    @property
    def n_samples(self) -> int:
        return int(math.ceil(self.duration / K.TAU_S - 1e-9)) + 1

    @property
    def omega(self) -> float:
        """The peak parameter rate (rad/s), for code that reads a feed's omega."""
        return self.peak_feed / self.speed_per_rad

    def state(self, t: ArrayLike) -> np.ndarray:
        """(k, 4) rows of sigma (mm), speed (mm/s), acceleration (mm/s^2), jerk (mm/s^3) at times t (s)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        seg = np.array(self.segments)
        i = np.clip(np.searchsorted(seg[:, 0], t, side="right") - 1, 0, len(seg) - 1)
        tau = t - seg[i, 0]
        s0, v0, a0, j = seg[i, 1], seg[i, 2], seg[i, 3], seg[i, 4]
        return np.stack([s0 + tau * (v0 + tau * (a0 / 2 + tau * j / 6)), v0 + tau * (a0 + tau * j / 2),
                         a0 + tau * j, j], axis=1)

    def pack(self) -> np.ndarray:
        """The kernel's feed row (layout.py: F_KIND = FEED_PROFILE, then the segments)."""
        head = np.zeros(K.F_SEG0)
        head[K.F_OMEGA] = self.omega
        head[K.F_RAMP] = self.ramp_time
        head[K.F_KIND] = K.FEED_PROFILE
        head[K.F_NSEG] = len(self.segments)
        head[K.F_PER_RAD] = 1.0 / self.speed_per_rad
        return np.concatenate([head, np.ravel(self.segments)])


def _transition(segments: List, t: float, s: float, v1: float, v2: float, accel: float, jerk: float):
    """Append the constant-jerk phases from v1 to v2; returns the new (t, s)."""
    dv = v2 - v1
    if dv == 0.0:
        return t, s
    sign = 1.0 if dv > 0 else -1.0
    dv = abs(dv)
    # jerk phases of t1 each side of a constant-acceleration phase of t2 (none for a small change)
    if dv >= accel * accel / jerk:
        t1, t2 = accel / jerk, dv / accel - accel / jerk
    else:
        t1, t2 = math.sqrt(dv / jerk), 0.0
    v, a = v1, 0.0
    for dur, j in ((t1, sign * jerk), (t2, 0.0), (t1, -sign * jerk)):
        if dur <= 0.0:
            continue
        segments.append((t, s, v, a, j))
        s += dur * (v + dur * (a / 2 + dur * j / 6))
        v += dur * (a + dur * j / 2)
        a += dur * j
        t += dur
    return t, s


def speed_caps(path: Toolpath, feedrate: float, override: float, accel: float, jerk: float) -> List[List[float]]:
    """(sigma_a, sigma_b, cap) intervals along the path (mm, mm/s), merged where equal."""
    V = path.programmed_length / TWO_PI
    feeds = [f if f is not None else feedrate for f in path.feeds()]
    prog = path.programmed.packed_pieces
    prog_breaks = np.array([p.t1 for p in prog[:-1]])
    out = []
    for piece in path.packed_pieces:
        mid = 0.5 * (piece.t0 + piece.t1)
        k = int(np.searchsorted(prog_breaks, mid))
        f = feeds[k]
        if piece.kind == PIECE_QUINTIC:  # a blend: both pieces' feeds, and its sampled curvature
            f = min(feeds[max(k - 1, 0)], feeds[min(k + 1, len(feeds) - 1)], f)
            e = piece_eval(piece, np.linspace(piece.t0, piece.t1, 129))
            speed = np.hypot(e[:, 2], e[:, 3])
            kappa = float(np.max(np.abs(e[:, 2] * e[:, 5] - e[:, 3] * e[:, 4]) / speed ** 3))
        elif piece.kind == PIECE_ARC:
            kappa = 1.0 / piece.coef[2]
        else:
            kappa = 0.0
        cap = f * override
        if kappa > 0.0:
            cap = min(cap, math.sqrt(accel / kappa), (jerk / kappa ** 2) ** (1.0 / 3.0))
        out.append([V * piece.t0, V * piece.t1, cap])
    # a sharp corner (a join of two pieces without a blend where r' jumps) stops the feed
    caps = []
    for i, iv in enumerate(out):
        if caps and caps[-1][2] == iv[2]:
            caps[-1][1] = iv[1]
        else:
            caps.append(list(iv))
        if i + 1 < len(out) and join_jumps(path.packed_pieces[i], path.packed_pieces[i + 1])[0]:
            caps.append([iv[1], iv[1], 0.0])
    caps[-1][1] = path.programmed_length
    return caps


def check_override(path: Toolpath, feedrate: float, override: float) -> None:
    """Refuse an override that takes a piece's feed (its F x override, mm/s) out of the
    programs' range [MIN_FEED_MM_S, MAX_FEED_MM_S] = [0.01, 10,000] mm/s (gcode.py): below it a
    pass would run for hours (and its run be refused by its length only after planning)."""
    feeds = [f if f is not None else feedrate for f in path.feeds()]
    slow, fast = min(feeds), max(feeds)
    low, high = MIN_FEED_MM_S / slow, MAX_FEED_MM_S / fast
    if not low <= override <= high:
        worst = slow if override < low else fast
        raise ValueError(f"feedrate_override = {override!r} takes the programmed feed {worst:.4g} mm/s to "
                         f"{worst * override:.4g} mm/s, outside the allowed [{MIN_FEED_MM_S:g}, {MAX_FEED_MM_S:g}] "
                         f"mm/s: for this program feedrate_override must be in [{low:.4g}, {min(high, 10.0):.4g}]")


def plan_feed(path: Toolpath, feedrate: float = DEFAULT_FEEDRATE, feedrate_override: float = 1.0,
              accel: float = DEFAULT_ACCEL, jerk: float = DEFAULT_JERK) -> FeedProfile:
    """The jerk-limited feed profile of a toolpath (see the module docstring)."""
    from ..validation import check_range

    if not isinstance(path, Toolpath):
        raise ValueError(f"plan_feed needs a Toolpath (contours.toolpath, polyline or from_gcode), got {path!r}")
    feedrate = check_range("feedrate", feedrate, MIN_FEED_MM_S, MAX_FEED_MM_S)
    override = check_range("feedrate_override", feedrate_override, 0.0, 10.0, low_open=True)
    accel = check_range("accel", accel, 0.0, 1e7, low_open=True)
    jerk = check_range("jerk", jerk, 0.0, 1e10, low_open=True)
    check_override(path, feedrate, override)
    caps = speed_caps(path, feedrate, override, accel, jerk)
    n = len(caps)
    lengths = [b - a for a, b, _ in caps]
    # speeds at the boundaries: at rest at both ends; a boundary is at most both caps
    v = [0.0] + [min(caps[i][2], caps[i + 1][2]) for i in range(n - 1)] + [0.0]
    for i in range(n - 1, -1, -1):  # backward: each interval can slow down to its exit speed
        v[i] = min(v[i], _highest(v[i + 1], lengths[i], caps[i][2], accel, jerk))
    for i in range(n):  # forward: each interval can reach its exit speed
        v[i + 1] = min(v[i + 1], _highest(v[i], lengths[i], caps[i][2], accel, jerk))
    segments: List = []
    t, s = 0.0, 0.0
    peak_feed = 0.0
    for i, (a, b, cap) in enumerate(caps):
        room = b - a
        if room <= 0.0:
            continue
        peak = _highest(v[i], room, cap, accel, jerk, v[i + 1])
        peak_feed = max(peak_feed, peak)
        cruise = room - change_distance(v[i], peak, accel, jerk) - change_distance(peak, v[i + 1], accel, jerk)
        t, s = _transition(segments, t, s, v[i], peak, accel, jerk)
        if cruise > 0.0 and peak > 0.0:
            segments.append((t, s, peak, 0.0, 0.0))
            t += cruise / peak
            s += cruise
        t, s = _transition(segments, t, s, peak, v[i + 1], accel, jerk)
    segments.append((t, path.programmed_length, 0.0, 0.0, 0.0))  # at rest at the end
    return FeedProfile(tuple(tuple(float(x) for x in seg) for seg in segments),
                       path.programmed_length / TWO_PI, path.programmed_length, accel, jerk, peak_feed)


def jerk_limited_time(length: float, feed: float, accel: float, jerk: float) -> float:
    """The analytic time (s) to run a straight line of ``length`` mm from rest to rest at
    path speed ``feed`` (mm/s) when the line is long enough to reach both feed and accel."""
    return length / feed + feed / accel + accel / jerk
