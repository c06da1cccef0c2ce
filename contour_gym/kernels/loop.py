"""The closed loop: advance a batch of stages by n samples of tau_s = 0.1 ms.

One sample m of one stage, at t = m tau_s, in this order (twin.py repeats it; the
step-by-step specification is docs/kernel.md):

 1. reference: theta, theta_dot, theta_ddot from the feed; r, r', r'' at theta;
    r_d = r' theta_dot, r_dd = r'' theta_dot^2 + r' theta_ddot;
 2. measurement: p_meas = the motor encoder's count (truncated) of the motor position
    plus interpolation noise; the velocity the controller sees is the motor's true one,
    or a filtered difference of p_meas (P_VEL_W > 0);
 3. the controller's CEE and the monitor CEE from p_meas; the exact contour error
    eps* of p_meas and of the true table position; the filtered derivative of the CEE
    vector (held when the Newton CEE switches branch); the CEE's transport delay;
 4. per axis ISMC on modified (MF) or plain errors, plus G_c on the CEE for VG-CCC;
    saturation to +-u_max and DAC quantization;
 5. the command issued P_DELAY samples earlier passes the drive's current loop; with
    the motor's force ripple and any external load (a step, on/off windows) it drives the
    exact zero-order-hold step of each motor (friction levels rippling along travel, times
    the friction change's factor from its time on); the table follows the motor through
    its structural mode;
 6. metrics accumulate when t >= the feed ramp (and, in a stopping run, the true
    position's overshoot past the end point and its settling); a stage whose eps* passes
    C_ERR_LIMIT, or whose new state is non-finite, stops and is flagged
    (a non-finite state is never stored).
"""
import numpy as np
from numba import njit, prange

from .controllers import ismc_axis_pre, ismc_coefficients
from .certificate import NCERT, certified_contour_error_pair
from .estimators import cee_dispatch, window_parameter
from .feed_schedule import feed, rest_parameter
from .geometry import contour_eval, metric_offset
from .layout import *  # noqa: F403 - the column names are the vocabulary of this module
from .plant import drive_lag, encoder_count, mode_step, ripple_wave, zoh_axis
from .rng import normal_pair

@njit(cache=True)
def _quantize(x, lsb):
    if lsb > 0.0:
        return np.floor(x / lsb + 0.5) * lsb
    return x


@njit(cache=True)
def _is_finite(x):
    return x - x == 0.0


