"""Stability margins against an analytic loop, the closed loop's poles, and the kernel itself."""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec
from contour_gym.sim.config import ControllerConfig, FeedConfig, bench_plant, ideal_plant, lab_plant
from contour_gym.sim.margins import (axis_loop, axis_margins, closed_loop_radius, frequency_response, loop_margins,
                                     margin_summary)

TUNED = dict(gamma=4.400513870144087, a=90.71721074472818, b=35.11845395569279, kappa=0.5189830514793254,
             mu=0.018274537060724516)
# settings whose loops are all stable (checked below) on the plants they are paired with
STABLE = [
    ("ismc, bench", ControllerConfig(kind="ismc"), bench_plant()),
    ("vg-ccc, bench", ControllerConfig(kind="vg-ccc"), bench_plant()),
    ("mf-ismc gamma 2, bench", ControllerConfig(**dict(TUNED, gamma=2.0)), bench_plant()),
    ("tuned, lab", ControllerConfig(**TUNED), lab_plant()),
    ("paper, ideal", ControllerConfig(), ideal_plant()),
]


@pytest.mark.parametrize("k_rad_s, delay_s", [(100.0, 2e-3), (1000.0, 1e-4), (30.0, 0.02)])
def test_integrator_with_delay_has_its_closed_form_margins(k_rad_s, delay_s):
    """L(s) = K / s e^{-s Td}: crossover K rad/s, phase margin 90 deg - K Td (deg), gain margin
    20 log10(pi / (2 K Td)) dB at the phase crossover pi / (2 Td) rad/s."""
    def loop(f):
        s = 2j * np.pi * f
        return k_rad_s / s * np.exp(-s * delay_s)

    m = loop_margins(loop, f_high_hz=50.0 / delay_s, f_low_hz=1e-3 * k_rad_s)
    assert m["crossover_hz"] == pytest.approx(k_rad_s / (2 * math.pi), rel=1e-9)
    assert m["phase_margin_deg"] == pytest.approx(90.0 - math.degrees(k_rad_s * delay_s), abs=1e-7)
    assert m["gain_margin_db"] == pytest.approx(20 * math.log10(math.pi / (2 * k_rad_s * delay_s)), abs=1e-7)
    assert m["phase_crossover_hz"] == pytest.approx(1.0 / (4.0 * delay_s), rel=1e-9)
    assert m["gain_margin_low_db"] == -math.inf  # an integrator loop may lose all its gain


def test_phase_past_minus_360_reads_below_minus_180():
    """A loop whose phase turns past -360 deg before its crossover: the unwrapped phase counts."""
    k, td = 100.0, 0.05  # K Td = 5 rad = 286 deg of delay at the crossover

    def loop(f):
        s = 2j * np.pi * f
        return k / s * np.exp(-s * td)

    m = loop_margins(loop, f_high_hz=2000.0, f_low_hz=0.01)
    assert m["phase_margin_deg"] == pytest.approx(90.0 - math.degrees(k * td), abs=1e-6)


def _radius_crossing(system, lo, hi):
    """The loop gain factor between lo and hi at which the closed loop's largest pole crosses |z| = 1."""
    inside_lo = closed_loop_radius(system, lo) < 1.0
    for _ in range(80):
        mid = math.sqrt(lo * hi)
        if (closed_loop_radius(system, mid) < 1.0) == inside_lo:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


@pytest.mark.parametrize("label, ctrl, plant", STABLE, ids=[s[0] for s in STABLE])
def test_gain_margin_is_where_the_closed_loop_poles_leave_the_unit_circle(label, ctrl, plant):
    margins = axis_margins(ctrl, plant)
    for axis in ("x", "y"):
        for loop in ("normal", "tangent"):
            m = margins[axis][loop]
            system = axis_loop(ctrl, plant, axis, loop)
            assert m["stable"] and closed_loop_radius(system) < 1.0
            up = 10 ** (m["gain_margin_db"] / 20)
            assert 20 * math.log10(_radius_crossing(system, 1.0, 4.0 * up)) == pytest.approx(m["gain_margin_db"],
                                                                                           abs=1e-6)
            low = 10 ** (m["gain_margin_low_db"] / 20)
            assert 20 * math.log10(_radius_crossing(system, low / 4.0, 1.0)) == pytest.approx(
                m["gain_margin_low_db"], abs=1e-6)


def _with_input_delay(system, n):
    """The loop with n more samples of pure delay on its input (a shift register in series)."""
    A, B, C, _ = system
    size = A.shape[0]
    A2 = np.zeros((size + n, size + n))
    A2[:size, :size] = A
    A2[:size, size + n - 1:size + n] = B[:, :1]  # the register's last cell drives the loop
    for j in range(1, n):
        A2[size + j, size + j - 1] = 1.0
    B2 = np.zeros((size + n, 1))
    B2[size, 0] = 1.0
    C2 = np.zeros((1, size + n))
    C2[:, :size] = C
    return A2, B2, C2, np.zeros((1, 1))


