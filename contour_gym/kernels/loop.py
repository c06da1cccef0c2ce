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
    the motor's force ripple and any external load (a step, on/off windows, a cutting load
    against the reference's direction while the tool is engaged) it drives the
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
from .estimators import cee_dispatch, window_args
from .feed_schedule import feed, rest_parameter
from .geometry import contour_eval, metric_offset
from .jit import njit_leaf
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
def _control_axis(pe, ve, r_d, r_dd, q, d_hat, k, a, b, mu, dbar, c_ve, c_pe, c_rdd, kappa_mu, tau_c,
                  vg, gcp, gcd, epsc, epsdc, umax, dac_lsb):
    """Step 4 for one axis: ISMC (plus G_c for VG-CCC), the rails and the DAC; (u, sigma, q, d_hat)."""
    u, sigma, q_next, d_next = ismc_axis_pre(pe, ve, r_d, r_dd, q, d_hat, k, a, b, mu, dbar,
                                             c_ve, c_pe, c_rdd, kappa_mu, tau_c)
    if vg:
        u += gcp * epsc + gcd * epsdc
    if u > umax:
        u = umax
    elif u < -umax:
        u = -umax
    u = _quantize(u, dac_lsb)
    if u > umax:  # a quantization level just past the rail
        u = umax
    elif u < -umax:
        u = -umax
    return u, sigma, q_next, d_next


@njit_leaf
def _plant_axis(ax, t, ua, pm, vm, yt, vt, ud, P, wd, drive_decay, drive_mean, n_win, fric_change, decay,
                cutting, u_cut):
    """Step 5 for one axis from the command ua (V) that reaches the drive: (p, v, table p, table v,
    drive output) at the sample end (mm, mm/s, V); ``cutting``: the tool is engaged and the cutting
    load u_cut (V) acts."""
    if wd > 0.0:
        ub, ud_new = drive_lag(ud, ua, drive_decay, drive_mean)
    else:
        ub = ua
        ud_new = ua
    uin = ub
    if P[P_FORCE_RIP + ax] > 0.0:  # (skipping a zero term is bit-identical)
        uin += P[P_FORCE_RIP + ax] * ripple_wave(pm, P[P_FORCE_RIP_CPM + ax])
    if t >= P[P_DIST_TIME + ax]:
        uin += P[P_DIST_LEVEL + ax]
    for w in range(n_win):  # intermittent loads: each window on for t_on <= t < t_off
        o = P_LOAD_WIN + 4 * w
        if P[o] <= t < P[o + 1]:
            uin += P[o + 2 + ax]
    if cutting:  # (only while engaged: without a cutting load the sum is today's, bit for bit)
        uin += u_cut
    ripple = 1.0
    if P[P_FRIC_RIP + ax] > 0.0:
        ripple += P[P_FRIC_RIP + ax] * ripple_wave(pm, P[P_FRIC_RIP_CPM + ax])
    f_pos = P[P_FPOS + ax] * ripple
    f_neg = P[P_FNEG + ax] * ripple
    if fric_change and t >= P[P_FRIC_TIME + ax]:
        f_pos = f_pos * P[P_FRIC_FACTOR + ax]
        f_neg = f_neg * P[P_FRIC_FACTOR + ax]
    pm_new, vm_new = zoh_axis(pm, vm, uin, P[P_K + ax], P[P_TAU + ax], f_pos, f_neg, P[P_STICK + ax], TAU_S, decay)
    if P[P_MODE_F + ax] > 0.0:
        yt_new, vt_new = mode_step(yt, vt, pm, vm, pm_new, vm_new, P, P_MODE + 10 * ax)
    else:
        yt_new = pm_new
        vt_new = vm_new
    return pm_new, vm_new, yt_new, vt_new, ud_new


