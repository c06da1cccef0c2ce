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
def _from_rest(p, u, k, tau, f_pos, f_neg, dt, decay):
    """Response over dt of an axis that starts at rest with drive input u (V)."""
    if u > f_pos:
        return _free_response(p, 0.0, k * (u - f_pos), tau, dt, decay)
    if u < -f_neg:
        return _free_response(p, 0.0, k * (u + f_neg), tau, dt, decay)
    return p, 0.0


@njit(cache=True)
def zoh_axis(p, v, u, k, tau, f_pos, f_neg, dt, decay):
    """Advance one axis by dt (s) with the drive input u (V) held; returns (p, v) in mm, mm/s.

    ``decay`` is exp(-dt / tau), passed in so a loop computes it once per call.
    ``u`` is the total drive input (command plus external disturbance); ``f_pos``
    and ``f_neg`` are the friction magnitudes (V) opposing positive and negative
    motion. The returned velocity is exactly 0.0 while the axis sticks.
    """
    if v == 0.0:
        return _from_rest(p, u, k, tau, f_pos, f_neg, dt, decay)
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
    return _from_rest(p_stop, u, k, tau, f_pos, f_neg, rest, np.exp(-rest / tau))