@pytest.mark.parametrize("label, ctrl, plant", STABLE[:3], ids=[s[0] for s in STABLE[:3]])
def test_phase_margin_is_the_delay_the_loop_can_take(label, ctrl, plant):
    """n samples of extra delay take n 360 f_c tau_s deg of phase at the crossover and none of the gain:
    the loop stays stable while that is under the phase margin (the closed loop's poles decide)."""
    for axis in ("x", "y"):
        m = axis_margins(ctrl, plant)[axis]["tangent"]
        system = axis_loop(ctrl, plant, axis, "tangent")
        samples = m["phase_margin_deg"] / (360.0 * m["crossover_hz"] * K.TAU_S)
        last_stable = max(n for n in range(0, 40) if closed_loop_radius(_with_input_delay(system, n) if n else system) < 1.0)
        assert last_stable < samples < last_stable + 1


def test_unstable_loop_reads_negative_margins_to_its_stable_gain():
    """The paper's gains on the bench: the normal loop is unstable inside the boundary layer, and
    gain_margin_db is the (negative) gain change to the nearest stable gain below."""
    ctrl, plant = ControllerConfig(), bench_plant()
    m = axis_margins(ctrl, plant)["y"]["normal"]
    system = axis_loop(ctrl, plant, "y", "normal")
    assert not m["stable"] and m["gain_margin_db"] < 0.0 and m["phase_margin_deg"] < 0.0
    assert math.isnan(m["gain_margin_low_db"])
    edge = 10 ** (m["gain_margin_db"] / 20)
    assert 20 * math.log10(_radius_crossing(system, edge / 4.0, 1.0)) == pytest.approx(m["gain_margin_db"], abs=1e-6)


@pytest.mark.parametrize("ctrl", [ControllerConfig(kind="vg-ccc"), ControllerConfig(**dict(TUNED, gamma=2.0)),
                                  ControllerConfig(kind="ismc")], ids=["vg-ccc", "mf-ismc", "ismc"])
def test_linear_axis_loop_is_the_kernel_on_a_straight_path(ctrl):
    """The kernel on a straight path along x (no friction, no quantization, no ripple: linear), with a
    small load step at the drive input of both axes, minus the same run without it, is the linear
    model's response: x is the tangent loop, y the normal loop (the CEE delay and filter in)."""
    line = contours.polyline(np.array([[0.0, 0.0], [100.0, 0.0]]))
    level, t0, n = 1e-4, 0.05, 3000
    linear = dict(friction_pos=(0.0, 0.0), friction_neg=(0.0, 0.0), force_ripple=(0.0, 0.0),
                  encoder_counts_per_mm=0.0, encoder_noise_counts=0.0, dac_bits=0)
    runs = []
    for dist in ((0.0, 0.0), (level, level)):
        plant = bench_plant(**linear, disturbance_level=dist, disturbance_time=(t0, t0))
        batch = Batch([StageSpec(line, FeedConfig(omega=0.05, ramp_time=0.01), plant, ctrl)])
        runs.append(batch.advance(n, 1)[0])
    for axis, loop, col in (("x", "tangent", K.LOG_X), ("y", "normal", K.LOG_Y)):
        kernel = runs[1][:, col] - runs[0][:, col]
        A, B, C, _ = axis_loop(ctrl, plant, axis, loop, disturbance_input=True)
        x = np.zeros(A.shape[0])
        model = np.empty(n)
        for m in range(n):
            model[m] = x[0]
            x = A @ x + B[:, 0] * (C @ x)[0] + B[:, 1] * (level if m * K.TAU_S >= t0 else 0.0)
        assert np.abs(model).max() > 1e-8  # the load moved the axis
        assert np.abs(kernel - model).max() < 1e-9 * np.abs(model).max()


def test_plain_ismc_has_one_loop_per_axis_and_summary_takes_the_worst():
    ctrl, plant = ControllerConfig(kind="ismc"), bench_plant()
    m = axis_margins(ctrl, plant)
    for axis in ("x", "y"):
        assert m[axis]["normal"] == m[axis]["tangent"]  # no cross-coupling: the same loop
    s = margin_summary(m)
    assert s["gain_margin_db"] == min(m[a][lp]["gain_margin_db"] for a in "xy" for lp in ("normal", "tangent"))
    assert s["phase_margin_deg"] == min(m[a][lp]["phase_margin_deg"] for a in "xy" for lp in ("normal", "tangent"))


def test_frequency_response_is_the_transfer_function():
    """A one-state loop x+ = a x + u, u_out = -g x: L(z) = g / (z - a), evaluated by hand."""
    a, g = 0.9, 0.05
    system = (np.array([[a]]), np.array([[1.0]]), np.array([[-g]]), np.zeros((1, 1)))
    f = np.array([1.0, 100.0, 4000.0])
    z = np.exp(2j * np.pi * f * K.TAU_S)
    assert np.allclose(frequency_response(system, f), g / (z - a), rtol=1e-12)


@pytest.mark.parametrize("kwargs, word", [
    (dict(axis="z"), "axis"), (dict(loop="diagonal"), "loop"),
])
def test_bad_input_named(kwargs, word):
    with pytest.raises(ValueError, match=word):
        axis_loop(ControllerConfig(), bench_plant(), **kwargs)
    with pytest.raises(ValueError, match="f_low_hz"):
        loop_margins(lambda f: 1.0 / f, f_high_hz=1.0, f_low_hz=2.0)
    with pytest.raises(ValueError, match="controller"):
        axis_margins("mf-ismc", bench_plant())