@njit(cache=True)
def advance_stage(n, g, leaves, F, P, C, S, A, rng, b, L, log_every):
    """Advance stage b (rows g, leaves, F, P, C, S, A, L of the batch) by n samples in place."""
    # the contour error is measured against the programmed path of a blended toolpath (the
    # leaves are its): the drawing's path, while the reference and the CEE follow the blend
    g_metric = g[metric_offset(g):]
    cert = S[S_CERT:S_CERT + NCERT]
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
    vg = kind == CTRL_VG
    cee_kind = int(C[C_CEE])
    mon_kind = int(C[C_MON_CEE])
    mon_none = mon_kind == CEE_NONE
    gamma = C[C_GAMMA] if kind == CTRL_ISMC else 0.0
    umax = P[P_UMAX]
    n_log = L.shape[0]
    # the rows' numbers, and the state and the accumulators, are held in local variables over
    # the call: the loop's stores into S, A and L could alias P, C, F and S as far as the
    # compiler knows, so it would read them again at every sample (the state goes back to S
    # at the end, and every sample's ring-buffer slots as they are written)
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
    n_cut = int(P[P_CUT_N])
    cut_level0 = P[P_CUT_LEVEL]
    cut_level1 = P[P_CUT_LEVEL + 1]
    cut_exp = P[P_CUT_EXP]
    cut_vnom = P[P_CUT_VNOM]
    fric_change = P[P_FRIC_FACTOR] != 1.0 or P[P_FRIC_FACTOR + 1] != 1.0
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
    k0 = C[C_KNOM]
    k1 = C[C_KNOM + 1]
    a0 = C[C_A]
    a1 = C[C_A + 1]
    b0 = C[C_B]
    b1 = C[C_B + 1]
    mu0 = C[C_MU]
    mu1 = C[C_MU + 1]
    c_ve0, c_pe0, c_rdd0, kappa_mu0, tau_c0 = ismc_coefficients(
        C[C_KNOM], C[C_TAUNOM], C[C_A], C[C_B], C[C_KAPPA], C[C_MU], C[C_C])
    c_ve1, c_pe1, c_rdd1, kappa_mu1, tau_c1 = ismc_coefficients(
        C[C_KNOM + 1], C[C_TAUNOM + 1], C[C_A + 1], C[C_B + 1], C[C_KAPPA + 1], C[C_MU + 1], C[C_C + 1])
    if S[S_STATUS] != STATUS_RUNNING:
        return
    m_end = S[S_M_END]
    # the state the samples carry
    m = int(S[S_M])
    pos0 = S[S_POS]
    pos1 = S[S_POS + 1]
    vel0 = S[S_VEL]
    vel1 = S[S_VEL + 1]
    table0 = S[S_TABLE]
    table1 = S[S_TABLE + 1]
    tvel0 = S[S_TABLE_VEL]
    tvel1 = S[S_TABLE_VEL + 1]
    udrive0 = S[S_UDRIVE]
    udrive1 = S[S_UDRIVE + 1]
    q0 = S[S_Q]
    q1 = S[S_Q + 1]
    dhat0 = S[S_DHAT]
    dhat1 = S[S_DHAT + 1]
    epsd_s0 = S[S_EPSD]
    epsd_s1 = S[S_EPSD + 1]
    eps_prev0 = S[S_EPS_PREV]
    eps_prev1 = S[S_EPS_PREV + 1]
    pmeas_prev0 = S[S_PMEAS_PREV]
    pmeas_prev1 = S[S_PMEAS_PREV + 1]
    vfilt0 = S[S_VFILT]
    vfilt1 = S[S_VFILT + 1]
    theta_hat = S[S_THETA_HAT]
    newton_filt = S[S_NEWTON_FILT]
    theta_hat_mon = S[S_THETA_HAT_MON]
    newton_filt_mon = S[S_NEWTON_FILT_MON]
    theta_star = S[S_THETA_STAR]
    u_last0 = S[S_U]
    u_last1 = S[S_U + 1]
    # the state only written (the last sample's values)
    eps_s0 = S[S_EPS]
    eps_s1 = S[S_EPS + 1]
    sigma_s0 = S[S_SIGMA]
    sigma_s1 = S[S_SIGMA + 1]
    estar_true_s = S[S_ESTAR_TRUE]
    eps_mon0 = S[S_EPS_MON]
    eps_mon1 = S[S_EPS_MON + 1]
    estar_s = S[S_ESTAR]
    perr_s0 = S[S_PERR]
    perr_s1 = S[S_PERR + 1]
    verr_s0 = S[S_VERR]
    verr_s1 = S[S_VERR + 1]
    theta_ref_s = S[S_THETA_REF]
    pmeas0 = S[S_PMEAS]
    pmeas1 = S[S_PMEAS + 1]
    status = STATUS_RUNNING
    # the accumulators
    win_count = A[A_WIN_COUNT]
    win_estar_sum = A[A_WIN_ESTAR_SUM]
    win_estar_max = A[A_WIN_ESTAR_MAX]
    win_delta_max = A[A_WIN_DELTA_MAX]
    win_trk_sq = A[A_WIN_TRK_SQ]
    win_absu_sum = A[A_WIN_ABSU_SUM]
    win_tv_u = A[A_WIN_TV_U]
    win_sat = A[A_WIN_SAT]
    count = A[A_COUNT]
    estar_sum = A[A_ESTAR_SUM]
    estar_max = A[A_ESTAR_MAX]
    delta_sum = A[A_DELTA_SUM]
    delta_max = A[A_DELTA_MAX]
    dmon_sum = A[A_DMON_SUM]
    dmon_max = A[A_DMON_MAX]
    trk_sq0 = A[A_TRK_SQ]
    trk_sq1 = A[A_TRK_SQ + 1]
    absu_sum = A[A_ABSU_SUM]
    tv_u = A[A_TV_U]
    estar_true_sum = A[A_ESTAR_TRUE_SUM]
    estar_true_max = A[A_ESTAR_TRUE_MAX]
    trk_true_sq = A[A_TRK_TRUE_SQ]
    sat_count = A[A_SAT_COUNT]
    upeak = A[A_UPEAK]
    overshoot = A[A_OVERSHOOT]
    settle_out = A[A_SETTLE_OUT]
    for i in range(n):
        if m_end > 0.0 and m >= m_end:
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
        px = encoder_count(pos0 + nx, enc_lsb)  # the encoder is on the motor
        py = encoder_count(pos1 + ny, enc_lsb)
        if m == 0:
            pmeas_prev0 = px
            pmeas_prev1 = py
        vfx = vfilt0 + alpha_v * ((px - pmeas_prev0) / TAU_S - vfilt0)
        vfy = vfilt1 + alpha_v * ((py - pmeas_prev1) / TAU_S - vfilt1)
        if filtered_velocity:
            vx = vfx
            vy = vfy
        else:
            vx = vel0
            vy = vel1
        # 3. estimates
        win = window_args(window_mm, d1x, d1y, d2x, d2y)
        th_hat, filt, ex, ey, switched = cee_dispatch(
            cee_kind, g, C, px, py, theta_hat, newton_filt, theta, theta_dot, rx, ry, win
        )
        th_mon, filt_mon, mx, my, _ = cee_dispatch(
            mon_kind, g, C, px, py, theta_hat_mon, newton_filt_mon, theta, theta_dot, rx, ry, win
        )
        # the true position lies within a count (plus noise and the table's deflection) of the
        # measured one: one search serves both
        estar, th_star, estar_true, _ = certified_contour_error_pair(
            g_metric, leaves, px, py, table0, table1, theta_star, theta, th_hat, cert
        )
        if m == 0:
            eps_prev0 = ex
            eps_prev1 = ey
        if switched:  # bumpless: a jump to the other branch is not differentiated
            epsd0 = epsd_s0
            epsd1 = epsd_s1
        else:
            epsd0 = epsd_s0 + alpha_eps * ((ex - eps_prev0) / TAU_S - epsd_s0)
            epsd1 = epsd_s1 + alpha_eps * ((ey - eps_prev1) / TAU_S - epsd_s1)
        # the transport delay of the CEE board (Fig. 6) on the way to the controller; the
        # estimation errors below compare each estimate with eps* of the position it was made from
        if cee_delay == 0:
            epsc0 = ex
            epsc1 = ey
            epsdc0 = epsd0
            epsdc1 = epsd1
        else:
            j = S_CEEBUF + 4 * ((m - cee_delay) % nbuf)
            epsc0 = S[j]
            epsc1 = S[j + 1]
            epsdc0 = S[j + 2]
            epsdc1 = S[j + 3]
        # 4. control, per axis
        perr_x = rx - px
        perr_y = ry - py
        verr_x = rdx - vx
        verr_y = rdy - vy
        u_new_0, sig0, q_new0, d_new0 = _control_axis(
            perr_x + gamma * epsc0, verr_x + gamma * epsdc0, rdx, rddx, q0, dhat0, k0, a0, b0, mu0, dbar,
            c_ve0, c_pe0, c_rdd0, kappa_mu0, tau_c0, vg, gcp, gcd, epsc0, epsdc0, umax, dac_lsb)
        u_new_1, sig1, q_new1, d_new1 = _control_axis(
            perr_y + gamma * epsc1, verr_y + gamma * epsdc1, rdy, rddy, q1, dhat1, k1, a1, b1, mu1, dbar,
            c_ve1, c_pe1, c_rdd1, kappa_mu1, tau_c1, vg, gcp, gcd, epsc1, epsdc1, umax, dac_lsb)
        finite = (_is_finite(u_new_0) and _is_finite(q_new0) and _is_finite(sig0)
                  and _is_finite(u_new_1) and _is_finite(q_new1) and _is_finite(sig1))
        # 5. plant, with the command issued `delay` samples ago (an unwritten slot holds the reset value 0)
        if delay == 0:
            ua0 = u_new_0
            ua1 = u_new_1
        else:
            jd = S_UBUF + 2 * ((m - delay) % nbuf)
            ua0 = S[jd]
            ua1 = S[jd + 1]
        # the cutting load while a window is on: against the reference's direction r'/|r'| at theta
        cutting = False
        u_cut0 = 0.0
        u_cut1 = 0.0
        if n_cut > 0:
            for w in range(n_cut):
                o = P_CUT_WIN + 2 * w
                if P[o] <= t < P[o + 1]:
                    cutting = True
                    break
            if cutting:
                speed = np.sqrt(d1x * d1x + d1y * d1y)
                if speed > 0.0:
                    if cut_exp > 0.0:  # a fixed spindle: F ~ v^e, v the motor's along T (where the load acts), held
                        v_t = (vel0 * d1x + vel1 * d1y) / speed
                        scale = (v_t / cut_vnom) ** cut_exp if v_t > 0.0 else 0.0
                        u_cut0 = -(cut_level0 * scale) * (d1x / speed)
                        u_cut1 = -(cut_level1 * scale) * (d1y / speed)
                    else:
                        u_cut0 = -cut_level0 * (d1x / speed)
                        u_cut1 = -cut_level1 * (d1y / speed)
                else:  # no direction (a cusp): no feed force
                    cutting = False
        pm_new0, vm_new0, yt_new0, vt_new0, ud_new0 = _plant_axis(
            0, t, ua0, pos0, vel0, table0, tvel0, udrive0, P, wd, drive_decay, drive_mean, n_win, fric_change, decay0,
            cutting, u_cut0)
        pm_new1, vm_new1, yt_new1, vt_new1, ud_new1 = _plant_axis(
            1, t, ua1, pos1, vel1, table1, tvel1, udrive1, P, wd, drive_decay, drive_mean, n_win, fric_change, decay1,
            cutting, u_cut1)
        finite = (finite and _is_finite(pm_new0) and _is_finite(vm_new0) and _is_finite(yt_new0)
                  and _is_finite(vt_new0) and _is_finite(pm_new1) and _is_finite(vm_new1)
                  and _is_finite(yt_new1) and _is_finite(vt_new1))
        finite = finite and _is_finite(estar) and _is_finite(estar_true) and _is_finite(ex) and _is_finite(ey)
        finite = finite and _is_finite(th_hat)
        # 6. metrics, log, stop
        if finite:
            delta = abs(np.sqrt(ex * ex + ey * ey) - estar)
            trk_x = perr_x * perr_x
            trk_y = perr_y * perr_y
            absu = abs(u_new_0) + abs(u_new_1)
            tv = abs(u_new_0 - u_last0) + abs(u_new_1 - u_last1)
            win_count += 1.0
            win_estar_sum += estar
            win_estar_max = max(win_estar_max, estar)
            win_delta_max = max(win_delta_max, delta)
            win_trk_sq += trk_x + trk_y
            win_absu_sum += absu
            win_tv_u += tv
            sat = (1.0 if abs(u_new_0) >= umax else 0.0) + (1.0 if abs(u_new_1) >= umax else 0.0)
            win_sat += sat
            # the run: after the ramp, and the sample a stage diverges at, even in the ramp, so
            # a run that diverges early never reads as error-free
            if t >= ramp or estar > err_limit:
                count += 1.0
                estar_sum += estar
                estar_max = max(estar_max, estar)
                delta_sum += delta
                delta_max = max(delta_max, delta)
                # no monitor (the default) leaves (mx, my) = (0, 0): |0 - estar| is estar itself
                dmon = estar if mon_none else abs(np.sqrt(mx * mx + my * my) - estar)
                dmon_sum += dmon
                dmon_max = max(dmon_max, dmon)
                trk_sq0 += trk_x
                trk_sq1 += trk_y
                absu_sum += absu
                tv_u += tv
                estar_true_sum += estar_true
                estar_true_max = max(estar_true_max, estar_true)
                tx = rx - table0
                ty = ry - table1
                trk_true_sq += tx * tx + ty * ty
                sat_count += sat
                upeak = max(upeak, abs(u_new_0), abs(u_new_1))
            if stopping and t >= stop_start:  # the stop, on the true (table) position at the sample start
                ox = table0 - x_end
                oy = table1 - y_end
                overshoot = max(overshoot, ox * dir_x + oy * dir_y)
                if t >= t_rest and ox * ox + oy * oy > band2:
                    settle_out = m + 1.0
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
            L[row, LOG_XT] = table0
            L[row, LOG_YT] = table1
            L[row, LOG_ESTAR_TRUE] = estar_true
        if not finite:
            status = STATUS_NONFINITE
            break
        # the ring buffers, read back `delay` samples on
        slot = m % nbuf
        S[S_UBUF + 2 * slot] = u_new_0
        S[S_UBUF + 2 * slot + 1] = u_new_1
        jc = S_CEEBUF + 4 * slot
        S[jc] = ex
        S[jc + 1] = ey
        S[jc + 2] = epsd0
        S[jc + 3] = epsd1
        pos0 = pm_new0
        pos1 = pm_new1
        vel0 = vm_new0
        vel1 = vm_new1
        table0 = yt_new0
        table1 = yt_new1
        tvel0 = vt_new0
        tvel1 = vt_new1
        udrive0 = ud_new0
        udrive1 = ud_new1
        eps_s0 = epsc0
        eps_s1 = epsc1
        q0 = q_new0
        q1 = q_new1
        dhat0 = d_new0
        dhat1 = d_new1
        sigma_s0 = sig0
        sigma_s1 = sig1
        epsd_s0 = epsd0
        epsd_s1 = epsd1
        vfilt0 = vfx
        vfilt1 = vfy
        pmeas_prev0 = px
        pmeas_prev1 = py
        theta_hat = th_hat
        newton_filt = filt
        theta_hat_mon = th_mon
        newton_filt_mon = filt_mon
        theta_star = th_star
        estar_true_s = estar_true
        eps_prev0 = ex
        eps_prev1 = ey
        eps_mon0 = mx
        eps_mon1 = my
        estar_s = estar
        u_last0 = u_new_0
        u_last1 = u_new_1
        perr_s0 = perr_x
        perr_s1 = perr_y
        verr_s0 = verr_x
        verr_s1 = verr_y
        theta_ref_s = theta
        pmeas0 = px
        pmeas1 = py
        m += 1
        if estar > err_limit:
            status = STATUS_DIVERGED
            break
    S[S_M] = m
    S[S_STATUS] = status
    S[S_POS] = pos0
    S[S_POS + 1] = pos1
    S[S_VEL] = vel0
    S[S_VEL + 1] = vel1
    S[S_TABLE] = table0
    S[S_TABLE + 1] = table1
    S[S_TABLE_VEL] = tvel0
    S[S_TABLE_VEL + 1] = tvel1
    S[S_UDRIVE] = udrive0
    S[S_UDRIVE + 1] = udrive1
    S[S_EPS] = eps_s0
    S[S_EPS + 1] = eps_s1
    S[S_Q] = q0
    S[S_Q + 1] = q1
    S[S_DHAT] = dhat0
    S[S_DHAT + 1] = dhat1
    S[S_SIGMA] = sigma_s0
    S[S_SIGMA + 1] = sigma_s1
    S[S_EPSD] = epsd_s0
    S[S_EPSD + 1] = epsd_s1
    S[S_VFILT] = vfilt0
    S[S_VFILT + 1] = vfilt1
    S[S_PMEAS_PREV] = pmeas_prev0
    S[S_PMEAS_PREV + 1] = pmeas_prev1
    S[S_THETA_HAT] = theta_hat
    S[S_NEWTON_FILT] = newton_filt
    S[S_THETA_HAT_MON] = theta_hat_mon
    S[S_NEWTON_FILT_MON] = newton_filt_mon
    S[S_THETA_STAR] = theta_star
    S[S_ESTAR_TRUE] = estar_true_s
    S[S_EPS_PREV] = eps_prev0
    S[S_EPS_PREV + 1] = eps_prev1
    S[S_EPS_MON] = eps_mon0
    S[S_EPS_MON + 1] = eps_mon1
    S[S_ESTAR] = estar_s
    S[S_U] = u_last0
    S[S_U + 1] = u_last1
    S[S_PERR] = perr_s0
    S[S_PERR + 1] = perr_s1
    S[S_VERR] = verr_s0
    S[S_VERR + 1] = verr_s1
    S[S_THETA_REF] = theta_ref_s
    S[S_PMEAS] = pmeas0
    S[S_PMEAS + 1] = pmeas1
    A[A_WIN_COUNT] = win_count
    A[A_WIN_ESTAR_SUM] = win_estar_sum
    A[A_WIN_ESTAR_MAX] = win_estar_max
    A[A_WIN_DELTA_MAX] = win_delta_max
    A[A_WIN_TRK_SQ] = win_trk_sq
    A[A_WIN_ABSU_SUM] = win_absu_sum
    A[A_WIN_TV_U] = win_tv_u
    A[A_WIN_SAT] = win_sat
    A[A_COUNT] = count
    A[A_ESTAR_SUM] = estar_sum
    A[A_ESTAR_MAX] = estar_max
    A[A_DELTA_SUM] = delta_sum
    A[A_DELTA_MAX] = delta_max
    A[A_DMON_SUM] = dmon_sum
    A[A_DMON_MAX] = dmon_max
    A[A_TRK_SQ] = trk_sq0
    A[A_TRK_SQ + 1] = trk_sq1
    A[A_ABSU_SUM] = absu_sum
    A[A_TV_U] = tv_u
    A[A_ESTAR_TRUE_SUM] = estar_true_sum
    A[A_ESTAR_TRUE_MAX] = estar_true_max
    A[A_TRK_TRUE_SQ] = trk_true_sq
    A[A_SAT_COUNT] = sat_count
    A[A_UPEAK] = upeak
    A[A_OVERSHOOT] = overshoot
    A[A_SETTLE_OUT] = settle_out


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
