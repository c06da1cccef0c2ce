"""Bumpless transfer of the ISMC's gains (kernels/controllers.py's law), as a drive switches
parameter sets: at the switch, the integral states are re-initialised so the command does not jump.

Per axis the gain-dependent part of the ISMC command (20), with p_e = p_tilde + gamma eps and
v_e = v_tilde + gamma d/dt eps (MF-ISMC; gamma 0 for the others), is

    U(g; q, d_hat) = ((a + b) tau - 1) / k v_e + a b tau / k p_e + kappa mu sat(sigma / mu) - d_hat,
    sigma = v_e + a p_e + b q;

the rest, tau / k r_dd + r_d / k (and VG-CCC's G_c on the CEE), does not depend on the gains. At
the switch from gains g to g', evaluated at the errors of the last sample (the next sample's
errors differ from them by one sample's motion, the command's usual step):

1. q' keeps the sliding variable's place in the boundary layer: sigma' / mu' = sigma / mu, so
   q' = (sigma mu' / mu - v_e' - a' p_e') / b' (the switching term's sign and saturation hold);
2. d_hat' takes up the rest: d_hat' = d_hat + U(g'; q', d_hat) - U(g; q, d_hat), so U is
   unchanged. d_hat' is kept within the estimate's projection bound D_bar; only when the bound
   cuts it does a residual jump remain (returned). The estimate then adapts from there, as an
   integrator re-initialised by a drive's bumpless transfer does.
Units: mm, mm/s, V.
"""
from numba import njit

from .layout import C_A, C_B, C_DBAR, C_GAMMA, C_KAPPA, C_KIND, C_KNOM, C_MU, C_TAUNOM, CTRL_ISMC, MAX_DELAY, \
    P_CEE_DELAY, S_CEEBUF, S_DHAT, S_EPS, S_EPSD, S_M, S_PERR, S_Q, S_VERR


@njit(cache=True)
def _sat(x):
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)


@njit(cache=True)
def gain_part(pe, ve, q, d_hat, k, tau, a, b, kappa, mu):
    """U(g; q, d_hat) of one axis (V): the gain-dependent part of the ISMC command."""
    sigma = ve + a * pe + b * q
    return ((a + b) * tau - 1.0) / k * ve + a * b * tau / k * pe + kappa * mu * _sat(sigma / mu) - d_hat


@njit(cache=True)
def controller_errors(S, P, ax):
    """The (p_tilde, v_tilde, eps, d/dt eps) of axis ``ax`` the next sample's ISMC reads, as far as
    they are known at the decision boundary: the last sample's tracking errors, and the CEE the
    next sample takes from the board's delay line (the last one it used without a delay)."""
    cee_delay = int(P[P_CEE_DELAY])
    if cee_delay == 0:
        eps = S[S_EPS + ax]
        epsd = S[S_EPSD + ax]
    else:
        j = S_CEEBUF + 4 * ((int(S[S_M]) - cee_delay) % (MAX_DELAY + 1))
        eps = S[j + ax]
        epsd = S[j + 2 + ax]
    return S[S_PERR + ax], S[S_VERR + ax], eps, epsd


@njit(cache=True)
def bumpless_switch(C_old, C_new, S, P):
    """Re-initialise S's q and d_hat (both axes) for the switch from C_old's gains to C_new's;
    returns the largest residual jump of U left by the projection bound (V, 0 when bumpless)."""
    mf = int(C_old[C_KIND]) == CTRL_ISMC
    residual = 0.0
    for ax in range(2):
        ptil, vtil, eps, epsd = controller_errors(S, P, ax)
        k = C_old[C_KNOM + ax]
        tau = C_old[C_TAUNOM + ax]
        g0 = C_old[C_GAMMA] if mf else 0.0
        g1 = C_new[C_GAMMA] if mf else 0.0
        pe0 = ptil + g0 * eps
        ve0 = vtil + g0 * epsd
        pe1 = ptil + g1 * eps
        ve1 = vtil + g1 * epsd
        a0, b0, kap0, mu0 = C_old[C_A + ax], C_old[C_B + ax], C_old[C_KAPPA + ax], C_old[C_MU + ax]
        a1, b1, kap1, mu1 = C_new[C_A + ax], C_new[C_B + ax], C_new[C_KAPPA + ax], C_new[C_MU + ax]
        q = S[S_Q + ax]
        d_hat = S[S_DHAT + ax]
        u_old = gain_part(pe0, ve0, q, d_hat, k, tau, a0, b0, kap0, mu0)
        sigma0 = ve0 + a0 * pe0 + b0 * q
        q_new = (sigma0 * mu1 / mu0 - ve1 - a1 * pe1) / b1
        d_new = d_hat + gain_part(pe1, ve1, q_new, d_hat, k, tau, a1, b1, kap1, mu1) - u_old
        dbar = C_old[C_DBAR]
        d_cut = min(max(d_new, -dbar), dbar)
        residual = max(residual, abs(d_new - d_cut))
        S[S_Q + ax] = q_new
        S[S_DHAT + ax] = d_cut
    return residual


__all__ = ["bumpless_switch", "controller_errors", "gain_part"]
