"""The reference's schedule: theta (rad), theta_dot (rad/s) and theta_ddot (rad/s^2) at time t (s),
from a constant feed with its quintic start ramp or a planned profile of constant-jerk segments
(contours/feed.py plans them)."""
from .jit import njit_leaf
from .layout import F_KIND, F_NSEG, F_OMEGA, F_PER_RAD, F_RAMP, F_SEG0, F_THETA0, FEED_PROFILE, SEG_FIELDS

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
    return F[F_THETA0] + omega * (t - 0.5 * ramp), omega, 0.0
