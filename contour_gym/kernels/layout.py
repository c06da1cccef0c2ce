"""Column layout of the flat float64 arrays the closed-loop kernel works on.

Every array has one row per stage, so a batch of stages with different plants,
feeds, controllers and gains is one call. Per-axis quantities take two adjacent
columns (axis 1 at ``X``, axis 2 at ``X + 1``). Units: mm, s, V, rad.

The arrays:
    G  contour rows (see geometry.py)
    GL bounding-circle rows of the contours' pieces (see bounds.py)
    F  feed rows: the reference parameter schedule
    P  plant rows: the true stage, its sensors and its actuator
    C  controller rows: controller kind, nominal model, gains, CEE settings
    S  state rows: everything that evolves sample to sample
    A  accumulator rows: running sums and maxima for the metrics
    rng  uint64 per stage: the state of the position-noise generator
    L  optional log (stage, row, LOG_*), one row every ``log_every`` samples
"""

TAU_S = 1e-4  # sample period (s): the paper's 10 kHz
MAX_DELAY = 8  # longest computation or CEE delay the ring buffers hold (samples of 0.1 ms)
MAX_LOAD_WINDOWS = 8  # intermittent-load windows a plant row holds (sim/loads.py)
MAX_CUT_WINDOWS = 16  # engagement windows of a cutting load a plant row holds (sim/cutting.py)

# ---- feed F: theta_dot ramps from 0 to omega_c by a quintic smoothstep over F_RAMP
# (FEED_RATE; FEED_RATE_STOP then decelerates to rest by the mirrored smoothstep over
# F_STOP_TIME from F_STOP_START), or follows a planned profile along the path (FEED_PROFILE,
# contours/feed.py)
F_OMEGA = 0  # steady parameter rate omega_c (rad/s); a profile's peak rate
F_RAMP = 1  # ramp duration (s); 0 = start at full rate; metrics exclude t < F_RAMP
F_THETA0 = 2  # parameter at t = 0 (rad)
F_KIND = 3  # FEED_RATE or FEED_PROFILE
F_NSEG = 4  # a profile's number of constant-jerk segments
F_PER_RAD = 5  # a profile's theta per mm of sigma (1 / V, rad/mm)
F_SEG0 = 6  # then per segment: t0 (s), sigma0 (mm), v0 (mm/s), a0 (mm/s^2), jerk (mm/s^3)
F_STOP_START = 4  # FEED_RATE_STOP only (a profile's columns 4-5 are its own): the deceleration starts (s)
F_STOP_TIME = 5  # FEED_RATE_STOP only: the deceleration's length (s); theta stays at rest after it
FEED_RATE = 0
FEED_PROFILE = 1
FEED_RATE_STOP = 2
STOP_CHORD_RAD = 1e-4  # the path direction at the end point: the chord over this last piece of theta
SETTLE_COUNTS = 2.0  # a stopping run has settled within this many encoder counts of its end point
SETTLE_BAND_EXACT = 2.0 / 8000.0  # mm: the band with an exact encoder (2 counts of the paper's 8000 counts/mm)
SEG_FIELDS = 5
NF = 6  # the width of a constant-rate row; profile rows are longer (rows are zero-padded)

