"""A run that ends with a stop (FeedConfig.stop_time): the schedule, and its overshoot and settling
time against an analytic closed loop.

The analytic case: a frictionless ideal plant (the controller's own model), exact encoder,
true velocity, no DAC, no adaptation (c = 0), plain ISMC. With u of (20) the axis error
p_e = r - p obeys, whatever the reference, inside the boundary layer (sat(sigma/mu) = sigma/mu):

    p_e' = -a p_e - b q + sigma,   q' = -b q + sigma,   sigma' = -(k kappa / tau) sigma

(sigma = v_e + a p_e + b q, (22)-(23)). A stage that starts at rest e0 off the reference
along x carries p_e(t) = e0 h(t), h from the three exponentials above, and after the
reference comes to rest at its end point its distance from it is |p_e|: the settle time is
the last sample with |p_e| over the 2-count band, less the rest time.
"""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.kernels import layout as K
from contour_gym.kernels.feed_schedule import feed
from contour_gym.sim.batch import Batch, StageSpec
from contour_gym.sim.config import ControllerConfig, FeedConfig, PlantConfig, bench_plant, ideal_plant
from contour_gym.sim.feasibility import feed_schedule
from contour_gym.sim.metrics import report_metrics

TAU_S = K.TAU_S
CIRCLE = contours.make("circle", radius=10.0)


def test_the_stop_schedule_comes_to_rest_at_the_end_of_the_passes():
    f = FeedConfig(omega=math.pi, ramp_time=0.2, revolutions=0.75, stop_time=0.3, dwell_time=0.1, theta0=0.4)
    row = f.pack()
    assert row[K.F_KIND] == K.FEED_RATE_STOP
    end = f.theta0 + 2.0 * math.pi * f.revolutions
    assert f.rest_time == pytest.approx(f.stop_start + f.stop_time, abs=1e-15)
    assert f.duration == pytest.approx(f.rest_time + f.dwell_time, abs=1e-15)
    t = np.arange(f.n_samples + 1) * TAU_S
    kernel = np.array([feed(row, x) for x in t])
    # the kernel and the vectorised schedule of the feasibility screen agree
    np.testing.assert_allclose(kernel, np.column_stack(feed_schedule(f, t)), rtol=0, atol=1e-12)
    theta, rate, acc = kernel.T
    at_rest = t >= f.rest_time
    np.testing.assert_allclose(theta[at_rest], end, rtol=0, atol=1e-12)
    assert np.max(np.abs(rate[at_rest])) < 1e-12 and np.max(np.abs(acc[at_rest])) < 1e-12  # x = 1 up to rounding
    # full rate up to the deceleration, then monotone down to rest, continuous
    full = (t >= f.ramp_time) & (t < f.stop_start)
    assert np.all(rate[full] == f.omega)
    decel = (t >= f.stop_start) & ~at_rest
    assert np.all(np.diff(rate[decel]) <= 0.0) and np.max(np.abs(np.diff(rate))) < f.omega * 2e-3
    # theta is the integral of theta_dot, theta_dot of theta_ddot (trapezoid on the sample grid)
    np.testing.assert_allclose(theta - theta[0], np.concatenate([[0], np.cumsum(0.5 * (rate[1:] + rate[:-1]))]) * TAU_S,
                               atol=1e-7)  # the trapezoid errs by 2.5e-8 rad here
    np.testing.assert_allclose(rate, np.concatenate([[0], np.cumsum(0.5 * (acc[1:] + acc[:-1]))]) * TAU_S, atol=1e-6)
    # without a stop the row is the constant-rate one of before
    plain = FeedConfig(omega=math.pi, ramp_time=0.2, revolutions=0.75, theta0=0.4)
    assert plain.pack()[K.F_KIND] == K.FEED_RATE and plain.duration == pytest.approx(0.1 + 1.5, abs=1e-15)
    with pytest.raises(ValueError, match=r"stop_time = 0.5: .* stop_time must be in \(0, 0.3\] s"):
        FeedConfig(omega=math.pi, ramp_time=0.2, revolutions=0.125, stop_time=0.5)


def _analytic_error(t, e0, a, b, lam):
    """p_e(t) of the module docstring from p_e = -e0, q = 0, sigma = -a e0 (at rest, e0 off)."""
    M = np.array([[-a, -b, 1.0], [0.0, -b, 1.0], [0.0, 0.0, -lam]])
    w, V = np.linalg.eig(M)
    c = np.linalg.solve(V, np.array([-e0, 0.0, -a * e0]))
    return np.real((V[0] * c) @ np.exp(np.outer(w, t)))


