"""Gain switches (baselines/gain_switches.py): hand-counted sequences, a plain-Python twin on
random sequences, and the evaluation's counts for constant gains and for a target changed
mid-run at a known decision."""
import math

import numpy as np
import pytest

from baselines.evaluation import run_suite
from baselines.gain_switches import MOVE_TOLERANCE, moving_decisions, switch_summary
from baselines.policies import make_policy

DT = 0.01  # s, a decision period


def _sequence(steps, base=(2.0, 0.5)):
    """Gains (n, 2) from a base and each decision's change of ln(gain) of the first gain."""
    ln = np.log(np.array(base)) + np.outer(np.cumsum(steps), [1.0, 0.0])
    return np.exp(ln), np.array(base)


def test_a_hand_made_sequence_counts_a_ramp_once_and_a_one_step_change_once():
    # decisions 0-2 constant at the base, 3-5 a ramp, 6-8 constant, 9 one step, 10-11 constant
    steps = [0, 0, 0, 0.01, 0.01, 0.01, 0, 0, 0, -0.2, 0, 0]
    gains, base = _sequence(steps)
    assert list(moving_decisions(gains, base)) == [s != 0 for s in steps]
    out = switch_summary(gains, base, DT)
    assert out["gain_switches"] == 2 and out["gain_first_moved"] is False
    assert out["gain_switch_times_s"] == [3 * DT, 9 * DT]
    assert out["gain_moving_share"] == 4 / 11  # decisions 3, 4, 5, 9 of decisions 1 .. 11


def test_the_first_decision_and_the_ramp_from_the_base_are_no_switch():
    gains, base = _sequence([0.05, 0.05, 0.05, 0, 0, 0.05, 0])  # a ramp to the start, later one step
    out = switch_summary(gains, base, DT)
    assert out["gain_first_moved"] is True and out["gain_switches"] == 1
    assert out["gain_switch_times_s"] == [5 * DT] and out["gain_moving_share"] == 3 / 6
    one = switch_summary(gains[:1], base, DT)  # a run of one decision
    assert (one["gain_switches"], one["gain_moving_share"], one["gain_first_moved"]) == (0, 0.0, True)
    none = switch_summary(np.zeros((0, 2)), base, DT)
    assert (none["gain_switches"], none["gain_switch_times_s"], none["gain_first_moved"]) == (0, [], False)


def test_the_tolerance_is_in_ln_gain_and_a_kept_zero_does_not_move():
    below, above = 0.999 * MOVE_TOLERANCE, 1.001 * MOVE_TOLERANCE
    gains, base = _sequence([0, below, 0, above, 0])
    assert list(moving_decisions(gains, base)) == [False, False, False, True, False]
    zero = np.array([[0.0, 1.0], [0.0, 1.0], [0.5, 1.0], [0.5, 1.0]])  # gamma 0 (an ISMC) kept, then set
    assert list(moving_decisions(zero, np.array([0.0, 1.0]))) == [False, False, True, False]


def _twin(gains, base, dt):
    """The definition in plain Python, one decision at a time."""
    rows = [list(base)] + [list(g) for g in gains]
    moving = []
    for prev, now in zip(rows, rows[1:]):
        moving.append(any(p != q and (p == 0 or q == 0 or abs(math.log(q) - math.log(p)) > MOVE_TOLERANCE)
                          for p, q in zip(prev, now)))
    times = [k * dt for k in range(1, len(moving)) if moving[k] and not moving[k - 1]]
    share = sum(moving[1:]) / (len(moving) - 1) if len(moving) > 1 else 0.0
    return {"gain_switches": len(times), "gain_moving_share": share, "gain_first_moved": bool(moving and moving[0]),
            "gain_switch_times_s": times}


def test_the_counts_are_the_plain_python_twins_on_random_sequences():
    rng = np.random.default_rng(5)
    for _ in range(200):
        n, m = int(rng.integers(0, 30)), int(rng.integers(1, 6))
        # steps of ln(gain): mostly none, some under the tolerance, some over it
        steps = rng.choice([0.0, 0.5 * MOVE_TOLERANCE, 3 * MOVE_TOLERANCE, 0.3], size=(n, m), p=[0.6, 0.1, 0.2, 0.1])
        base = rng.uniform(0.1, 10.0, m)
        gains = base * np.exp(np.cumsum(steps * rng.choice([-1.0, 1.0], size=(n, m)), axis=0))
        out, twin = switch_summary(gains, base, DT), _twin(gains, base, DT)
        assert out["gain_moving_share"] == pytest.approx(twin.pop("gain_moving_share"), rel=1e-12)
        assert {k: out[k] for k in twin} == twin


class TargetChange:
    """Action 0 (the base gains) for the first ``at`` decisions, then ``target`` for every stage."""

    def __init__(self, at, target):
        self.at, self.target, self.calls = at, float(target), 0

    def predict(self, observation, deterministic=True):
        obs = np.asarray(observation)
        self.calls += 1
        return np.full((len(obs), 5), self.target if self.calls > self.at else 0.0, dtype=np.float32), None


def test_constant_gains_never_switch_and_a_target_changed_mid_run_switches_once_then():
    rows, traces = run_suite(make_policy("reference"), "validation", "bench", [0], record=True)
    assert all(r["metrics"]["gain_switches"] == 0 and r["metrics"]["gain_moving_share"] == 0.0 and
               not r["metrics"]["gain_first_moved"] for r in rows)
    assert all(t["gain_switch_times_s"] == [] for t in traces)
    at = 30  # decisions at the base gains, then a target half the box away: a ramp under the rate limit
    named = make_policy("reference")
    named.policy = TargetChange(at, 0.5)
    rows, traces = run_suite(named, "validation", "bench", [0], record=True)
    period = traces[0]["decision_period"]
    for row, trace in zip(rows, traces):
        m = row["metrics"]
        assert m["gain_switches"] == 1 and m["gain_switch_times_s"] == [at * period] == trace["gain_switch_times_s"]
        assert not m["gain_first_moved"] and m["gain_rate"] > 0.0
        ramp = np.flatnonzero(np.any(np.diff(trace["gains"], axis=0) != 0, axis=1)) + 1  # the decisions that moved
        assert len(ramp) > 1 and m["gain_moving_share"] == len(ramp) / (len(trace["gains"]) - 1)
