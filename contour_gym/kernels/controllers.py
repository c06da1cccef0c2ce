"""Jitted per-axis integral sliding mode control (20)-(23) with the adaptive disturbance estimate.

For axis i, with errors p_e, v_e (mm, mm/s) and the reference's first and second
time derivatives r_d, r_dd (mm/s, mm/s^2):

    sigma = v_e + a p_e + b q                                              (22)
    u     = ((a + b) tau - 1) / k v_e + a b tau / k p_e + tau / k r_dd
            + r_d / k + kappa mu sat(sigma / mu) - d_hat                   (20), (24)
    dq/dt = -b q + mu sat(sigma / mu)                                      (23)
    dd_hat/dt = -c sigma, projected onto |d_hat| <= D_bar                  (reconstruction of (25))

MF-ISMC passes the modified errors p_e = p_tilde + gamma eps_i and
v_e = v_tilde + gamma d/dt eps_i of (15)-(16); plain ISMC and VG-CCC pass the axis
errors. k and tau are the controller's nominal model, not the plant's. q and
d_hat advance by forward Euler over one sample, after u is formed.
"""
from numba import njit

from .layout import TAU_S


@njit(cache=True)
def sat(x):
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x


@njit(cache=True)
def ismc_axis(p_e, v_e, r_d, r_dd, q, d_hat, k, tau, a, b, kappa, mu, c, d_bar):
    """One sample of ISMC for one axis; returns (u, sigma, q_next, d_hat_next) in V, mm/s, mm, V."""
    sigma = v_e + a * p_e + b * q
    s = sat(sigma / mu)
    u = (((a + b) * tau - 1.0) / k) * v_e + (a * b * tau / k) * p_e + (tau / k) * r_dd + r_d / k
    u += kappa * mu * s - d_hat
    q_next = q + TAU_S * (-b * q + mu * s)
    d_next = d_hat - TAU_S * c * sigma
    if d_next > d_bar:
        d_next = d_bar
    elif d_next < -d_bar:
        d_next = -d_bar
    return u, sigma, q_next, d_next


@njit(cache=True)
def ismc_coefficients(k, tau, a, b, kappa, mu, c):
    """The products and quotients of ismc_axis that depend on the gains alone, formed once per
    call of the loop (the gains hold over it): (((a + b) tau - 1) / k, a b tau / k, tau / k,
    kappa mu, tau_s c), each grouped exactly as ismc_axis groups it."""
    return ((a + b) * tau - 1.0) / k, a * b * tau / k, tau / k, kappa * mu, TAU_S * c


@njit(cache=True)
def ismc_axis_pre(p_e, v_e, r_d, r_dd, q, d_hat, k, a, b, mu, d_bar, c_ve, c_pe, c_rdd, kappa_mu, tau_c):
    """ismc_axis with the coefficients of ismc_coefficients: the same operations in the same
    order, so bit for bit the same (u, sigma, q_next, d_hat_next)."""
    sigma = v_e + a * p_e + b * q
    s = sat(sigma / mu)
    u = c_ve * v_e + c_pe * p_e + c_rdd * r_dd + r_d / k
    u += kappa_mu * s - d_hat
    q_next = q + TAU_S * (-b * q + mu * s)
    d_next = d_hat - tau_c * sigma
    if d_next > d_bar:
        d_next = d_bar
    elif d_next < -d_bar:
        d_next = -d_bar
    return u, sigma, q_next, d_next