# ---- plant P
P_K = 0  # DC gain k_i (mm/(V s)), 2 columns
P_TAU = 2  # time constant tau_i (s), 2 columns
P_FPOS = 4  # friction level opposing v > 0 (V), 2 columns
P_FNEG = 6  # friction level opposing v < 0 (V, a magnitude), 2 columns
P_UMAX = 8  # drive saturation (V)
P_DAC_LSB = 9  # DAC step (V); 0 = no command quantization
P_ENC_LSB = 10  # encoder step (mm); 0 = no position quantization
P_NOISE = 11  # position noise std before quantization (mm)
P_DELAY = 12  # computation delay (whole samples, 0..MAX_DELAY)
P_VEL_W = 13  # velocity filter bandwidth (rad/s) on encoder differences; 0 = true velocity
P_DIST_LEVEL = 14  # external disturbance level at the drive input (V), 2 columns
P_DIST_TIME = 16  # time the disturbance steps on (s), 2 columns; 0 = constant
P_DRIVE_W = 18  # current-loop bandwidth of the servo drive (rad/s); 0 = ideal drive
P_CEE_DELAY = 19  # transport delay of the CEE board's estimate to the controller (whole samples, 0..MAX_DELAY)
P_MODE_F = 20  # structural mode frequency (Hz), 2 columns; 0 = rigid table (table = motor)
P_MODE = 22  # mode coefficients, 10 per axis (axis i at P_MODE + 10 i), see config.mode_coefficients:
#            phi11, phi12, phi21, phi22, ga1, ga2, gb1, gb2, omega^2, 2 zeta omega
P_FRIC_RIP = 42  # friction ripple along travel (fraction of the level), 2 columns
P_FRIC_RIP_CPM = 44  # its cycles per mm of motor travel (1 / period), 2 columns
P_FORCE_RIP = 46  # motor force ripple amplitude (V at the drive input), 2 columns
P_FORCE_RIP_CPM = 48  # its cycles per mm of motor travel (1 / period), 2 columns
P_STICK = 50  # stiction above the sliding friction level (fraction), 2 columns
P_LOAD_N = 52  # number of intermittent-load windows (0..MAX_LOAD_WINDOWS)
P_LOAD_WIN = 53  # per window w at P_LOAD_WIN + 4 w: t_on (s), t_off (s), level_x, level_y (V); on for t_on <= t < t_off
P_FRIC_FACTOR = P_LOAD_WIN + 4 * MAX_LOAD_WINDOWS  # friction levels times this from P_FRIC_TIME on (-), 2 columns
P_FRIC_TIME = P_FRIC_FACTOR + 2  # time the friction change acts from (s), 2 columns
# a cutting load (sim/cutting.py): while a window is on, axis i feels -P_CUT_LEVEL_i T_i (V) with T
# the unit tangent r'/|r'| of the reference at the sample: the force opposes the feed
P_CUT_LEVEL = P_FRIC_TIME + 2  # its magnitude at each axis's drive input (V, >= 0), 2 columns
P_CUT_N = P_CUT_LEVEL + 2  # number of engagement windows (0..MAX_CUT_WINDOWS); 0 = no cutting load
P_CUT_WIN = P_CUT_N + 1  # per window w at P_CUT_WIN + 2 w: t_on (s), t_off (s); on for t_on <= t < t_off
# a fixed spindle speed: the level times (max(v_t, 0) / P_CUT_VNOM)^P_CUT_EXP, v_t the motor's velocity
# along T at the sample start; P_CUT_EXP = 0 is a constant level (the kernel skips the power)
P_CUT_EXP = P_CUT_WIN + 2 * MAX_CUT_WINDOWS  # the exponent e = 1 - m_c (-), 0 = constant
P_CUT_VNOM = P_CUT_EXP + 1  # the nominal feed v_nom the level holds at (mm/s, > 0 when e > 0)
NP = P_CUT_VNOM + 1

# ---- controller C
CTRL_ISMC = 0  # ISMC on modified errors: MF-ISMC for gamma > 0, plain ISMC for gamma = 0
CTRL_VG = 1  # plain ISMC plus G_c(s) = Kp + Kd s on the CEE vector (variable-gain CCC)

CEE_NONE = -1  # no estimate (a monitor slot left unused)
CEE_NEWTON = 0
CEE_TANGENT = 1
CEE_KOREN = 2
CEE_OSCULATING = 3

