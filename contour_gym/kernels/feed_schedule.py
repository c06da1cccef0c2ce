"""The reference's schedule: theta (rad), theta_dot (rad/s) and theta_ddot (rad/s^2) at time t (s),
from a constant feed with its quintic start ramp (and, FEED_RATE_STOP, the mirrored ramp down to
rest at the end) or a planned profile of constant-jerk segments (contours/feed.py plans them)."""
from .jit import njit_leaf
from .layout import (F_KIND, F_NSEG, F_OMEGA, F_PER_RAD, F_RAMP, F_SEG0, F_STOP_START, F_STOP_TIME, F_THETA0,
                     FEED_PROFILE, FEED_RATE_STOP, SEG_FIELDS)

@njit_leaf
def _profile(F, t):
    """A planned profile's theta, theta_dot, theta_ddot at time t: binary search of its
    constant-jerk segments (sigma is cubic in time on each), theta = theta0 + sigma / V."""
    nseg = int(F[F_NSEG])
    lo = 0
    hi = nseg - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if F[F_SEG0 + SEG_FIELDS * mid] <= t:
            lo = mid
        else:
            hi = mid - 1
    c = F_SEG0 + SEG_FIELDS * lo
    tau = max(t - F[c], 0.0)
    v0 = F[c + 2]
    a0 = F[c + 3]
    j = F[c + 4]
    if lo == nseg - 1:  # at rest at the end
        tau = 0.0
    sigma = F[c + 1] + tau * (v0 + tau * (0.5 * a0 + tau * j / 6.0))
    v = v0 + tau * (a0 + 0.5 * tau * j)
    a = a0 + tau * j
    k = F[F_PER_RAD]
    return F[F_THETA0] + k * sigma, k * v, k * a


@njit_leaf
def rest_parameter(F):
    """Where a stopping feed (FEED_RATE_STOP) comes to rest (rad): theta0 + 2 pi revolutions."""
    omega = F[F_OMEGA]
    T = F[F_STOP_TIME]
    theta_start = F[F_THETA0] + omega * (F[F_STOP_START] - 0.5 * F[F_RAMP])
    return theta_start + 0.5 * omega * T


@njit_leaf
def _stopping(F, t):
    """The deceleration to rest from F_STOP_START over F_STOP_TIME: theta_dot = omega (1 - s(x)) with
    the start ramp's smoothstep s, x = (t - t0) / T (held at 1 after it: the reference at rest)."""
    omega = F[F_OMEGA]
    t0 = F[F_STOP_START]
    T = F[F_STOP_TIME]
    theta_start = F[F_THETA0] + omega * (t0 - 0.5 * F[F_RAMP])
    x = (t - t0) / T
    if x >= 1.0:
        return rest_parameter(F), 0.0, 0.0
    rate = x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
    area = x * x * x * x * (2.5 + x * (-3.0 + x))
    slope = 30.0 * x * x * (1.0 - x) * (1.0 - x)
    return theta_start + omega * T * (x - area), omega * (1.0 - rate), -omega * slope / T


@njit_leaf
def feed(F, t):
    """Reference parameter (rad), rate (rad/s) and acceleration (rad/s^2) at time t (s)."""
    if F[F_KIND] == FEED_PROFILE:
        return _profile(F, t)
    omega = F[F_OMEGA]
    ramp = F[F_RAMP]
    if ramp > 0.0 and t < ramp:
        x = t / ramp
        rate = x * x * x * (10.0 + x * (-15.0 + 6.0 * x))  # quintic smoothstep of theta_dot
        area = x * x * x * x * (2.5 + x * (-3.0 + x))  # its integral over x
        slope = 30.0 * x * x * (1.0 - x) * (1.0 - x)
        return F[F_THETA0] + omega * ramp * area, omega * rate, omega * slope / ramp
    if F[F_KIND] == FEED_RATE_STOP and t >= F[F_STOP_START]:
        return _stopping(F, t)
    return F[F_THETA0] + omega * (t - 0.5 * ramp), omega, 0.0
