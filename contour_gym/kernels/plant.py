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


@njit(cache=True)
def mode_step(y, yd, p0, v0, p1, v1, c):
    """The table's position and velocity (mm, mm/s) after one sample of the structural mode.

    y'' = w^2 (p_m - y) + 2 zeta w (v_m - y'), driven by the motor's (p0, v0) at the sample
    start and (p1, v1) at its end, the forcing taken linear in between; ``c`` holds the
    ten coefficients of config.mode_coefficients (phi, ga, gb, w^2, 2 zeta w)."""
    f0 = c[8] * p0 + c[9] * v0
    f1 = c[8] * p1 + c[9] * v1
    return (c[0] * y + c[1] * yd + c[4] * f0 + c[6] * f1,
            c[2] * y + c[3] * yd + c[5] * f0 + c[7] * f1)