C_KIND = 0
C_KNOM = 1  # nominal k_i (mm/(V s)), 2 columns
C_TAUNOM = 3  # nominal tau_i (s), 2 columns
C_GAMMA = 5  # cross-coupling gain gamma (-)
C_A = 6  # a_i (1/s), 2 columns
C_B = 8  # b_i (1/s), 2 columns
C_KAPPA = 10  # switching gain kappa_i (-), 2 columns
C_MU = 12  # boundary layer mu_i (mm/s), 2 columns
C_C = 14  # adaptation gain c_i, 2 columns; 0 = no disturbance estimate
C_DBAR = 16  # projection bound of the disturbance estimate (V)
C_WEPS = 17  # bandwidth of the CEE derivative filter w_i (rad/s)
C_GCP = 18  # VG-CCC proportional gain (V/mm)
C_GCD = 19  # VG-CCC derivative gain (V s/mm)
C_CEE = 20  # CEE the controller uses (CEE_*)
C_MON_CEE = 21  # CEE evaluated alongside for monitoring only (CEE_*)
C_N = 22  # Newton iterations per sample
C_HESS = 23  # 0: approximate Hessian (11); 1: full Hessian (10)
C_BETA = 24  # Newton step fraction in (0, 1]
C_FILT_W = 25  # low-pass bandwidth on the Newton correction (rad/s); 0 = off
C_WINDOW = 26  # keep theta_hat within +-window of arc length (mm) of the reference point; 0 = off
C_DUAL = 27  # 1: also iterate from the reference parameter and keep the closer end
C_HFLOOR = 28  # floor of the Hessian h (mm^2/rad^2), packed as h_floor_rel * (length / period)^2
C_STEP_MAX = 29  # bound of one Newton step (rad)
C_ERR_LIMIT = 30  # contour error that stops the stage as diverged (mm)
C_WARM_ADVANCE = 31  # Newton warm start theta_hat(m-1) + this * theta_dot tau_s: 1 (the reference's advance) or 0 (Remark 3)
NC = 32

# ---- state S
S_M = 0  # samples taken since reset
S_STATUS = 1  # STATUS_*
S_POS = 2  # true position (mm), 2 columns
S_VEL = 4  # true velocity (mm/s), 2 columns; exactly 0.0 while stuck
S_UBUF = 6  # command ring buffer (V), 2 * (MAX_DELAY + 1) columns, slot j at S_UBUF + 2 j
S_PMEAS_PREV = S_UBUF + 2 * (MAX_DELAY + 1)  # previous measured position (mm), 2 columns
S_VFILT = S_PMEAS_PREV + 2  # filtered velocity estimate (mm/s), 2 columns
S_Q = S_VFILT + 2  # ISMC integral state q_i (mm), 2 columns
S_DHAT = S_Q + 2  # disturbance estimate d_hat_i (V), 2 columns
S_EPS_PREV = S_DHAT + 2  # previous CEE vector (mm), 2 columns
S_EPSD = S_EPS_PREV + 2  # filtered derivative of the CEE vector (mm/s), 2 columns
S_THETA_HAT = S_EPSD + 2  # Newton estimate of theta* (rad)
S_NEWTON_FILT = S_THETA_HAT + 1  # low-pass state of the Newton correction (rad)
S_THETA_HAT_MON = S_NEWTON_FILT + 1  # the monitor CEE's Newton estimate (rad)
S_NEWTON_FILT_MON = S_THETA_HAT_MON + 1
S_THETA_STAR = S_NEWTON_FILT_MON + 1  # parameter of the exact foot point (rad)
S_U = S_THETA_STAR + 1  # last command issued (V), 2 columns
S_EPS = S_U + 2  # last CEE vector the controller used (mm, after the CEE board's delay), 2 columns
S_EPS_MON = S_EPS + 2  # last monitor CEE vector (mm), 2 columns
S_ESTAR = S_EPS_MON + 2  # last exact contour error (mm)
S_PERR = S_ESTAR + 1  # last axis tracking error r - p_meas (mm), 2 columns
S_VERR = S_PERR + 2  # last velocity error (mm/s), 2 columns
S_SIGMA = S_VERR + 2  # last sliding variable (mm/s), 2 columns
S_THETA_REF = S_SIGMA + 2  # last reference parameter (rad)
S_PMEAS = S_THETA_REF + 1  # last measured position (mm), 2 columns
S_M_END = S_PMEAS + 2  # the stage stops (still running) when S_M reaches this; 0 = never
S_TABLE = S_M_END + 1  # true table position (mm), 2 columns; equals S_POS for a rigid table
S_TABLE_VEL = S_TABLE + 2  # true table velocity (mm/s), 2 columns
S_UDRIVE = S_TABLE_VEL + 2  # the drive's output at the sample start (V), 2 columns
S_CEEBUF = S_UDRIVE + 2  # CEE ring buffer, 4 * (MAX_DELAY + 1) columns: slot j holds eps_x, eps_y,
#                          epsd_x, epsd_y at S_CEEBUF + 4 j
S_ESTAR_TRUE = S_CEEBUF + 4 * (MAX_DELAY + 1)  # last exact contour error of the true position (mm)
S_CERT = S_ESTAR_TRUE + 1  # the exact contour error's certificate (kernels/certificate.py): cx, cy (mm), LB (mm), ta, tb (rad)
NS = S_CERT + 5