@njit(cache=True)
def advance_stage(n, g, leaves, F, P, C, S, A, rng, b, L, log_every):
    """Advance stage b (rows g, leaves, F, P, C, S, A, L of the batch) by n samples in place."""
    # the contour error is measured against the programmed path of a blended toolpath (the
    # leaves are its): the drawing's path, while the reference and the CEE follow the blend
    g_metric = g[metric_offset(g):]
    alpha_v = 1.0 - np.exp(-P[P_VEL_W] * TAU_S)
    alpha_eps = 1.0 - np.exp(-C[C_WEPS] * TAU_S)
    decay0 = np.exp(-TAU_S / P[P_TAU])
    decay1 = np.exp(-TAU_S / P[P_TAU + 1])
    delay = int(P[P_DELAY])
    cee_delay = int(P[P_CEE_DELAY])
    nbuf = MAX_DELAY + 1
    wd = P[P_DRIVE_W]
    drive_decay = np.exp(-wd * TAU_S) if wd > 0.0 else 0.0
    drive_mean = (1.0 - drive_decay) / (wd * TAU_S) if wd > 0.0 else 0.0
    kind = int(C[C_KIND])
    cee_kind = int(C[C_CEE])
    mon_kind = int(C[C_MON_CEE])
    gamma = C[C_GAMMA] if kind == CTRL_ISMC else 0.0
    umax = P[P_UMAX]
    n_log = L.shape[0]
    # the rows' numbers, read once: the loop's stores into S, A and L could alias P, C and F as
    # far as the compiler knows, so it would read them again at every sample, and the quotients
    # of the gains below would be divided out again at every sample
    noise = P[P_NOISE]
    enc_lsb = P[P_ENC_LSB]
    filtered_velocity = P[P_VEL_W] > 0.0
    dac_lsb = P[P_DAC_LSB]
    window_mm = C[C_WINDOW]
    gcp = C[C_GCP]
    gcd = C[C_GCD]
    dbar = C[C_DBAR]
    err_limit = C[C_ERR_LIMIT]
    ramp = F[F_RAMP]
    n_win = int(P[P_LOAD_N])
    fric_factor = np.empty(2)
    fric_time = np.empty(2)
    for ax in range(2):
        fric_factor[ax] = P[P_FRIC_FACTOR + ax]
        fric_time[ax] = P[P_FRIC_TIME + ax]
    fric_change = fric_factor[0] != 1.0 or fric_factor[1] != 1.0
    # a stopping run scores the true position against its end point r(theta_rest), past it along
    # the path's direction there (the chord of the last STOP_CHORD_RAD: finite at a cusp too)
    stopping = F[F_KIND] == FEED_RATE_STOP
    stop_start = 0.0
    t_rest = 0.0
    x_end = 0.0
    y_end = 0.0
    dir_x = 0.0
    dir_y = 0.0
    band2 = 0.0
    if stopping:
        stop_start = F[F_STOP_START]
        t_rest = stop_start + F[F_STOP_TIME]
        th_end = rest_parameter(F)
        x_end, y_end, _, _, _, _ = contour_eval(g, th_end)
        x_before, y_before, _, _, _, _ = contour_eval(g, th_end - STOP_CHORD_RAD)
        cx = x_end - x_before
        cy = y_end - y_before
        chord = np.sqrt(cx * cx + cy * cy)
        if chord > 0.0:
            dir_x = cx / chord
            dir_y = cy / chord
        band = SETTLE_COUNTS * P[P_ENC_LSB] if P[P_ENC_LSB] > 0.0 else SETTLE_BAND_EXACT
        band2 = band * band
        A[A_STOP_REST] = t_rest
    k_nom = np.empty(2)
    a_g = np.empty(2)
    b_g = np.empty(2)
    mu_g = np.empty(2)
    c_ve = np.empty(2)
    c_pe = np.empty(2)
    c_rdd = np.empty(2)
    kappa_mu = np.empty(2)
    tau_c = np.empty(2)
    for ax in range(2):
        k_nom[ax] = C[C_KNOM + ax]
        a_g[ax] = C[C_A + ax]
        b_g[ax] = C[C_B + ax]
        mu_g[ax] = C[C_MU + ax]
        c_ve[ax], c_pe[ax], c_rdd[ax], kappa_mu[ax], tau_c[ax] = ismc_coefficients(
            C[C_KNOM + ax], C[C_TAUNOM + ax], C[C_A + ax], C[C_B + ax], C[C_KAPPA + ax], C[C_MU + ax], C[C_C + ax]
        )
    pe = np.empty(2)
    ve = np.empty(2)
    epsd = np.empty(2)
    u_new = np.empty(2)
    q_new = np.empty(2)
    d_new = np.empty(2)
    sig = np.empty(2)
    epsc = np.empty(2)
    epsdc = np.empty(2)
    pm_new = np.empty(2)
    vm_new = np.empty(2)
    yt_new = np.empty(2)
    vt_new = np.empty(2)
    ud_new = np.empty(2)
    for i in range(n):
        if S[S_STATUS] != STATUS_RUNNING:
            break
        m = int(S[S_M])
        if S[S_M_END] > 0.0 and m >= S[S_M_END]:
            break
        t = m * TAU_S
        # 1. reference
        theta, theta_dot, theta_ddot = feed(F, t)
        rx, ry, d1x, d1y, d2x, d2y = contour_eval(g, theta)
        rdx = d1x * theta_dot
        rdy = d1y * theta_dot
        rddx = d2x * theta_dot * theta_dot + d1x * theta_ddot
        rddy = d2y * theta_dot * theta_dot + d1y * theta_ddot
        # 2. measurement
        nx = 0.0
        ny = 0.0
        if noise > 0.0:
            zx, zy = normal_pair(rng, b)
            nx = noise * zx
            ny = noise * zy
        px = encoder_count(S[S_POS] + nx, enc_lsb)  # the encoder is on the motor
        py = encoder_count(S[S_POS + 1] + ny, enc_lsb)
        if m == 0:
            S[S_PMEAS_PREV] = px
            S[S_PMEAS_PREV + 1] = py
        vfx = S[S_VFILT] + alpha_v * ((px - S[S_PMEAS_PREV]) / TAU_S - S[S_VFILT])
        vfy = S[S_VFILT + 1] + alpha_v * ((py - S[S_PMEAS_PREV + 1]) / TAU_S - S[S_VFILT + 1])
        if filtered_velocity:
            vx = vfx
            vy = vfy
        else:
            vx = S[S_VEL]
            vy = S[S_VEL + 1]
        # 3. estimates
        win = window_parameter(window_mm, d1x, d1y, d2x, d2y)
        th_hat, filt, ex, ey, switched = cee_dispatch(
            cee_kind, g, C, px, py, S[S_THETA_HAT], S[S_NEWTON_FILT], theta, theta_dot, rx, ry, win
        )
        th_mon, filt_mon, mx, my, _ = cee_dispatch(
            mon_kind, g, C, px, py, S[S_THETA_HAT_MON], S[S_NEWTON_FILT_MON], theta, theta_dot, rx, ry, win
        )
        # the true position lies within a count (plus noise and the table's deflection) of the
        # measured one: one search serves both
        estar, th_star, estar_true, _ = certified_contour_error_pair(
            g_metric, leaves, px, py, S[S_TABLE], S[S_TABLE + 1], S[S_THETA_STAR], theta, th_hat,
            S[S_CERT:S_CERT + NCERT]
        )
        if m == 0:
            S[S_EPS_PREV] = ex
            S[S_EPS_PREV + 1] = ey
        if switched:  # bumpless: a jump to the other branch is not differentiated
            epsd[0] = S[S_EPSD]
            epsd[1] = S[S_EPSD + 1]
        else:
            epsd[0] = S[S_EPSD] + alpha_eps * ((ex - S[S_EPS_PREV]) / TAU_S - S[S_EPSD])
            epsd[1] = S[S_EPSD + 1] + alpha_eps * ((ey - S[S_EPS_PREV + 1]) / TAU_S - S[S_EPSD + 1])
        # the transport delay of the CEE board (Fig. 6) on the way to the controller; the
        # estimation errors below compare each estimate with eps* of the position it was made from
        if cee_delay == 0:
            epsc[0] = ex
            epsc[1] = ey
            epsdc[0] = epsd[0]
            epsdc[1] = epsd[1]
        else:
            j = S_CEEBUF + 4 * ((m - cee_delay) % nbuf)
            epsc[0] = S[j]
            epsc[1] = S[j + 1]
            epsdc[0] = S[j + 2]
            epsdc[1] = S[j + 3]
        # 4. control, per axis
        perr_x = rx - px
        perr_y = ry - py
        verr_x = rdx - vx
        verr_y = rdy - vy
        pe[0] = perr_x + gamma * epsc[0]
        pe[1] = perr_y + gamma * epsc[1]
        ve[0] = verr_x + gamma * epsdc[0]
        ve[1] = verr_y + gamma * epsdc[1]
        finite = True
        for ax in range(2):
            r_d = rdx if ax == 0 else rdy
            r_dd = rddx if ax == 0 else rddy
            u, sigma, q_next, d_next = ismc_axis_pre(
                pe[ax], ve[ax], r_d, r_dd, S[S_Q + ax], S[S_DHAT + ax], k_nom[ax], a_g[ax], b_g[ax], mu_g[ax], dbar,
                c_ve[ax], c_pe[ax], c_rdd[ax], kappa_mu[ax], tau_c[ax],
            )
            if kind == CTRL_VG:
                u += gcp * epsc[ax] + gcd * epsdc[ax]
            if u > umax:
                u = umax
            elif u < -umax:
                u = -umax
            u = _quantize(u, dac_lsb)
            if u > umax:  # a quantization level just past the rail
                u = umax
            elif u < -umax:
                u = -umax
            finite = finite and _is_finite(u) and _is_finite(q_next) and _is_finite(sigma)
            u_new[ax] = u
            q_new[ax] = q_next
            d_new[ax] = d_next
            sig[ax] = sigma
        # 5. plant, with the command issued `delay` samples ago
        for ax in range(2):
            if delay == 0:
                ua = u_new[ax]
            else:
                ua = S[S_UBUF + 2 * ((m - delay) % nbuf) + ax]  # an unwritten slot holds the reset value 0
            if wd > 0.0:
                ub, ud_new[ax] = drive_lag(S[S_UDRIVE + ax], ua, drive_decay, drive_mean)
            else:
                ub = ua
                ud_new[ax] = ua
            pm = S[S_POS + ax]
            uin = ub
            if P[P_FORCE_RIP + ax] > 0.0:  # (skipping a zero term is bit-identical)
                uin += P[P_FORCE_RIP + ax] * ripple_wave(pm, P[P_FORCE_RIP_CPM + ax])
            if t >= P[P_DIST_TIME + ax]:
                uin += P[P_DIST_LEVEL + ax]
            for w in range(n_win):  # intermittent loads: each window on for t_on <= t < t_off
                o = P_LOAD_WIN + 4 * w
                if P[o] <= t < P[o + 1]:
                    uin += P[o + 2 + ax]
            ripple = 1.0
            if P[P_FRIC_RIP + ax] > 0.0:
                ripple += P[P_FRIC_RIP + ax] * ripple_wave(pm, P[P_FRIC_RIP_CPM + ax])
            f_pos = P[P_FPOS + ax] * ripple
            f_neg = P[P_FNEG + ax] * ripple
            if fric_change and t >= fric_time[ax]:
                f_pos = f_pos * fric_factor[ax]
                f_neg = f_neg * fric_factor[ax]
            pm_new[ax], vm_new[ax] = zoh_axis(pm, S[S_VEL + ax], uin, P[P_K + ax], P[P_TAU + ax],
                                              f_pos, f_neg, P[P_STICK + ax], TAU_S,
                                              decay0 if ax == 0 else decay1)
            if P[P_MODE_F + ax] > 0.0:
                yt_new[ax], vt_new[ax] = mode_step(S[S_TABLE + ax], S[S_TABLE_VEL + ax], pm, S[S_VEL + ax],
                                                   pm_new[ax], vm_new[ax], P, P_MODE + 10 * ax)
            else:
                yt_new[ax] = pm_new[ax]
                vt_new[ax] = vm_new[ax]
            finite = finite and _is_finite(pm_new[ax]) and _is_finite(vm_new[ax])
            finite = finite and _is_finite(yt_new[ax]) and _is_finite(vt_new[ax])
        u_new_0 = u_new[0]
        u_new_1 = u_new[1]
        finite = finite and _is_finite(estar) and _is_finite(estar_true) and _is_finite(ex) and _is_finite(ey)
        finite = finite and _is_finite(th_hat)
        # 6. metrics, log, stop
        if finite:
            delta = abs(np.sqrt(ex * ex + ey * ey) - estar)
            trk_x = perr_x * perr_x
            trk_y = perr_y * perr_y
            absu = abs(u_new_0) + abs(u_new_1)
            tv = abs(u_new_0 - S[S_U]) + abs(u_new_1 - S[S_U + 1])
            A[A_WIN_COUNT] += 1.0
            A[A_WIN_ESTAR_SUM] += estar
            A[A_WIN_ESTAR_MAX] = max(A[A_WIN_ESTAR_MAX], estar)
            A[A_WIN_DELTA_MAX] = max(A[A_WIN_DELTA_MAX], delta)
            A[A_WIN_TRK_SQ] += trk_x + trk_y
            A[A_WIN_ABSU_SUM] += absu
            A[A_WIN_TV_U] += tv
            sat = (1.0 if abs(u_new_0) >= umax else 0.0) + (1.0 if abs(u_new_1) >= umax else 0.0)
            A[A_WIN_SAT] += sat
            # the run: after the ramp, and the sample a stage diverges at, even in the ramp, so
            # a run that diverges early never reads as error-free
            if t >= ramp or estar > err_limit:
                A[A_COUNT] += 1.0
                A[A_ESTAR_SUM] += estar
                A[A_ESTAR_MAX] = max(A[A_ESTAR_MAX], estar)
                A[A_DELTA_SUM] += delta
                A[A_DELTA_MAX] = max(A[A_DELTA_MAX], delta)
                dmon = abs(np.sqrt(mx * mx + my * my) - estar)
                A[A_DMON_SUM] += dmon
                A[A_DMON_MAX] = max(A[A_DMON_MAX], dmon)
                A[A_TRK_SQ] += trk_x
                A[A_TRK_SQ + 1] += trk_y
                A[A_ABSU_SUM] += absu
                A[A_TV_U] += tv
                A[A_ESTAR_TRUE_SUM] += estar_true
                A[A_ESTAR_TRUE_MAX] = max(A[A_ESTAR_TRUE_MAX], estar_true)
                tx = rx - S[S_TABLE]
                ty = ry - S[S_TABLE + 1]
                A[A_TRK_TRUE_SQ] += tx * tx + ty * ty
                A[A_SAT_COUNT] += sat
                A[A_UPEAK] = max(A[A_UPEAK], abs(u_new_0), abs(u_new_1))
            if stopping and t >= stop_start:  # the stop, on the true (table) position at the sample start
                ox = S[S_TABLE] - x_end
                oy = S[S_TABLE + 1] - y_end
                A[A_OVERSHOOT] = max(A[A_OVERSHOOT], ox * dir_x + oy * dir_y)
                if t >= t_rest and ox * ox + oy * oy > band2:
                    A[A_SETTLE_OUT] = m + 1.0
        if log_every > 0 and i % log_every == 0 and i // log_every < n_log:
            row = i // log_every
            L[row, LOG_T] = t
            L[row, LOG_X] = px
            L[row, LOG_Y] = py
            L[row, LOG_XR] = rx
            L[row, LOG_YR] = ry
            L[row, LOG_ESTAR] = estar
            L[row, LOG_EPS] = np.sqrt(ex * ex + ey * ey)
            L[row, LOG_EPS_MON] = np.sqrt(mx * mx + my * my)
            L[row, LOG_U1] = u_new_0
            L[row, LOG_U2] = u_new_1
            L[row, LOG_THETA_REF] = theta
            L[row, LOG_THETA_HAT] = th_hat
            L[row, LOG_XT] = S[S_TABLE]
            L[row, LOG_YT] = S[S_TABLE + 1]
            L[row, LOG_ESTAR_TRUE] = estar_true
        if not finite:
            S[S_STATUS] = STATUS_NONFINITE
            break
        slot = m % nbuf
        for ax in range(2):
            S[S_UBUF + 2 * slot + ax] = u_new[ax]
            S[S_CEEBUF + 4 * slot + ax] = ex if ax == 0 else ey
            S[S_CEEBUF + 4 * slot + 2 + ax] = epsd[ax]
            S[S_POS + ax] = pm_new[ax]
            S[S_VEL + ax] = vm_new[ax]
            S[S_TABLE + ax] = yt_new[ax]
            S[S_TABLE_VEL + ax] = vt_new[ax]
            S[S_UDRIVE + ax] = ud_new[ax]
            S[S_EPS + ax] = epsc[ax]
            S[S_Q + ax] = q_new[ax]
            S[S_DHAT + ax] = d_new[ax]
            S[S_SIGMA + ax] = sig[ax]
            S[S_EPSD + ax] = epsd[ax]
        S[S_VFILT] = vfx
        S[S_VFILT + 1] = vfy
        S[S_PMEAS_PREV] = px
        S[S_PMEAS_PREV + 1] = py
        S[S_THETA_HAT] = th_hat
        S[S_NEWTON_FILT] = filt
        S[S_THETA_HAT_MON] = th_mon
        S[S_NEWTON_FILT_MON] = filt_mon
        S[S_THETA_STAR] = th_star
        S[S_ESTAR_TRUE] = estar_true
        S[S_EPS_PREV] = ex
        S[S_EPS_PREV + 1] = ey
        S[S_EPS_MON] = mx
        S[S_EPS_MON + 1] = my
        S[S_ESTAR] = estar
        S[S_U] = u_new_0
        S[S_U + 1] = u_new_1
        S[S_PERR] = perr_x
        S[S_PERR + 1] = perr_y
        S[S_VERR] = verr_x
        S[S_VERR + 1] = verr_y
        S[S_THETA_REF] = theta
        S[S_PMEAS] = px
        S[S_PMEAS + 1] = py
        S[S_M] = m + 1
        if estar > err_limit:
            S[S_STATUS] = STATUS_DIVERGED
            break


@njit(cache=True)
def advance_serial(n, G, GL, F, P, C, S, A, rng, L, log_every):
    """Advance every stage of the batch by n samples on the calling thread."""
    for b in range(G.shape[0]):
        advance_stage(n, G[b], GL[b], F[b], P[b], C[b], S[b], A[b], rng, b, L[b], log_every)


@njit(cache=True, parallel=True)
def advance_parallel(n, G, GL, F, P, C, S, A, rng, L, log_every):
    """Advance every stage of the batch by n samples, stages spread over the cores."""
    for b in prange(G.shape[0]):
        advance_stage(n, G[b], GL[b], F[b], P[b], C[b], S[b], A[b], rng, b, L[b], log_every)
