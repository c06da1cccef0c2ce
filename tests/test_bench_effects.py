"""The bench effects against independent truths: the encoder counter against a hand-worked
sequence, the drive's current loop and the structural mode against their analytic transfer
functions, stiction against its break-away level, and the true-position metrics."""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.sim.config import ControllerConfig, FeedConfig, bench_plant, ideal_plant
from contour_gym.sim.discretize import expm, mode_coefficients
from contour_gym.kernels.layout import TAU_S
from contour_gym.kernels.plant import drive_lag, encoder_count, mode_step, zoh_axis
from contour_gym.sim.batch import Batch, StageSpec

LSB = 1.0 / 8000.0  # mm per count


def test_encoder_truncates_to_the_count_like_a_counter():
    # worked by hand in counts of 0.125 um: a counter changes only when a line is crossed,
    # so 0.9 counts reads 0, -0.1 counts reads -1, exactly 3 counts reads 3
    for counts, want in [(0.0, 0), (0.4, 0), (0.9, 0), (1.0, 1), (2.999, 2), (3.0, 3), (-0.1, -1), (-1.0, -1),
                         (-1.5, -2), (80000.0, 80000), (80000.7, 80000)]:
        assert encoder_count(counts * LSB, LSB) == pytest.approx(want * LSB, abs=1e-15), counts
    assert encoder_count(0.123456, 0.0) == 0.123456  # no encoder: the exact position


def test_expm_against_the_closed_form_rotation():
    a = np.array([[0.0, 2.0], [-2.0, 0.0]])
    want = np.array([[math.cos(2.0), math.sin(2.0)], [-math.sin(2.0), math.cos(2.0)]])
    assert np.allclose(expm(a), want, atol=1e-13)


def _steady_response(step, inputs, n_settle):
    out = np.array([step(x) for x in inputs])
    return out[n_settle:]


def _fit_phasor(t, y, w):
    """Least-squares amplitude and phase of y = A sin(w t + phi) + c."""
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    (s, c, _), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(s, c)  # A e^{j phi} as (A cos phi) + j (A sin phi)


@pytest.mark.parametrize("f_hz", [20.0, 150.0, 400.0, 1000.0])
def test_drive_lag_matches_its_transfer_function(f_hz):
    """The drive's sampled output against the exact zero-order-hold equivalent of 1/(1 + s/wd)
    (to 1e-9) and against the continuous 1/(1 + jw/wd) in magnitude (within 2 % below 1 kHz)."""
    wd = 2500.0
    e = math.exp(-wd * TAU_S)
    g = (1.0 - e) / (wd * TAU_S)
    w = 2.0 * math.pi * f_hz
    n = int(round(0.2 / TAU_S))
    m = np.arange(n)
    u = np.sin(w * m * TAU_S)
    y = np.empty(n)
    state = 0.0
    for i in range(n):
        _, state = drive_lag(state, u[i], e, g)
        y[i] = state  # output at the end of sample i
    settle = n // 2
    t_end = (m[settle:] + 1) * TAU_S
    got = _fit_phasor(t_end, y[settle:], w)
    z = np.exp(1j * w * TAU_S)
    h_zoh = (1.0 - e) / (z - e) * z  # y at the end of sample i from u held over sample i
    # the input phasor is referenced to the sample start: y(t_end) responds to sin(w (t_end - tau_s))
    want = h_zoh * np.exp(-1j * w * TAU_S)
    assert abs(got - want) < 1e-9
    h_cont = 1.0 / (1.0 + 1j * w / wd)
    assert abs(got) == pytest.approx(abs(h_cont), rel=0.02)


@pytest.mark.parametrize("f_hz", [30.0, 180.0, 200.0, 220.0, 600.0])
def test_structural_mode_matches_its_transfer_function(f_hz):
    """The table's response to a sinusoidal motor motion against the analytic
    Y/P = (2 zeta wn s + wn^2) / (s^2 + 2 zeta wn s + wn^2). The step takes the forcing linear
    over a sample (exact for a ramp); on a sine that interpolation errs by at most (w tau_s)^2 / 8
    of the amplitude, the bound used here (0.04 % at 30 Hz, 1.8 % at 600 Hz)."""
    fn, zeta = 200.0, 0.05
    c = mode_coefficients(fn, zeta, TAU_S)
    wn = 2.0 * math.pi * fn
    w = 2.0 * math.pi * f_hz
    n = int(round(1.0 / TAU_S))
    t = np.arange(n + 1) * TAU_S
    p = np.sin(w * t)
    v = w * np.cos(w * t)
    y = np.empty(n + 1)
    y[0], yd = 0.0, 0.0
    for i in range(n):
        y[i + 1], yd = mode_step(y[i], yd, p[i], v[i], p[i + 1], v[i + 1], c, 0)
    settle = n // 2  # 0.5 s: the mode (time constant 1/(zeta wn) = 16 ms) has settled
    got = _fit_phasor(t[settle:], y[settle:], w)
    s = 1j * w
    want = (2 * zeta * wn * s + wn * wn) / (s * s + 2 * zeta * wn * s + wn * wn)
    assert abs(got - want) < ((w * TAU_S) ** 2 / 8.0 + 1e-4) * abs(want)


