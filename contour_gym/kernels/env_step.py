"""The environments' per-step bookkeeping, jitted: one call before the loop, one after, or
the whole step in one call (step_stages: before_step, the loop, after_step, the observation
and the window's figures).

Python-level numpy on arrays of one or a few rows costs microseconds per operation, and so
does each call into numba (about 1 us, plus about 0.07 us per array argument); the single
env's step budget is about 50 us, so the action-to-gains map, the gain-rate limit, the
reward and the step's info figures live here, in one call. The formulas are those of envs/gains.py, envs/action.py (ActionConfig packs the action row
AC_*) and envs/reward.py (RewardConfig packs the reward row R_*; reward_terms is its
plain-Python twin).
"""
import numpy as np
from numba import njit

from .layout import (A_WIN_ABSU_SUM, A_WIN_COUNT, A_WIN_DELTA_MAX, A_WIN_ESTAR_MAX, A_WIN_ESTAR_SUM, A_WIN_SAT,
                     A_WIN_TRK_SQ, A_WIN_TV_U, C_A, C_B, C_GAMMA, C_KAPPA, C_MU, S_M, S_M_END, S_STATUS,
                     STATUS_RUNNING, WINDOW_COLUMNS)
from .loop import advance_stage
from .observe import observe

# the reward row (envs/reward.RewardConfig.row)
R_CONTOUR_SCALE = 0
R_TRACK_WEIGHT = 1
R_TRACK_SCALE = 2
R_CHATTER_WEIGHT = 3
R_CHATTER_SCALE = 4
R_SAT_WEIGHT = 5
R_LAG_TOLERANCE = 6
R_LAG_WEIGHT = 7
R_LAG_SCALE = 8
R_RATE_WEIGHT = 9
R_RATE_SCALE = 10
R_STEP_COST_MAX = 11
NR = 12

# the action row (envs/action.ActionConfig.packed): what before_step needs of the action's
# parameterisation, packed once per task. Units: action units, ln(gain).
AC_LOG_SPAN = 0  # ln(gain_span): ln(gain) per unit of action
AC_MAX_MOVE = 1  # the gain-rate limit in action units per decision (gain_rate_limit / ln(gain_span))
AC_INCREMENT = 2  # 1.0: increment mode (the action moves the gains); 0.0: target mode
AC_HOLD_BAND = 3  # increment mode's band around 0 that holds a gain (action units)
AC_DEADBAND = 4  # target mode's deadband (action units); 0 with a gain line, which applies it to its coordinate
AC_N_COLUMNS = 5  # how many columns of C the tuned gains set
AC_COLUMNS = 6  # then per column c: its column of C at AC_COLUMNS + 2 c, the action entry feeding it at + 1
AC_FIELDS = 2  # entries per column


def action_row_size(n_columns: int) -> int:
    """The length of an action row that sets ``n_columns`` columns of C."""
    return AC_COLUMNS + AC_FIELDS * n_columns


_WINDOW = np.array(WINDOW_COLUMNS, dtype=np.int64)

# the info row (one per stage) step_stages writes: the window's figures in the order of
# WINDOW_INFO_KEYS (envs/task.ContouringTask.window_info is their plain-Python twin), then the
# gains in force in the order of GAIN_INFO_KEYS
WINDOW_INFO_KEYS = ("window_contour_error_ave", "window_contour_error_max", "window_estimation_error_max",
                    "window_tracking_rms", "window_effort", "window_chatter", "window_saturation_fraction",
                    "window_lag_rms", "gain_change")
GAIN_INFO_KEYS = ("gamma", "a", "b", "kappa", "mu")
I_GAINS = len(WINDOW_INFO_KEYS)
NI = I_GAINS + len(GAIN_INFO_KEYS)


@njit(cache=True)
def before_step(actions, active, preset, last_action, C, A, action_row, gain_base, gain_change):
    """Clip the actions, move each active row's gains by at most max_move (action units
    per decision: the gain-rate limit over log(span)), write the gains into C, zero the
    window accumulators. ``last_action`` holds where the gains are, in action units;
    ``action_row`` is the task's packed action parameters (AC_*: log_span, max_move, the mode,
    hold_band, target_deadband and the columns of C each action entry sets); ``gain_base``
    the gains of the zero action, one per tuned gain (the gain map's centre).

    Target mode (AC_INCREMENT 0): the gains head for the action, unless it lies within
    target_deadband (action units) of where they are: then they hold. Increment mode: the
    action asks for a move; an entry within hold_band of 0 holds its gain exactly, and
    beyond it the move grows linearly to max_move at +-1, the gains staying in the box.
    gain_change[b] gets the sum over tuned gains of |change of log gain| this decision (0 for
    an inactive row). A row with ``preset[b]`` (its episode's first decision, when the env
    presets the gains) takes the clipped action as its gains at once, at no rate cost: the
    drive is configured before the program starts, at rest. Returns False if an action is not
    finite (nothing changed)."""
    log_span = action_row[AC_LOG_SPAN]
    max_move = action_row[AC_MAX_MOVE]
    increment = action_row[AC_INCREMENT] != 0.0
    hold_band = action_row[AC_HOLD_BAND]
    target_deadband = action_row[AC_DEADBAND]
    n_columns = int(action_row[AC_N_COLUMNS])
    B, n = actions.shape
    for b in range(B):
        for j in range(n):
            x = actions[b, j]
            if not (x - x == 0.0):
                return False
    for b in range(B):
        moved = 0.0
        if active[b]:
            for j in range(n):
                x = actions[b, j]
                x = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
                if preset[b]:
                    last_action[b, j] = x
                    continue
                if increment:
                    excess = abs(x) - hold_band
                    step = 0.0 if excess <= 0.0 else max_move * excess / (1.0 - hold_band)
                    step = step if x > 0.0 else -step
                    target = last_action[b, j] + step
                    target = -1.0 if target < -1.0 else (1.0 if target > 1.0 else target)
                    step = target - last_action[b, j]
                else:
                    step = x - last_action[b, j]
                    if abs(step) <= target_deadband:
                        step = 0.0
                    step = -max_move if step < -max_move else (max_move if step > max_move else step)
                last_action[b, j] += step
                moved += abs(step)
        gain_change[b] = moved * log_span
        for c in range(n_columns):
            k = AC_COLUMNS + AC_FIELDS * c
            j = int(action_row[k + 1])
            C[b, int(action_row[k])] = gain_base[j] * np.exp(log_span * last_action[b, j])
        for c in _WINDOW:
            A[b, c] = 0.0
    return True


