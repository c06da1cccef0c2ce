"""The environments' per-step bookkeeping, jitted: one call before the loop, one after.

Python-level numpy on arrays of one or a few rows costs microseconds per operation;
the env's step budget is about 100 us, so the action-to-gains map and the reward live
here. The formulas are those of envs/gains.py and envs/task.py (RewardConfig).
"""
import numpy as np
from numba import njit

from .layout import (A_WIN_COUNT, A_WIN_ESTAR_SUM, A_WIN_TRK_SQ, A_WIN_TV_U, S_M, S_M_END, S_STATUS,
                     STATUS_RUNNING, WINDOW_COLUMNS)

R_CONTOUR_SCALE = 0
R_TRACK_WEIGHT = 1
R_TRACK_SCALE = 2
R_CHATTER_WEIGHT = 3
R_CHATTER_SCALE = 4
R_PENALTY = 5

_WINDOW = np.array(WINDOW_COLUMNS, dtype=np.int64)


@njit(cache=True)
def before_step(actions, active, last_action, C, A, gain_cols, gain_src, gain_base, log_span):
    """Clip the actions into last_action (inactive rows keep theirs), write the gains into C,
    zero the window accumulators. Returns False if an action is not finite (nothing changed)."""
    B, n = actions.shape
    for b in range(B):
        for j in range(n):
            x = actions[b, j]
            if not (x - x == 0.0):
                return False
    for b in range(B):
        if active[b]:
            for j in range(n):
                x = actions[b, j]
                last_action[b, j] = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
        for c in range(gain_cols.shape[0]):
            j = gain_src[c]
            C[b, gain_cols[c]] = gain_base[j] * np.exp(log_span * last_action[b, j])
        for c in _WINDOW:
            A[b, c] = 0.0
    return True


@njit(cache=True)
def after_step(S, A, reward_cfg, reward, terminated, truncated):
    """Reward, terminated and truncated of every stage from its window accumulators."""
    for b in range(S.shape[0]):
        term = S[b, S_STATUS] != STATUS_RUNNING
        terminated[b] = term
        truncated[b] = (not term) and S[b, S_M] >= S[b, S_M_END]
        if term:
            reward[b] = -reward_cfg[R_PENALTY]
            continue
        count = max(A[b, A_WIN_COUNT], 1.0)
        r = -(A[b, A_WIN_ESTAR_SUM] / count) / reward_cfg[R_CONTOUR_SCALE]
        r -= reward_cfg[R_TRACK_WEIGHT] * np.sqrt(A[b, A_WIN_TRK_SQ] / (2.0 * count)) / reward_cfg[R_TRACK_SCALE]
        r -= reward_cfg[R_CHATTER_WEIGHT] * (A[b, A_WIN_TV_U] / count) / reward_cfg[R_CHATTER_SCALE]
        reward[b] = max(r, -reward_cfg[R_PENALTY])