def test_the_settle_time_against_the_analytic_closed_loop():
    a, b, kappa, mu = 4.0, 10.0, 4.0, 0.125
    e0 = 0.02  # mm: sigma(0) = a e0 = 0.08 mm/s, inside the boundary layer mu
    plant = ideal_plant(friction_pos=(0.0, 0.0), friction_neg=(0.0, 0.0), encoder_counts_per_mm=0.0, dac_bits=0)
    ctrl = ControllerConfig(kind="ismc", a=a, b=b, kappa=kappa, mu=mu, c=0.0)
    f = FeedConfig(omega=math.pi, ramp_time=0.1, revolutions=0.25, stop_time=0.1, dwell_time=1.0)
    batch = Batch([StageSpec(CIRCLE, feed=f, plant=plant, controller=ctrl)], parallel=False)
    batch.S[0, K.S_POS] += e0  # at rest, e0 off the start point along x
    batch.S[0, K.S_TABLE] += e0
    log = batch.run(log_every=1)[0]
    m = batch.metrics()[0]
    t = log[:, K.LOG_T]
    lam = plant.k[0] * kappa / plant.tau[0]
    h = _analytic_error(t, e0, a, b, lam)
    # the kernel's x error follows the analytic one (discrete control at 10 kHz: within 0.5 % of e0)
    x_err = log[:, K.LOG_XR] - log[:, K.LOG_XT]
    assert np.max(np.abs(x_err - h)) < 5e-3 * e0
    band = K.SETTLE_BAND_EXACT
    assert band == K.SETTLE_COUNTS / PlantConfig().encoder_counts_per_mm  # 2 counts of the default encoder
    outside = np.flatnonzero((t >= f.rest_time) & (np.abs(h) > band))
    want = (outside[-1] + 1) * TAU_S - f.rest_time
    assert want > 0.2  # a real settling: |p_e| starts well outside the band at rest
    assert m["settled"] == 1.0
    # a 0.5 % error in the slow mode moves the crossing by 0.005 / a s
    assert m["settle_time"] == pytest.approx(want, abs=0.005 / a + TAU_S)
    # the error is across the path at the end (the circle ends heading +y): no overshoot along it
    assert m["stop_overshoot"] < 1e-6
    assert report_metrics(m)["settle_time_s"] == m["settle_time"]


def test_a_slow_stop_does_not_overshoot_and_a_bench_stop_settles_in_finite_time():
    exact = ideal_plant(encoder_counts_per_mm=0.0)
    slow = FeedConfig(omega=math.pi, stop_time=1.0, dwell_time=0.3)
    quick = FeedConfig(omega=math.pi, stop_time=0.2, dwell_time=1.0)
    specs = [StageSpec(CIRCLE, feed=slow, plant=exact), StageSpec(CIRCLE, feed=quick, plant=bench_plant()),
             StageSpec(CIRCLE, feed=FeedConfig(omega=math.pi), plant=exact)]
    batch = Batch(specs, parallel=False)
    batch.run()
    m_slow, m_bench, m_plain = batch.metrics()
    assert m_slow["stop_overshoot"] < 1e-6 and m_slow["settled"] == 1.0
    assert 0.0 <= m_slow["settle_time"] < 0.05
    assert m_bench["settled"] == 1.0 and 0.0 < m_bench["settle_time"] < quick.dwell_time
    assert m_bench["stop_overshoot"] >= 0.0
    # no stop, no stop metrics
    assert "stop_overshoot" not in m_plain and "settle_time_s" not in report_metrics(m_plain)


def test_a_stage_still_outside_the_band_at_the_end_has_not_settled():
    """A dwell too short to settle: settled 0 and the settle time is the whole dwell (a lower bound)."""
    f = FeedConfig(omega=math.pi, stop_time=0.05, dwell_time=0.02)
    batch = Batch([StageSpec(CIRCLE, feed=f, plant=bench_plant())], parallel=False)
    batch.run()
    m = batch.metrics()[0]
    assert m["settled"] == 0.0
    assert m["settle_time"] == pytest.approx(f.n_samples * TAU_S - f.rest_time, abs=1e-12)
