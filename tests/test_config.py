"""Bad configuration raises ValueError naming the field, the value and the allowed range."""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.sim.config import (ControllerConfig, FeedConfig, NewtonConfig, PlantConfig, lab_plant,
                                plant_preset)
from contour_gym.kernels import layout as K


@pytest.mark.parametrize("build, field, value", [
    (lambda v: NewtonConfig(iterations=v), "iterations", 0),
    (lambda v: NewtonConfig(iterations=v), "iterations", 2.5),
    (lambda v: NewtonConfig(step_fraction=v), "step_fraction", 0.0),
    (lambda v: NewtonConfig(step_fraction=v), "step_fraction", 1.5),
    (lambda v: NewtonConfig(hessian=v), "hessian", "exact"),
    (lambda v: NewtonConfig(warm_start=v), "warm_start", "reference"),
    (lambda v: ControllerConfig(monitor_cee=v), "monitor_cee", "chord"),
    (lambda v: ControllerConfig(kind=v), "controller", "pid"),
    (lambda v: ControllerConfig(cee=v), "cee", "magic"),
    (lambda v: ControllerConfig(gamma=v), "gamma", -1.0),
    (lambda v: ControllerConfig(gamma=v), "gamma", math.nan),
    (lambda v: ControllerConfig(a=v), "a[0]", math.inf),
    (lambda v: ControllerConfig(mu=v), "mu[1]", (0.1, 0.0)),
    (lambda v: ControllerConfig(kappa=v), "kappa", (1.0, 2.0, 3.0)),
    (lambda v: PlantConfig(k=v), "k[0]", -28.2),
    (lambda v: PlantConfig(tau=v), "tau[1]", (0.1, math.nan)),
    (lambda v: PlantConfig(delay_samples=v), "delay_samples", K.MAX_DELAY + 1),
    (lambda v: PlantConfig(encoder_noise_counts=v), "encoder_noise_counts", -1e-3),
    (lambda v: PlantConfig(encoder_noise_counts=v), "encoder_noise_counts", 0.6),
    (lambda v: PlantConfig(cee_delay_samples=v), "cee_delay_samples", K.MAX_DELAY + 1),
    (lambda v: PlantConfig(mode_damping=v), "mode_damping", 0.0),
    (lambda v: PlantConfig(drive_bandwidth=v), "drive_bandwidth", -1.0),
    (lambda v: NewtonConfig(window_mm=v), "window_mm", -0.1),
    (lambda v: FeedConfig(omega=v), "omega", 0.0),
    (lambda v: FeedConfig(revolutions=v), "revolutions", -1.0),
    (lambda v: plant_preset(v), "plant", "factory"),
    (lambda v: contours.make("circle", radius=v), "radius", 0.0),
    (lambda v: contours.make("circle", radius=v), "radius", -3.0),
    (lambda v: contours.make("circle", radius=v), "radius", math.inf),
    (lambda v: contours.make(v), "square", "square"),
    (lambda v: contours.make("spline", points=v), "points", [[0, 0], [1, 0], [1, 1]]),
    (lambda v: contours.make("spline", points=v), "points", [[0, 0], [1, 0], [1, 0], [1, 1], [0, 1]]),
])
def test_bad_values_name_field_and_value(build, field, value):
    with pytest.raises(ValueError) as err:
        build(value)
    msg = str(err.value)
    assert field.split("[")[0] in msg, msg
    if not isinstance(value, (list, tuple)):
        assert repr(value) in msg or str(value) in msg, msg


def test_range_is_named_in_the_message():
    with pytest.raises(ValueError, match=r"step_fraction = 1.5 is outside the allowed range \(0, 1\]"):
        NewtonConfig(step_fraction=1.5)
    with pytest.raises(ValueError, match=r"iterations = 0 must be an integer in \[1, 1000\]"):
        NewtonConfig(iterations=0)


def test_warm_start_choices_are_named_and_pack_the_share_of_the_advance():
    with pytest.raises(ValueError, match=r"warm_start = 'reference' is not one of 'advance', 'previous'"):
        NewtonConfig(warm_start="reference")
    row = ControllerConfig(newton=NewtonConfig(warm_start="previous", step_fraction=0.4)).pack(1.0)
    assert row[K.C_WARM_ADVANCE] == 0.0 and row[K.C_BETA] == 0.4
    assert ControllerConfig().pack(1.0)[K.C_WARM_ADVANCE] == 1.0  # the default: theta_hat(m-1) + theta_dot tau_s


def test_presets_and_overrides():
    lab = lab_plant()
    assert lab.k == pytest.approx((28.2, 41.8 * 1.2)) and lab.tau == pytest.approx((0.11 * 1.1, 0.17 * 0.8))
    assert lab.delay_samples == 1 and lab.velocity_filter_bandwidth == 3000.0 and lab.encoder_noise_counts == 0.2
    assert plant_preset("lab", encoder_noise_counts=0.0).encoder_noise_counts == 0.0
    assert lab.pack()[K.P_NOISE] == pytest.approx(0.2 / 8000.0)  # a fifth of a count, in mm
    ideal = plant_preset("ideal")
    assert ideal.k == (28.2, 41.8) and ideal.velocity_filter_bandwidth == 0.0 and ideal.delay_samples == 0
    row = ideal.pack()
    assert row[K.P_DAC_LSB] == pytest.approx(20.0 / 2 ** 16) and row[K.P_ENC_LSB] == pytest.approx(1 / 8000)


def test_the_paper_gains_are_the_defaults():
    c = ControllerConfig()
    assert (c.kind, c.gamma, c.a, c.b, c.kappa, c.mu, c.c) == (
        "mf-ismc", 20.0, (20.0, 20.0), (20.0, 20.0), (4.0, 4.0), (0.125, 0.125), (50.0, 50.0))
    assert c.eps_filter_bandwidth == 3000.0 and c.newton.iterations == 10 and c.cee == "newton"
    vg = ControllerConfig(kind="vg-ccc")
    assert vg.cee == "koren" and (vg.gc_p, vg.gc_d) == (5.0, 0.5)
    assert ControllerConfig(kind="ismc").pack(1.0)[K.C_GAMMA] == 0.0


def test_bench_preset_stays_inside_its_documented_ranges():
    from contour_gym.sim.config import BENCH_EFFECTS, bench_plant
    bench = bench_plant()
    for name, (_, (low, high)) in BENCH_EFFECTS.items():
        for value in np.atleast_1d(getattr(bench, name)):
            assert low <= value <= high, (name, value)


def test_h_floor_scales_with_the_contour():
    c = ControllerConfig()
    assert c.pack(40.0)[K.C_HFLOOR] == pytest.approx(400.0 * c.pack(2.0)[K.C_HFLOOR])