STATUS_RUNNING = 0
STATUS_DIVERGED = 1  # the exact contour error passed C_ERR_LIMIT
STATUS_NONFINITE = 2  # a state turned non-finite

# ---- accumulators A: the run's (only samples with t >= the feed ramp count) and a window's
# (A_WIN_*: every sample, the ramp included, since the caller last zeroed them)
A_COUNT = 0
A_ESTAR_SUM = 1  # sum of |eps*| (mm)
A_ESTAR_MAX = 2
A_DELTA_SUM = 3  # sum of delta = | |eps| - |eps*| | for the controller's CEE (mm)
A_DELTA_MAX = 4
A_DMON_SUM = 5  # the same for the monitor CEE
A_DMON_MAX = 6
A_TRK_SQ = 7  # sum of squared axis tracking error (mm^2), 2 columns
A_ABSU_SUM = 9  # sum over samples and axes of |u| (V)
A_TV_U = 10  # total variation of u summed over axes (V)
A_WIN_ESTAR_MAX = 11
A_WIN_DELTA_MAX = 12
A_WIN_COUNT = 13
A_WIN_ESTAR_SUM = 14
A_WIN_TRK_SQ = 15  # summed over both axes (mm^2)
A_WIN_ABSU_SUM = 16
A_WIN_TV_U = 17
A_ESTAR_TRUE_SUM = 18  # sum of the exact contour error of the true (table) position (mm)
A_ESTAR_TRUE_MAX = 19
A_TRK_TRUE_SQ = 20  # sum over both axes of the squared true tracking error r - p_table (mm^2)
A_SAT_COUNT = 21  # axis-samples with the command at the rail |u| = u_max
A_UPEAK = 22  # largest |u| (V)
A_WIN_SAT = 23  # the window's axis-samples with the command at the rail |u| = u_max
# a stopping run (FEED_RATE_STOP): from the deceleration's start, on the true (table) position
A_STOP_REST = 24  # the time the reference comes to rest (s); 0 = the run does not stop
A_OVERSHOOT = 25  # largest distance past the end point along the path's direction there (mm; >= 0)
A_SETTLE_OUT = 26  # 1 + the last sample at or after rest outside SETTLE_COUNTS of the end point; 0 = none
NA = 27
WINDOW_COLUMNS = (A_WIN_ESTAR_MAX, A_WIN_DELTA_MAX, A_WIN_COUNT, A_WIN_ESTAR_SUM, A_WIN_TRK_SQ, A_WIN_ABSU_SUM,
                  A_WIN_TV_U, A_WIN_SAT)

# ---- log L
LOG_T = 0
LOG_X = 1  # measured position (mm)
LOG_Y = 2
LOG_XR = 3  # reference position (mm)
LOG_YR = 4
LOG_ESTAR = 5  # exact contour error (mm)
LOG_EPS = 6  # |CEE vector| (mm)
LOG_EPS_MON = 7  # |monitor CEE vector| (mm)
LOG_U1 = 8  # command (V)
LOG_U2 = 9
LOG_THETA_REF = 10
LOG_THETA_HAT = 11
LOG_XT = 12  # true table position (mm)
LOG_YT = 13
LOG_ESTAR_TRUE = 14  # exact contour error of the true position (mm)
NL = 15