@njit(cache=True)
def step_cost(A, gain_change, cfg):
    """One row's cost of a finished window (positive), clipped to the worst per-step cost."""
    count = max(A[A_WIN_COUNT], 1.0)
    cost = (A[A_WIN_ESTAR_SUM] / count) / cfg[R_CONTOUR_SCALE]
    cost += cfg[R_TRACK_WEIGHT] * np.sqrt(A[A_WIN_TRK_SQ] / (2.0 * count)) / cfg[R_TRACK_SCALE]
    cost += cfg[R_CHATTER_WEIGHT] * (A[A_WIN_TV_U] / (2.0 * count)) / cfg[R_CHATTER_SCALE]
    cost += cfg[R_SAT_WEIGHT] * A[A_WIN_SAT] / (2.0 * count)
    lag = np.sqrt(A[A_WIN_TRK_SQ] / count)
    cost += cfg[R_LAG_WEIGHT] * max(lag - cfg[R_LAG_TOLERANCE], 0.0) / cfg[R_LAG_SCALE]
    cost += cfg[R_RATE_WEIGHT] * gain_change / cfg[R_RATE_SCALE]
    return min(cost, cfg[R_STEP_COST_MAX])


@njit(cache=True)
def after_step(S, A, cfg, gain_change, steps_taken, episode_steps, reward, terminated, truncated):
    """Reward, terminated and truncated of every stage from its window accumulators.

    A stage that stopped (diverged or non-finite) in its step n of N (steps_taken,
    episode_steps) is charged the worst per-step cost for its N - n + 1 steps left, this
    one included, plus one: every step of a finishing continuation costs at most that, so
    none returns less."""
    for b in range(S.shape[0]):
        term = S[b, S_STATUS] != STATUS_RUNNING
        terminated[b] = term
        truncated[b] = (not term) and S[b, S_M] >= S[b, S_M_END]
        if term:
            left = max(episode_steps[b] - steps_taken[b] + 1, 1)
            reward[b] = -cfg[R_STEP_COST_MAX] * (left + 1.0)
        else:
            reward[b] = -step_cost(A[b], gain_change[b], cfg)


@njit(cache=True)
def window_row(A, gain_change, C, out):
    """One stage's info row (WINDOW_INFO_KEYS, then GAIN_INFO_KEYS; mm, V, ln gain and the gains'
    own units) from its accumulators A, its gain change and its controller row C."""
    count = max(A[A_WIN_COUNT], 1.0)
    trk = A[A_WIN_TRK_SQ]
    out[0] = A[A_WIN_ESTAR_SUM] / count
    out[1] = A[A_WIN_ESTAR_MAX]
    out[2] = A[A_WIN_DELTA_MAX]
    out[3] = np.sqrt(trk / (2.0 * count))
    out[4] = A[A_WIN_ABSU_SUM] / (2.0 * count)
    out[5] = A[A_WIN_TV_U] / (2.0 * count)  # mean |du| per axis-sample (V)
    out[6] = A[A_WIN_SAT] / (2.0 * count)
    out[7] = np.sqrt(trk / count)  # RMS of |r - p| (mm)
    out[8] = gain_change
    out[I_GAINS] = C[C_GAMMA]
    out[I_GAINS + 1] = C[C_A]
    out[I_GAINS + 2] = C[C_B]
    out[I_GAINS + 3] = C[C_KAPPA]
    out[I_GAINS + 4] = C[C_MU]


@njit(cache=True)
def window_rows(A, gain_change, C, info):
    """window_row of every stage of the batch."""
    for b in range(A.shape[0]):
        window_row(A[b], gain_change[b], C[b], info[b])


@njit(cache=True)
def step_stages(actions, active, preset, last_action, action_row, gain_base, gain_change,
                n, G, GL, F, P, C, S, A, rng, L, log_every,
                reward_cfg, steps, episode_steps, reward, terminated, truncated,
                preview_dt, n_preview, tuned_gain_index, obs, info):
    """One decision of every stage on the calling thread, in one call: before_step, n samples of
    each active stage (an inactive one is not advanced, as the loop skips a parked stage), one
    more step counted for each active stage, after_step, observe, and each stage's info row
    (window_rows). The arguments are those of the five, in that order. Returns False, with
    nothing changed, if an action is not finite."""
    if not before_step(actions, active, preset, last_action, C, A, action_row, gain_base, gain_change):
        return False
    for b in range(G.shape[0]):
        if active[b]:
            advance_stage(n, G[b], GL[b], F[b], P[b], C[b], S[b], A[b], rng, b, L[b], log_every)
            steps[b] += 1
    after_step(S, A, reward_cfg, gain_change, steps, episode_steps, reward, terminated, truncated)
    observe(G, F, S, A, preview_dt, n_preview, last_action, tuned_gain_index, obs)
    window_rows(A, gain_change, C, info)
    return True
