"""Is a scenario within the drive's reach? The feedforward voltage the true plant needs.

Each axis of the true plant (see kernels/plant.py) is

    dp/dt = v,    dv/dt = -v / tau + (k / tau) (u - f),

so following the reference r(t) exactly takes the drive voltage

    u_ff = (tau / k) r_dd + r_d / k + f(r_d) (+ ripple),

with f = friction_pos (x (1 + friction_ripple)) while r_d > 0, -friction_neg (x (1 +
friction_ripple)) while r_d < 0 and 0 at rest: the level that opposes the motion, at the
top of its variation along travel. The force ripple (cogging, V at the drive input) is
added with the sign that makes |u_ff| larger. Both ripples are thus taken at their worst
case, so the peak is an upper bound over the ripples' phases. Where an axis starts from
rest or reverses, the drive must also reach the break-away level (1 + stiction_excess)
x that friction level (a floor; it is below the motion's peak in every suite case). The reference is that of
the kernel: r(theta(t)) with the feed schedule of kernels/loop.py ``feed`` (theta_dot
ramps from 0 to omega by a quintic smoothstep over ramp_time, then stays at omega), so

    r_d = r'(theta) theta_dot,    r_dd = r''(theta) theta_dot^2 + r'(theta) theta_ddot.

Loads (sim/loads.py) count where they act: the drive must cancel the external load d(t)
(a step, on/off windows, a cutting load against the path's direction while engaged:
sim/cutting.py), u_ff - d, and a friction change scales the friction levels (and
the break-away) by its factor from its time on. Not included: the drive's current-loop lag and the structural mode (the lag adds about
|du_ff/dt| / drive_bandwidth, under 0.01 V for the paper's feeds on the bench preset),
the controller's own feedback and the DAC quantization.

A scenario is feasible when the peak of |u_ff| over the whole run (the ramp included) is
at most ``limit_fraction`` (default 0.9) of u_max on both axes: a controller then has at
least 10 % of the drive left for feedback. Units: mm, s, V, rad.
"""
import dataclasses
import math
from typing import Any, Dict, Optional, Tuple, Union

import numpy as np

from .config import FeedConfig, PlantConfig, plant_preset
from .cutting import cutting_load_at
from .loads import friction_factor_at, load_at
from ..contours import Contour
from ..contours.feed import FeedProfile
from ..kernels.layout import TAU_S

__all__ = ["LIMIT_FRACTION", "feed_schedule", "sample_times", "feedforward", "peak_feedforward", "feasibility",
           "max_feasible_omega"]

#: the default share of u_max the feedforward may take (the rest is left for feedback)
LIMIT_FRACTION = 0.9
_BLOCK = 1 << 17  # samples per block of peak_feedforward


# ----------------------------------------------------------------------------- validation
def _check_contour(contour: Any) -> Contour:
    if not isinstance(contour, Contour):
        raise ValueError(f"contour = {contour!r} must be a contour from contour_gym.contours.make")
    return contour


def _check_feed(feed: Any) -> FeedConfig:
    if not isinstance(feed, (FeedConfig, FeedProfile)):
        raise ValueError(f"feed = {feed!r} must be a FeedConfig or a contours.feed.FeedProfile")
    return feed


def _check_plant(plant: Any) -> PlantConfig:
    if isinstance(plant, str):
        return plant_preset(plant)  # ValueError naming the presets for an unknown name
    if not isinstance(plant, PlantConfig):
        raise ValueError(f"plant = {plant!r} must be a PlantConfig or a preset name ('ideal', 'lab', 'bench')")
    return plant


def _check_oversample(oversample: Any) -> int:
    if isinstance(oversample, bool) or not isinstance(oversample, (int, np.integer)) or not 1 <= oversample <= 1000:
        raise ValueError(f"oversample = {oversample!r} must be an integer in [1, 1000] (samples per 0.1 ms)")
    return int(oversample)


