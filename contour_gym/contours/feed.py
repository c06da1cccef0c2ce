"""Feed profiles along a toolpath: a jerk-limited motion plan over the whole pass (mm, s).

The reference moves along sigma, the programmed path's arc length (sigma = V theta with
V = L / 2 pi, the toolpath's |r'| on its lines and arcs). The XY motion is c(sigma) =
r(sigma / V), with c1, c2, c3 its first three derivatives in sigma: its velocity is c1 s1,
its acceleration c2 s1^2 + c1 s2 and its jerk c3 s1^3 + 3 c2 s1 s2 + c1 s3 (s1, s2, s3 the
time derivatives of sigma). On lines and arcs |c1| = 1 and c2 is normal to the path; on a
blend |c1| differs from 1 and c2 has a tangential part. The plan:

1. Intervals along the path, one per packed piece (merged where equal), each with a speed
   cap on s1 and its own limits A_i, J_i on |s2|, |s3|, chosen from bounds of |c1|, of c2's
   tangential and normal parts and of |c3| over the piece (exact on lines and arcs,
   sampled with a margin on a blend) so that the XY speed stays within the programmed F
   (times ``feedrate_override``), the XY acceleration within A and the XY jerk within J
   at every point (``_limits``: the normal acceleration takes at most CENTRIPETAL_SHARE of
   A, the curvature's jerk at speed at most CURVE_JERK_SHARE of J, the rest goes to the
   tangential change). A join where the feed must stop (a sharp corner, a reversal, a G4
   dwell or G61's exact stop: Toolpath.stops) is an interval of length 0 and cap 0, and
   the plan rests there for the dwell.
2. Speeds at the interval boundaries by a backward then a forward pass, so that every
   change of speed fits its interval within that interval's limits (look-ahead over the
   whole pass, so the feed can always stop by the end, where it comes to rest).
3. In each interval the highest peak speed, under its cap, reachable from the entry
   speed and back down to the exit speed; the rest of the interval at that peak.
4. Every change of speed is an S-curve of constant-jerk phases: jerk +-J_i to the
   acceleration A_i (or less, for a small change), constant A_i, jerk back to zero.
   Acceleration is zero at the start and end of every change, so each limit holds exactly
   (not time-optimal across interval boundaries, where a time-optimal planner would blend
   changes). ``contours.plan_check`` measures the XY motion of a plan sample by sample.

Defaults for the bench stage: A = 1000 mm/s^2 (the weaker x axis, k = 28.2 mm/(V s) and
tau = 0.121 s, needs (tau A + v) / k + friction = 6.97 V of its 10 V at 50 mm/s), and
J = 50,000 mm/s^3 (A in 20 ms, 30 times the 0.12 s axis time constant's rate).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import List, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from ..kernels import layout as K
from ..kernels.geometry import PIECE_ARC, PIECE_QUINTIC, TWO_PI
from .gcode import MAX_FEED_MM_S, MIN_FEED_MM_S
from .pieces import Piece, piece_eval
from .toolpath import Toolpath

DEFAULT_ACCEL = 1000.0     # mm/s^2
DEFAULT_JERK = 50_000.0    # mm/s^3
DEFAULT_FEEDRATE = 10.0    # mm/s, for pieces the program gave no F (600 mm/min)
# feeds (a piece's F, ``feedrate``, and either times ``feedrate_override``) must lie in
# [MIN_FEED_MM_S, MAX_FEED_MM_S] = [0.01, 10,000] mm/s, the programs' range (gcode.py)
_BISECTIONS = 60
CENTRIPETAL_SHARE = 0.7  # of A, the most the normal acceleration of a curved interval may take
CURVE_JERK_SHARE = 0.3   # of J, the most the curvature's own jerk (c3 s1^3) may take
MIN_JERK_SHARE = 0.1     # of J, the least left to the tangential jerk on a curved interval
BOUND_MARGIN = 1.02      # on a blend's sampled bounds (a quintic's derivatives between samples)
BOUND_SAMPLES = 257      # points along a blend where its bounds are sampled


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

    @cached_property
    def _segment_array(self) -> np.ndarray:
        # built once: engagement.first_times calls state() 60 times a window end, and forming
        # this array from the tuples was most of a Machining-v0 reset
        seg = np.array(self.segments)
        seg.setflags(write=False)
        return seg

    def state(self, t: ArrayLike) -> np.ndarray:
        """(k, 4) rows of sigma (mm), speed (mm/s), acceleration (mm/s^2), jerk (mm/s^3) at times t (s)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        seg = self._segment_array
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


