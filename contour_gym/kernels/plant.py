"""One axis of the stage over one sample: exact zero-order-hold solution with stick-slip friction.

Axis model, (1)-(2) of the paper with d = -f(u, v) + d_ext:

    dp/dt = v,    dv/dt = -v / tau + (k / tau) (u + d)

Friction (28)-(29): a moving axis feels the constant level that opposes its motion
(f_pos for v > 0, f_neg for v < 0); an axis at rest stays at rest while the drive
input lies in [-f_neg, f_pos]. With u held over the sample the linear part has the
closed form below; a velocity that reaches zero inside the sample stops there, and
the rest of the sample starts from rest (so it may stick, or break away the other
way when the input is beyond the opposite level), never oscillating across zero.
"""
import numpy as np
from numba import njit

from .jit import njit_leaf


@njit(cache=True)
def _free_response(p, v, v_ss, tau, dt, decay):
    """Exact linear response over dt toward the steady velocity v_ss (mm, mm/s); decay = exp(-dt/tau)."""
    p_new = p + v_ss * dt + tau * (v - v_ss) * (1.0 - decay)
    v_new = v_ss + (v - v_ss) * decay
    return p_new, v_new


@njit(cache=True)
def _from_rest(p, u, k, tau, f_pos, f_neg, stick, dt, decay):
    """Response over dt of an axis that starts at rest with drive input u (V); it breaks away
    past the friction level times (1 + stick) (stiction above the sliding level) and then slides."""
    if u > f_pos * (1.0 + stick):
        return _free_response(p, 0.0, k * (u - f_pos), tau, dt, decay)
    if u < -f_neg * (1.0 + stick):
        return _free_response(p, 0.0, k * (u + f_neg), tau, dt, decay)
    return p, 0.0


@njit(cache=True)
def zoh_axis(p, v, u, k, tau, f_pos, f_neg, stick, dt, decay):
    """Advance one axis by dt (s) with the drive input u (V) held; returns (p, v) in mm, mm/s.

    ``decay`` is exp(-dt / tau), passed in so a loop computes it once per call.
    ``u`` is the total drive input (command plus external disturbance); ``f_pos``
    and ``f_neg`` are the friction magnitudes (V) opposing positive and negative
    motion; an axis at rest breaks away only past (1 + ``stick``) times them (stiction
    above the sliding level). The returned velocity is exactly 0.0 while the axis sticks.
    """
    if v == 0.0:
        return _from_rest(p, u, k, tau, f_pos, f_neg, stick, dt, decay)
    if v > 0.0:
        v_ss = k * (u - f_pos)
        if v_ss >= 0.0:
            return _free_response(p, v, v_ss, tau, dt, decay)
    else:
        v_ss = k * (u + f_neg)
        if v_ss <= 0.0:
            return _free_response(p, v, v_ss, tau, dt, decay)
    # heading for zero velocity: v(t) = v_ss + (v - v_ss) exp(-t/tau) = 0 at t_stop
    t_stop = tau * np.log((v - v_ss) / (-v_ss))
    if t_stop >= dt:
        return _free_response(p, v, v_ss, tau, dt, decay)
    # exp(-t_stop / tau) is exactly -v_ss / (v - v_ss)
    p_stop = p + v_ss * t_stop + tau * (v - v_ss) * (1.0 - (-v_ss) / (v - v_ss))
    rest = dt - t_stop
    return _from_rest(p_stop, u, k, tau, f_pos, f_neg, stick, rest, np.exp(-rest / tau))


@njit(cache=True)
def encoder_count(x, lsb):
    """What an incremental encoder of step lsb (mm) reads at x (mm): the count, truncated
    (floor: the counter changes only when a line is crossed), times lsb; lsb = 0 reads x."""
    if lsb > 0.0:
        return np.floor(x / lsb) * lsb
    return x


@njit(cache=True)
def drive_lag(u_drive, u_cmd, decay, mean_gain):
    """The drive's current loop over one sample as a first-order lag (V).

    ``u_drive`` is the lag's output at the sample start, ``u_cmd`` the command held over
    the sample, ``decay`` = exp(-w dt) and ``mean_gain`` = (1 - decay) / (w dt) for the
    bandwidth w (rad/s). Returns (the output's mean over the sample, which is the force the
    mechanics integrates, and the output at the sample end)."""
    gap = u_drive - u_cmd
    return u_cmd + gap * mean_gain, u_cmd + gap * decay


@njit_leaf
def mode_step(y, yd, p0, v0, p1, v1, c, o):
    """The table's position and velocity (mm, mm/s) after one sample of the structural mode.

    y'' = w^2 (p_m - y) + 2 zeta w (v_m - y'), driven by the motor's (p0, v0) at the sample
    start and (p1, v1) at its end, the forcing taken linear in between; ``c[o:o + 10]`` holds
    the ten coefficients of config.mode_coefficients (phi, ga, gb, w^2, 2 zeta w), passed as
    an array and an offset so the loop makes no slice per sample."""
    f0 = c[o + 8] * p0 + c[o + 9] * v0
    f1 = c[o + 8] * p1 + c[o + 9] * v1
    return (c[o] * y + c[o + 1] * yd + c[o + 4] * f0 + c[o + 6] * f1,
            c[o + 2] * y + c[o + 3] * yd + c[o + 5] * f0 + c[o + 7] * f1)


# Taylor coefficients of sin up to z^13: on |z| <= pi/2 the remainder is below 1e-9
_S3 = -1.0 / 6.0
_S5 = 1.0 / 120.0
_S7 = -1.0 / 5040.0
_S9 = 1.0 / 362880.0
_S11 = -1.0 / 39916800.0
_S13 = 1.0 / 6227020800.0


@njit(cache=True)
def ripple_wave(p, cycles_per_mm):
    """sin(2 pi p cycles_per_mm) to 1e-9, with no call into libm (a fifth of its cost in the loop).

    The phase is reduced to a quarter wave, then a degree-13 Taylor polynomial; p in mm. The
    ripples along travel (friction, motor force) are periodic in the motor position."""
    x = p * cycles_per_mm
    x = x - np.floor(x + 0.5)  # [-0.5, 0.5): the same point of the wave
    if x > 0.25:
        x = 0.5 - x  # sin(pi - z) = sin z
    elif x < -0.25:
        x = -0.5 - x
    z = 2.0 * np.pi * x
    z2 = z * z
    return z * (1.0 + z2 * (_S3 + z2 * (_S5 + z2 * (_S7 + z2 * (_S9 + z2 * (_S11 + z2 * _S13))))))