def _check_limit(limit_fraction: Any) -> float:
    ok = isinstance(limit_fraction, (int, float, np.floating, np.integer)) and not isinstance(limit_fraction, bool)
    if ok:
        limit_fraction = float(limit_fraction)
        ok = math.isfinite(limit_fraction) and 0.0 < limit_fraction <= 1.0
    if not ok:
        raise ValueError(f"limit_fraction = {limit_fraction!r} must be a number in (0, 1] (share of u_max)")
    return limit_fraction


# ----------------------------------------------------------------------------- the reference
def feed_schedule(feed: FeedConfig, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """theta (rad), theta_dot (rad/s), theta_ddot (rad/s^2) at the times t (s), vectorised.

    The same schedule as the jitted ``kernels.feed_schedule.feed``: for t < ramp_time, with
    x = t / ramp_time, theta_dot = omega (10 x^3 - 15 x^4 + 6 x^5) and theta its integral
    from theta0; afterwards theta_dot = omega, theta = theta0 + omega (t - ramp_time / 2); a
    stopping feed (stop_time > 0) from feed.stop_start on: theta_dot = omega (1 - s(x)), x =
    (t - stop_start) / stop_time, s the same smoothstep, then at rest at theta0 + 2 pi revolutions."""
    feed = _check_feed(feed)
    t = np.asarray(t, dtype=np.float64)
    if isinstance(feed, FeedProfile):  # a planned profile: theta = theta0 + sigma / V
        state = feed.state(t.ravel())
        k = 1.0 / feed.speed_per_rad
        return tuple((feed.theta0 * (i == 0) + k * state[:, i]).reshape(t.shape) for i in range(3))
    omega, ramp, theta0 = feed.omega, feed.ramp_time, feed.theta0
    theta = theta0 + omega * (t - 0.5 * ramp)
    rate = np.full(t.shape, omega)
    acc = np.zeros(t.shape)
    if ramp > 0.0:
        on = t < ramp
        x = t[on] / ramp
        theta[on] = theta0 + omega * ramp * x ** 4 * (2.5 + x * (-3.0 + x))
        rate[on] = omega * x ** 3 * (10.0 + x * (-15.0 + 6.0 * x))
        acc[on] = omega * 30.0 * x * x * (1.0 - x) * (1.0 - x) / ramp
    if feed.stop_time > 0.0:
        t0, T = feed.stop_start, feed.stop_time
        on = (t >= t0) & ~(t < ramp)
        x = np.minimum((t[on] - t0) / T, 1.0)
        theta[on] = theta0 + omega * (t0 - 0.5 * ramp) + omega * T * (x - x ** 4 * (2.5 + x * (-3.0 + x)))
        rate[on] = omega * (1.0 - x ** 3 * (10.0 + x * (-15.0 + 6.0 * x)))
        acc[on] = -omega * 30.0 * x * x * (1.0 - x) * (1.0 - x) / T
    return theta, rate, acc


def sample_times(feed: FeedConfig, oversample: int = 1, stride: int = 1) -> np.ndarray:
    """The times (s) of the run on a grid of TAU_S / oversample (0.1 ms / oversample), from 0
    through the last kernel sample's end, n_samples * TAU_S; with stride > 1 every stride-th
    of them (and the end): a coarser screen (stride 10 is 1 kHz, within 0.1 % of the peak on
    the suites' cases, see tests/test_feasibility.py)."""
    feed = _check_feed(feed)
    oversample = _check_oversample(oversample)
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or not 1 <= stride <= 1000:
        raise ValueError(f"stride = {stride!r} must be an integer in [1, 1000] (grid points per sample taken)")
    n = feed.n_samples * oversample
    index = np.arange(0, n + 1, int(stride))
    if index[-1] != n:
        index = np.append(index, n)
    return index * (TAU_S / oversample)


def feedforward(contour: Contour, feed: FeedConfig, plant: Union[PlantConfig, str], t: Optional[np.ndarray] = None,
                oversample: int = 1) -> Tuple[np.ndarray, np.ndarray]:
    """(t, u_ff): the times (s, shape (n,)) and the worst-case drive voltage (V, shape (n, 2))
    the true plant needs to follow the reference exactly (module docstring).

    ``t`` (increasing) defaults to :func:`sample_times` (feed, oversample). The force
    ripple's sign is that of the rest of u_ff (at rest, +), so |u_ff| = |rest| +
    force_ripple. Where an axis of the reference starts from rest or reverses (the sign of
    r_d differs from the previous time's; before t = 0 the stage is at rest), |u_ff| is at
    least the break-away level (1 + stiction_excess) x the friction level of the new
    direction (at the top of its ripple) plus the force ripple."""
    contour = _check_contour(contour)
    plant = _check_plant(plant)
    t = sample_times(feed, oversample) if t is None else np.asarray(t, dtype=np.float64).ravel()
    if not np.all(np.isfinite(t)):
        raise ValueError("t must be finite times (s)")
    theta, rate, acc = feed_schedule(feed, t)
    e = contour._eval(theta).reshape(-1, 6).T  # one kernel pass: rows r, r' (mm/rad), r'' (mm/rad^2)
    u = np.empty((2, len(t)))
    stick = plant.stiction_excess
    loaded = bool(plant.load_windows) or any(x != 0.0 for x in plant.disturbance_level)
    load = load_at(plant, t) if loaded else None
    fric_factor = friction_factor_at(plant, t) if any(x != 1.0 for x in plant.friction_change_factor) else None
    cut = cutting_load_at(plant, t, e[2], e[3], rate) if any(plant.cutting_level) and plant.cutting_windows else None
    for ax in range(2):  # per axis on contiguous 1-D arrays (much faster than broadcasting (n, 2) views)
        d1 = np.ascontiguousarray(e[2 + ax])
        d2 = np.ascontiguousarray(e[4 + ax])
        r_d = d1 * rate
        r_dd = d2 * (rate * rate) + d1 * acc
        k, tau = float(plant.k[ax]), float(plant.tau[ax])
        top = 1.0 + float(plant.friction_ripple[ax])
        sign = np.sign(r_d)
        friction = np.where(sign > 0.0, float(plant.friction_pos[ax]) * top,
                            np.where(sign < 0.0, -float(plant.friction_neg[ax]) * top, 0.0))
        if fric_factor is not None:
            friction = friction * fric_factor[:, ax]
        ua = (tau / k) * r_dd + r_d / k + friction  # the drive input u + d the motion needs
        # break-away where the axis starts or reverses (the first time: from rest if t <= 0)
        before = np.empty_like(sign)
        before[1:] = sign[:-1]
        if len(t):
            before[0] = 0.0 if t[0] <= 0.0 else sign[0]
        starts = (sign != 0.0) & (sign != before)
        if np.any(starts):
            brk = (1.0 + float(stick[ax])) * friction
            ua = np.where(starts & (sign * ua < sign * brk), brk, ua)
        if load is not None:  # the drive cancels the external load
            ua = ua - load[:, ax]
        if cut is not None:  # and the cutting load
            ua = ua - cut[ax]
        ua += np.where(ua < 0.0, -1.0, 1.0) * float(plant.force_ripple[ax])
        u[ax] = ua
    u = u.T
    return t, u


def peak_feedforward(contour: Contour, feed: FeedConfig, plant: Union[PlantConfig, str],
                     oversample: int = 1, stride: int = 1) -> np.ndarray:
    """Per axis, the peak over the whole run (ramp included) of |u_ff| (V), shape (2,).

    u_ff is the worst-case voltage of :func:`feedforward`, sampled at the 10 kHz sample
    rate times ``oversample`` (in blocks, so a long run needs little memory)."""
    contour = _check_contour(contour)
    plant = _check_plant(plant)
    t = sample_times(feed, oversample, stride)
    peak = np.zeros(2)
    for i in range(0, len(t), _BLOCK):
        j = max(i - 1, 0)  # one sample of overlap: a start or reversal at a block's first sample counts
        _, u = feedforward(contour, feed, plant, t=t[j:i + _BLOCK])
        peak = np.maximum(peak, np.abs(u).max(axis=0))
    return peak


def feasibility(contour: Contour, feed: FeedConfig, plant: Union[PlantConfig, str],
                limit_fraction: float = LIMIT_FRACTION, oversample: int = 1, stride: int = 1) -> Dict[str, Any]:
    """{"peak_feedforward_v": [x, y] (V), "peak_fraction": max over the axes of peak / u_max,
    "feasible": both peaks <= limit_fraction * u_max}; JSON-friendly (floats and a bool).

    ``limit_fraction`` in (0, 1]: the share of u_max the feedforward may take."""
    limit_fraction = _check_limit(limit_fraction)
    plant = _check_plant(plant)
    peak = peak_feedforward(contour, feed, plant, oversample, stride)
    return {
        "peak_feedforward_v": [float(p) for p in peak],
        "peak_fraction": float(peak.max() / plant.u_max),
        "feasible": bool(np.all(peak <= limit_fraction * plant.u_max)),
    }


def max_feasible_omega(contour: Contour, plant: Union[PlantConfig, str], feed: Optional[FeedConfig] = None,
                       limit_fraction: float = LIMIT_FRACTION, rtol: float = 1e-4, omega_min: float = 0.05,
                       omega_max: float = 1e4, oversample: int = 1) -> float:
    """The largest parameter rate omega (rad/s) whose run is feasible, by bisection.

    ``feed`` gives the first guess of omega, the ramp time, theta0 and revolutions
    (default FeedConfig(): pi rad/s, 0.25 s, one pass); the search replaces its omega,
    doubling or halving from the guess to bracket the boundary, then bisecting. The peak
    grows with omega for every contour of the suites (a friction level plus terms in
    omega and omega^2), which the bisection assumes; the result is always a rate found
    feasible, within ``rtol`` (relative) of the boundary. Returns 0.0 when even
    ``omega_min`` is infeasible (the friction and ripple alone are near the limit; a slow
    run is long, so the search stops there) and ``omega_max`` (at most 1e4 rad/s,
    FeedConfig's bound) when that is feasible. For a circle the feedrate is omega * radius
    (mm/s); for any contour, omega * contour.max_speed_per_rad() is its top speed."""
    contour = _check_contour(contour)
    plant = _check_plant(plant)
    limit_fraction = _check_limit(limit_fraction)
    feed = FeedConfig() if feed is None else _check_feed(feed)
    for name, value, low, high in (("rtol", rtol, 1e-9, 0.1), ("omega_min", omega_min, 1e-3, 1e4),
                                   ("omega_max", omega_max, 1e-3, 1e4)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
            raise ValueError(f"{name} = {value!r} must be a number in [{low:g}, {high:g}]")
    if omega_min > omega_max:
        raise ValueError(f"omega_min = {omega_min!r} must not exceed omega_max = {omega_max!r}")

    def ok(omega: float) -> bool:
        return feasibility(contour, dataclasses.replace(feed, omega=omega), plant, limit_fraction,
                           oversample)["feasible"]

    guess = min(max(feed.omega, omega_min), omega_max)
    if ok(guess):
        lo = guess
        while True:  # double until infeasible, or the bound
            if lo >= omega_max:
                return float(omega_max)
            hi = min(2.0 * lo, omega_max)
            if not ok(hi):
                break
            lo = hi
    else:
        hi = guess
        while True:  # halve until feasible, or the floor
            if hi <= omega_min:
                return 0.0
            lo = max(0.5 * hi, omega_min)
            if ok(lo):
                break
            hi = lo
    while hi - lo > rtol * lo:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return float(lo)