def quintic_third(piece: Piece, theta: np.ndarray) -> np.ndarray:
    """(k, 2) rows of the third derivatives x, y of a quintic piece at theta (mm/rad^3)."""
    u = np.asarray(theta, dtype=np.float64) - piece.t0
    c = piece.coef
    return np.stack([6.0 * c[3] + u * (24.0 * c[4] + u * 60.0 * c[5]),
                     6.0 * c[9] + u * (24.0 * c[10] + u * 60.0 * c[11])], axis=1)


def piece_sigma_bounds(piece: Piece, V: float) -> Tuple[float, float, float, float, float]:
    """Bounds over the piece of |c1|, |c2 . t|, |c2 x t|, |c2|, |c3| (t = c1 / |c1|; the
    derivatives in the arc-length parameter sigma = V theta, 1/mm^(k-1)): exact on a line and
    an arc, sampled with BOUND_MARGIN on a blend."""
    if piece.kind == PIECE_ARC:
        kappa = 1.0 / piece.coef[2]
        return 1.0, 0.0, kappa, kappa, kappa * kappa
    if piece.kind != PIECE_QUINTIC:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    th = np.linspace(piece.t0, piece.t1, BOUND_SAMPLES)
    e = piece_eval(piece, th)
    d1, d2, d3 = e[:, 2:4] / V, e[:, 4:6] / V ** 2, quintic_third(piece, th) / V ** 3
    speed = np.hypot(d1[:, 0], d1[:, 1])
    tx, ty = d1[:, 0] / speed, d1[:, 1] / speed
    along = np.abs(d2[:, 0] * tx + d2[:, 1] * ty)
    across = np.abs(d2[:, 0] * ty - d2[:, 1] * tx)
    m = BOUND_MARGIN
    return (m * float(speed.max()), m * float(along.max()), m * float(across.max()),
            m * float(np.hypot(d2[:, 0], d2[:, 1]).max()), m * float(np.hypot(d3[:, 0], d3[:, 1]).max()))


def _limits(bounds: Tuple[float, ...], feed_cap: float, accel: float, jerk: float) -> Tuple[float, float, float]:
    """(cap on s1 mm/s, A_i mm/s^2, J_i mm/s^3) of an interval whose piece has ``bounds``
    (piece_sigma_bounds) and programmed feed cap (mm/s), so that at any s1 <= cap, |s2| <= A_i,
    |s3| <= J_i the XY speed is <= feed_cap, the acceleration <= accel, the jerk <= jerk:
    |a|^2 <= (K_t s1^2 + rho |s2|)^2 + (K_n s1^2)^2 and |j| <= K3 s1^3 + 3 K2 s1 |s2| + rho |s3|."""
    rho, k_t, k_n, k2, k3 = bounds
    cap = feed_cap / rho
    if k_n > 0.0:
        cap = min(cap, math.sqrt(CENTRIPETAL_SHARE * accel / k_n))
    if k3 > 0.0:
        cap = min(cap, (CURVE_JERK_SHARE * jerk / k3) ** (1.0 / 3.0))
    while True:  # a blend whose c2 runs along its tangent leaves less to s2: a lower cap
        normal = k_n * cap * cap / accel
        a_room = accel * math.sqrt(max(1.0 - normal * normal, 0.0)) - k_t * cap * cap
        if a_room >= MIN_JERK_SHARE * accel or cap == 0.0:
            break
        cap *= 0.9
    a_i = a_room / rho
    if k2 > 0.0 and cap > 0.0:
        a_i = min(a_i, (1.0 - CURVE_JERK_SHARE - MIN_JERK_SHARE) * jerk / (3.0 * k2 * cap))
    j_i = (jerk - k3 * cap ** 3 - 3.0 * k2 * cap * a_i) / rho
    return cap, a_i, j_i


