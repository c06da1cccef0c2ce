"""Invariants of the batched closed loop: determinism, chunking, gain changes, stopping, exact error."""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.sim.config import ControllerConfig, FeedConfig, ideal_plant, lab_plant
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec

CIRCLE = contours.make("circle", radius=10.0)
ASTROID = contours.make("astroid", a=40.0)


def spec(contour=CIRCLE, plant=None, seed=0, **ctrl):
    return StageSpec(contour, FeedConfig(omega=math.pi), plant or lab_plant(), ControllerConfig(**ctrl), seed)


def test_same_seed_same_run_and_other_seed_differs_with_noise():
    runs = []
    for seed in (1, 1, 2):
        b = Batch([spec(seed=seed)])
        b.advance(3000)
        runs.append(b.S.copy())
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_serial_parallel_and_chunked_advances_agree_exactly():
    specs = [spec(CIRCLE, seed=3), spec(ASTROID, ideal_plant(), kind="vg-ccc"), spec(ASTROID, seed=5)]
    one = Batch(specs, parallel=False)
    one.advance(4000)
    par = Batch(specs, parallel=True)
    for n in (1, 999, 1500, 1500):
        par.advance(n)
    assert np.array_equal(one.S, par.S) and np.array_equal(one.A, par.A) and np.array_equal(one.rng, par.rng)


def test_a_batch_equals_its_stages_run_alone():
    specs = [spec(CIRCLE, seed=3), spec(ASTROID, ideal_plant(), kind="ismc"), spec(ASTROID, seed=5, gamma=5.0)]
    batch = Batch(specs)
    batch.advance(3000)
    for b, s in enumerate(specs):
        alone = Batch([s])
        alone.advance(3000)
        assert np.array_equal(alone.S[0], batch.S[b]) and np.array_equal(alone.A[0], batch.A[b])


def test_gains_change_between_samples_without_resetting_state():
    b = Batch([spec()])
    b.advance(3000)
    before = b.S[0].copy()
    b.C[0, K.C_GAMMA] = 5.0
    b.C[0, K.C_A:K.C_A + 2] = 40.0
    b.C[0, K.C_MU:K.C_MU + 2] = 0.2
    b.advance(1)
    after = b.S[0]
    # the integral and adaptive states advance from their values, under the new gains:
    # q' = q + tau_s (-b q + mu sat(sigma / mu)), d' = d - tau_s c sigma, with this sample's sigma
    for ax in range(2):
        sigma = after[K.S_SIGMA + ax]
        mu = 0.2
        q_want = before[K.S_Q + ax] + K.TAU_S * (-20.0 * before[K.S_Q + ax] + mu * np.clip(sigma / mu, -1, 1))
        d_want = before[K.S_DHAT + ax] - K.TAU_S * 50.0 * sigma
        assert after[K.S_Q + ax] == pytest.approx(q_want, rel=1e-12, abs=1e-15)
        assert after[K.S_DHAT + ax] == pytest.approx(d_want, rel=1e-12, abs=1e-15)
        assert before[K.S_Q + ax] != 0.0 and before[K.S_DHAT + ax] != 0.0
    assert after[K.S_M] == 3001
    # the new gains are in force: the same start without the change issues another command
    c = Batch([spec()])
    c.advance(3001)
    assert not np.array_equal(c.S[0, K.S_U:K.S_U + 2], after[K.S_U:K.S_U + 2])


def test_a_stage_past_the_error_limit_is_stopped_and_flagged_without_nan():
    b = Batch([spec(error_limit=1e-4), spec()])
    b.advance(6000)
    assert b.status[0] == K.STATUS_DIVERGED and b.status[1] == K.STATUS_RUNNING
    assert b.S[0, K.S_M] < 6000 and b.S[1, K.S_M] == 6000
    assert np.all(np.isfinite(b.S)) and np.all(np.isfinite(b.A))
    assert b.metrics()[0]["diverged"] == 1.0