def test_rigid_table_follows_the_motor_exactly():
    spec = StageSpec(contours.make("circle", radius=10.0), FeedConfig(omega=math.pi), ideal_plant())
    batch = Batch([spec])
    batch.run()
    m = batch.metrics()[0]
    # without a mode the true contour error differs from the measured one by the encoder only
    assert abs(m["contour_error_true_ave"] - m["contour_error_ave"]) < LSB


def test_stiction_holds_an_axis_until_the_break_away_level():
    k, tau, f = 28.2, 0.11, 0.84
    d = math.exp(-TAU_S / tau)
    # 1.1 x the sliding level: an axis with 20 % stiction stays stuck, one without breaks away
    assert zoh_axis(0.0, 0.0, 1.1 * f, k, tau, f, f, 0.2, TAU_S, d) == (0.0, 0.0)
    p, v = zoh_axis(0.0, 0.0, 1.1 * f, k, tau, f, f, 0.0, TAU_S, d)
    assert v > 0.0
    # past the break-away level it slides against the sliding level, as a free response to u - f
    p1, v1 = zoh_axis(0.0, 0.0, 1.3 * f, k, tau, f, f, 0.2, TAU_S, d)
    p2, v2 = zoh_axis(0.0, 0.0, 1.3 * f - f, k, tau, 0.0, 0.0, 0.0, TAU_S, d)
    assert (p1, v1) == pytest.approx((p2, v2), rel=1e-12)


def test_a_structural_mode_shows_in_the_true_contour_error_only():
    """The encoder is on the motor: a lightly damped table mode, excited by the command,
    adds vibration to the true (table) contour error and not to the measured one."""
    curve = contours.make("astroid", a=20.0)
    rigid = ideal_plant(encoder_counts_per_mm=0.0)
    modal = rigid.replace(mode_frequency=(60.0, 60.0), mode_damping=(0.02, 0.02))
    batch = Batch([StageSpec(curve, FeedConfig(omega=math.pi), p, ControllerConfig()) for p in (rigid, modal)])
    batch.run()
    m_rigid, m_modal = batch.metrics()
    assert m_rigid["contour_error_true_ave"] == pytest.approx(m_rigid["contour_error_ave"], rel=1e-9)
    assert m_modal["contour_error_ave"] == pytest.approx(m_rigid["contour_error_ave"], rel=1e-9)
    assert m_modal["contour_error_true_ave"] > 2.0 * m_modal["contour_error_ave"]


def test_smoothness_metrics_against_the_log():
    """chatter, saturation_fraction and u_peak recomputed from a full-rate log of the command."""
    spec = StageSpec(contours.make("astroid", a=40.0), FeedConfig(omega=math.pi), bench_plant())
    batch = Batch([spec])
    log = batch.run(log_every=1)[0]
    m = batch.metrics()[0]
    from contour_gym.kernels import layout as K
    ok = np.isfinite(log[:, K.LOG_T])
    u = log[ok][:, [K.LOG_U1, K.LOG_U2]]
    t = log[ok, K.LOG_T]
    du = np.abs(np.diff(np.vstack([[0.0, 0.0], u]), axis=0))
    after = t >= spec.feed.ramp_time
    assert m["chatter"] == pytest.approx(du[after].mean(), rel=1e-9)
    assert m["u_peak"] == pytest.approx(np.abs(u[after]).max(), rel=1e-12)
    assert m["saturation_fraction"] == pytest.approx((np.abs(u[after]) >= 10.0).mean(), abs=1e-12)
    estar_true = log[ok, K.LOG_ESTAR_TRUE]
    assert m["contour_error_true_ave"] == pytest.approx(estar_true[after].mean(), rel=1e-9)
    xt = log[ok][:, [K.LOG_XT, K.LOG_YT]]
    assert np.allclose(estar_true[after][::50], spec.contour.distance(xt[after][::50]), atol=1e-9)


def test_ripple_wave_is_a_sine():
    from contour_gym.kernels.plant import ripple_wave
    p = np.linspace(-37.0, 41.0, 20001)
    for period in (0.5, 2.0, 5.0):
        got = np.array([ripple_wave(x, 1.0 / period) for x in p])
        assert np.abs(got - np.sin(2 * np.pi * p / period)).max() < 1e-9