def piece_feeds(path: Toolpath, feedrate: float, override: float) -> List[float]:
    """The path speed (mm/s) in force on each packed piece: its programmed piece's F (``feedrate``
    where none was given) times the override; on a blend the lowest of it and its neighbours'."""
    feeds = [f if f is not None else feedrate for f in path.feeds()]
    prog_breaks = np.array([p.t1 for p in path.programmed.packed_pieces[:-1]])
    out = []
    for piece in path.packed_pieces:
        k = int(np.searchsorted(prog_breaks, 0.5 * (piece.t0 + piece.t1)))
        f = feeds[k]
        if piece.kind == PIECE_QUINTIC:  # a blend: both pieces' feeds
            f = min(feeds[max(k - 1, 0)], feeds[min(k + 1, len(feeds) - 1)], f)
        out.append(f * override)
    return out


def speed_caps(path: Toolpath, feedrate: float, override: float, accel: float, jerk: float) -> List[List[float]]:
    """(sigma_a mm, sigma_b mm, cap mm/s, A_i mm/s^2, J_i mm/s^3, dwell s) intervals along the
    path, merged where equal; a stop is an interval of length 0 and cap 0 with its dwell."""
    V = path.programmed_length / TWO_PI
    stops = {round(sigma / V, 12): dwell for sigma, dwell in path.stops()}
    out = []
    for piece, f in zip(path.packed_pieces, piece_feeds(path, feedrate, override)):
        cap, a_i, j_i = _limits(piece_sigma_bounds(piece, V), f, accel, jerk)
        out.append([V * piece.t0, V * piece.t1, cap, a_i, j_i, 0.0])
    caps: List[List[float]] = []
    for i, iv in enumerate(out):
        if caps and caps[-1][2:5] == iv[2:5] and caps[-1][2] > 0.0:
            caps[-1][1] = iv[1]
        else:
            caps.append(list(iv))
        if i + 1 < len(out):
            dwell = stops.get(round(path.packed_pieces[i].t1, 12))
            if dwell is not None:
                caps.append([iv[1], iv[1], 0.0, accel, jerk, dwell])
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
    lengths = [iv[1] - iv[0] for iv in caps]
    # speeds at the boundaries: at rest at both ends; a boundary is at most both caps
    v = [0.0] + [min(caps[i][2], caps[i + 1][2]) for i in range(n - 1)] + [0.0]
    for i in range(n - 1, -1, -1):  # backward: each interval can slow down to its exit speed
        v[i] = min(v[i], _highest(v[i + 1], lengths[i], caps[i][2], caps[i][3], caps[i][4]))
    for i in range(n):  # forward: each interval can reach its exit speed
        v[i + 1] = min(v[i + 1], _highest(v[i], lengths[i], caps[i][2], caps[i][3], caps[i][4]))
    segments: List = []
    t, s = 0.0, 0.0
    peak_feed = 0.0
    for i, (a, b, cap, a_i, j_i, dwell) in enumerate(caps):
        room = b - a
        if room <= 0.0:
            if dwell > 0.0:  # at rest at a stop for its dwell (G4 P)
                segments.append((t, s, 0.0, 0.0, 0.0))
                t += dwell
            continue
        peak = _highest(v[i], room, cap, a_i, j_i, v[i + 1])
        peak_feed = max(peak_feed, peak)
        cruise = room - change_distance(v[i], peak, a_i, j_i) - change_distance(peak, v[i + 1], a_i, j_i)
        t, s = _transition(segments, t, s, v[i], peak, a_i, j_i)
        if cruise > 0.0 and peak > 0.0:
            segments.append((t, s, peak, 0.0, 0.0))
            t += cruise / peak
            s += cruise
        t, s = _transition(segments, t, s, peak, v[i + 1], a_i, j_i)
    segments.append((t, path.programmed_length, 0.0, 0.0, 0.0))  # at rest at the end
    return FeedProfile(tuple(tuple(float(x) for x in seg) for seg in segments),
                       path.programmed_length / TWO_PI, path.programmed_length, accel, jerk, peak_feed)


def jerk_limited_time(length: float, feed: float, accel: float, jerk: float) -> float:
    """The analytic time (s) to run a straight line of ``length`` mm from rest to rest at
    path speed ``feed`` (mm/s) when the line is long enough to reach both feed and accel."""
    return length / feed + feed / accel + accel / jerk