def test_a_non_finite_state_is_flagged_and_never_stored():
    b = Batch([spec()])
    b.advance(3000)
    good = b.S.copy()
    b.C[0, K.C_A] = np.nan  # bypasses validation on purpose: a broken gain array
    b.advance(100)
    assert b.status[0] == K.STATUS_NONFINITE
    assert np.all(np.isfinite(b.S))
    assert np.array_equal(b.S[0, K.S_POS:K.S_POS + 4], good[0, K.S_POS:K.S_POS + 4])


@pytest.mark.parametrize("name, contour", [
    ("astroid", ASTROID),
    ("lemniscate", contours.make("lemniscate", a=30.0)),
    ("hypocycloid5", contours.make("hypocycloid", r=6.0, n=5)),
    ("spline", contours.make("spline", points=[[0, 0], [20, 5], [30, 25], [10, 35], [-10, 20]])),
])
@pytest.mark.parametrize("plant", ["ideal", "lab", "bench"])
def test_the_loop_exact_error_is_the_global_distance_of_the_measured_and_true_positions(name, contour, plant):
    """At every sample (the certificate skips most searches: kernels/certificate.py), against
    the standalone global search of every point on its own."""
    s = StageSpec(contour, FeedConfig(omega=math.pi), plant, ControllerConfig())
    b = Batch([s])
    log = b.advance(s.feed.n_samples, log_every=1)[0]
    ok = np.isfinite(log[:, K.LOG_T])
    for cols, err in (([K.LOG_X, K.LOG_Y], K.LOG_ESTAR), ([K.LOG_XT, K.LOG_YT], K.LOG_ESTAR_TRUE)):
        want = contour.distance(log[ok][:, cols])
        assert np.max(np.abs(log[ok, err] - want)) < 1e-9


def test_the_start_ramp_is_excluded_from_the_metrics():
    s = spec()
    b = Batch([s])
    b.run()
    expected = s.feed.n_samples - int(round(s.feed.ramp_time / K.TAU_S))
    assert abs(b.A[0, K.A_COUNT] - expected) <= 1


def test_delay_applies_the_command_of_earlier_samples():
    # a plant with delay d sees, at sample m, what the controller issued at m - d: the
    # first d samples see zero, so a stage started with a reference step stays put that long
    for delay in (0, 1, 3):
        plant = ideal_plant(delay_samples=delay, friction_pos=0.0, friction_neg=0.0)
        b = Batch([StageSpec(CIRCLE, FeedConfig(omega=math.pi, ramp_time=0.0), plant, ControllerConfig())])
        moved_at = None
        for m in range(6):
            b.advance(1)
            if moved_at is None and b.S[0, K.S_VEL + 1] != 0.0:
                moved_at = m
        assert moved_at == delay


def test_thread_choice_measures_both_kernels_then_keeps_the_faster_and_probes_the_other():
    from contour_gym.sim.thread_choice import ThreadChoice

    choice = ThreadChoice(probe_every=4)
    seconds = {True: 3.0, False: 1.0}  # the serial kernel is the faster (a busy core)
    picks = []
    for _ in range(12):
        mode = choice.pick()
        picks.append(mode)
        choice.record(mode, seconds[mode], 1)
    assert picks[:2] == [True, False]  # each measured once first
    assert [p for i, p in enumerate(picks, 1) if i > 2 and i % 4 == 0] == [True] * 3  # the probes
    assert all(p is False for i, p in enumerate(picks, 1) if i > 2 and i % 4 != 0)
    seconds = {True: 0.5, False: 1.0}  # the load goes away: the next probe brings the parallel one back
    for _ in range(4):
        mode = choice.pick()
        choice.record(mode, seconds[mode], 1)
    assert [choice.pick() for _ in range(3)] == [True] * 3


def test_automatic_kernel_choice_never_changes_a_run():
    """Auto (thread_choice, switching kernels between calls) gives the serial kernel's run bit for bit."""
    specs = [spec(ASTROID, seed=s) for s in range(6)]
    fixed = Batch(specs, parallel=False)
    auto = Batch(specs)
    auto.thread_choice.probe_every = 2  # switch as often as it can
    for _ in range(12):
        fixed.advance(250)
        auto.advance(250)
    assert auto.thread_choice.chosen[True] > 0 and auto.thread_choice.chosen[False] > 0
    assert np.array_equal(fixed.S, auto.S) and np.array_equal(fixed.A, auto.A)
