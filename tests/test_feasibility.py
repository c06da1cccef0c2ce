"""Feasibility: the feedforward the true plant needs, against numerical differentiation and by hand."""
import json
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.sim.config import FeedConfig, PlantConfig, bench_plant, ideal_plant, lab_plant
from contour_gym.sim.feasibility import (feasibility, feed_schedule, feedforward, max_feasible_omega, peak_feedforward,
                                     sample_times)
from contour_gym.kernels.layout import TAU_S
from contour_gym.kernels.feed_schedule import feed as jitted_feed

SPLINE_POINTS = [[0, 0], [25, -5], [40, 15], [20, 30], [-5, 25], [-15, 10]]


def _cases():
    return [
        ("circle", contours.make("circle", radius=20.0), FeedConfig(omega=2 * math.pi)),
        ("astroid", contours.make("astroid", a=40.0), FeedConfig(omega=math.pi)),
        ("lemniscate", contours.make("lemniscate", a=30.0), FeedConfig(omega=math.pi, theta0=0.4)),
        ("hypocycloid", contours.make("hypocycloid", r=7.0, n=5), FeedConfig(omega=0.75 * math.pi, ramp_time=0.1)),
        ("spline", contours.make("spline", points=SPLINE_POINTS), FeedConfig(omega=math.pi, revolutions=1.5)),
        ("open spline", contours.make("spline", points=SPLINE_POINTS, closed=False), FeedConfig(omega=2.0)),
    ]


@pytest.mark.parametrize("feed", [FeedConfig(), FeedConfig(omega=2.0, ramp_time=0.25, theta0=0.3),
                                  FeedConfig(omega=7.0, ramp_time=0.0, theta0=-1.0),
                                  FeedConfig(omega=0.5, ramp_time=1.3, revolutions=0.2)])
def test_feed_schedule_is_the_jitted_feed(feed):
    t = np.concatenate([sample_times(feed, 3), [feed.ramp_time, 0.5 * feed.ramp_time, feed.duration]])
    theta, rate, acc = feed_schedule(feed, t)
    want = np.array([jitted_feed(feed.pack(), x) for x in t])
    assert np.allclose(theta, want[:, 0], rtol=0, atol=1e-12)
    assert np.allclose(rate, want[:, 1], rtol=0, atol=1e-12)
    assert np.allclose(acc, want[:, 2], rtol=0, atol=1e-10)


def test_sample_times_cover_the_run_at_the_sample_rate_or_finer():
    feed = FeedConfig(omega=math.pi)
    t = sample_times(feed)
    assert t[0] == 0.0 and np.allclose(np.diff(t), TAU_S) and t[-1] == pytest.approx(feed.n_samples * TAU_S)
    assert len(sample_times(feed, 4)) == 4 * feed.n_samples + 1


def _direct_peak(contour, feed, plant, sub=2):
    """Independent: r(theta(t)) from the jitted feed on a fine grid, velocity and acceleration
    by central differences, the plant's inverse with the friction opposing the motion."""
    dt = TAU_S / sub
    t = np.arange(feed.n_samples * sub + 2) * dt  # one sample past the end for the difference
    F = feed.pack()
    theta = np.array([jitted_feed(F, x)[0] for x in t])
    p = contour.point(theta)
    v = (p[2:] - p[:-2]) / (2 * dt)
    a = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt ** 2
    k, tau = np.array(plant.k), np.array(plant.tau)
    top = 1.0 + np.array(plant.friction_ripple)
    f = np.where(v > 0, np.array(plant.friction_pos) * top, np.where(v < 0, -np.array(plant.friction_neg) * top, 0.0))
    u = tau / k * a + v / k + f
    return np.abs(u).max(axis=0) + np.array(plant.force_ripple)


@pytest.mark.parametrize("plant_name", ["ideal", "bench"])
@pytest.mark.parametrize("case", range(6))
def test_peak_equals_a_direct_numerical_differentiation(case, plant_name):
    name, contour, feed = _cases()[case]
    plant = {"ideal": ideal_plant, "bench": bench_plant}[plant_name](force_ripple=(0.07, 0.05),
                                                                    friction_ripple=(0.1, 0.2))
    got = peak_feedforward(contour, feed, plant)
    want = _direct_peak(contour, feed, plant)
    assert got.shape == (2,)
    assert np.allclose(got, want, rtol=1e-5, atol=0), (name, got, want)  # brief: 1e-3; seen ~1e-7


def _circle_peak(R, w, k, tau, level):
    """By hand: a circle at constant rate w needs, per axis, R w / k sqrt(1 + (tau w)^2) (the
    linear part's amplitude) plus the friction level, whose sign matches at the extremum."""
    return R * w / k * math.sqrt(1.0 + (tau * w) ** 2) + level


@pytest.mark.parametrize("R, w", [(10.0, math.pi), (20.0, 2 * math.pi), (5.0, 9.0)])
def test_circle_at_constant_speed_by_hand(R, w):
    plant = PlantConfig(k=(25.0, 40.0), tau=(0.12, 0.17), friction_pos=(0.8, 0.6), friction_neg=(0.9, 0.7),
                        friction_ripple=(0.1, 0.2), force_ripple=(0.05, 0.1))
    feed = FeedConfig(omega=w, ramp_time=0.0)  # constant rate from t = 0: one whole pass
    got = peak_feedforward(contours.make("circle", radius=R), feed, plant)
    want = [_circle_peak(R, w, 25.0, 0.12, 0.9 * 1.1) + 0.05, _circle_peak(R, w, 40.0, 0.17, 0.7 * 1.2) + 0.1]
    assert np.allclose(got, want, rtol=1e-6)
    # the ideal plant, without ripples: the bare formula
    got = peak_feedforward(contours.make("circle", radius=R), feed, ideal_plant())
    want = [_circle_peak(R, w, 28.2, 0.11, 0.91), _circle_peak(R, w, 41.8, 0.17, 0.84)]
    assert np.allclose(got, want, rtol=1e-6)


def test_break_away_floor_at_starts_and_reversals():
    # slow enough that the stiction level (3 x friction) tops the motion's need on both axes
    plant = PlantConfig(friction_pos=(0.8, 0.6), friction_neg=(0.5, 0.7), stiction_excess=(2.0, 2.0),
                        force_ripple=(0.05, 0.05))
    feed = FeedConfig(omega=0.5, ramp_time=0.0)
    got = peak_feedforward(contours.make("circle", radius=10.0), feed, plant)
    # x starts negative (0.5) and reverses at pi (0.8); y starts positive (0.6) and reverses at pi/2 (0.7)
    assert np.allclose(got, [3 * 0.8 + 0.05, 3 * 0.7 + 0.05], rtol=1e-12)
    # without stiction the same run needs only the sliding level and the small motion terms
    assert np.all(peak_feedforward(contours.make("circle", radius=10.0), feed,
                                   plant.replace(stiction_excess=(0.0, 0.0))) < [0.8 + 0.3, 0.7 + 0.3])


def test_finer_sampling_changes_the_peak_little():
    for _, contour, feed in _cases()[:4]:
        coarse = peak_feedforward(contour, feed, bench_plant())
        fine = peak_feedforward(contour, feed, bench_plant(), oversample=4)
        assert np.allclose(coarse, fine, rtol=2e-4)


def test_the_1_khz_screen_is_within_a_tenth_of_a_percent_on_every_suite_case():
    """Randomized-v1 screens its draws on a 1 kHz grid (stride 10): never above the 10 kHz peak
    (a subset of its samples), and within 0.1 % of it on every case of the suites."""
    for _, contour, feed in _cases():
        fine = peak_feedforward(contour, feed, bench_plant())
        coarse = peak_feedforward(contour, feed, bench_plant(), stride=10)
        assert np.all(coarse <= fine) and np.allclose(coarse, fine, rtol=1e-3)


def test_feedforward_signs_and_shapes():
    contour = contours.make("circle", radius=10.0)
    t, u = feedforward(contour, FeedConfig(), ideal_plant())
    assert u.shape == (len(t), 2) and t[0] == 0.0
    t2, u2 = feedforward(contour, FeedConfig(), "ideal", t=[0.5, 1.0])
    assert u2.shape == (2, 2) and np.allclose(u2, u[[5000, 10000]], rtol=1e-12)


def test_feasibility_dict_is_json_friendly_and_uses_the_limit():
    contour = contours.make("circle", radius=20.0)
    feed = FeedConfig(omega=2 * math.pi, ramp_time=0.0)
    peak = peak_feedforward(contour, feed, ideal_plant())
    res = feasibility(contour, feed, ideal_plant())
    json.dumps(res)
    assert set(res) == {"peak_feedforward_v", "peak_fraction", "feasible"}
    assert res["peak_feedforward_v"] == pytest.approx(list(peak), rel=1e-12)
    assert res["peak_fraction"] == pytest.approx(peak.max() / 10.0) and res["feasible"] is True
    u_max = peak.max() / 0.9
    assert feasibility(contour, feed, ideal_plant(u_max=u_max * 1.001))["feasible"] is True
    assert feasibility(contour, feed, ideal_plant(u_max=u_max * 0.999))["feasible"] is False
    assert feasibility(contour, feed, ideal_plant(u_max=u_max * 0.999), limit_fraction=1.0)["feasible"] is True


def test_max_feasible_omega_meets_the_hand_boundary():
    R = 20.0
    plant = ideal_plant()
    contour = contours.make("circle", radius=R)
    feed = FeedConfig(ramp_time=0.0)

    def boundary(k, tau, level):  # solve R w / k sqrt(1 + (tau w)^2) + level = 9 V by bisection
        lo, hi = 0.0, 100.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _circle_peak(R, mid, k, tau, level) <= 9.0 else (lo, mid)
        return lo

    want = min(boundary(28.2, 0.11, 0.91), boundary(41.8, 0.17, 0.84))
    got = max_feasible_omega(contour, plant, feed, rtol=1e-6)
    assert got == pytest.approx(want, rel=2e-6) and got <= want * (1 + 1e-9)
    assert feasibility(contour, FeedConfig(omega=got, ramp_time=0.0), plant)["feasible"]
    assert not feasibility(contour, FeedConfig(omega=got * 1.001, ramp_time=0.0), plant)["feasible"]
    # the guess above the boundary brackets downward just as well
    assert max_feasible_omega(contour, plant, FeedConfig(omega=30.0, ramp_time=0.0), rtol=1e-6) == \
        pytest.approx(want, rel=2e-6)
    # with the default ramp the boundary is lower (the ramp's acceleration adds)
    assert max_feasible_omega(contour, plant) < want
    # friction alone over the limit: nothing is feasible; a huge drive: everything up to the bound
    assert max_feasible_omega(contour, ideal_plant(u_max=1.0)) == 0.0
    assert max_feasible_omega(contour, ideal_plant(u_max=1000.0), omega_max=20.0) == 20.0


@pytest.mark.parametrize("call, field", [
    (lambda: peak_feedforward("circle", FeedConfig(), ideal_plant()), "contour"),
    (lambda: peak_feedforward(contours.make("circle", radius=1.0), {"omega": 1.0}, ideal_plant()), "feed"),
    (lambda: peak_feedforward(contours.make("circle", radius=1.0), FeedConfig(), "factory"), "plant"),
    (lambda: peak_feedforward(contours.make("circle", radius=1.0), FeedConfig(), 3.0), "plant"),
    (lambda: peak_feedforward(contours.make("circle", radius=1.0), FeedConfig(), ideal_plant(), 0), "oversample"),
    (lambda: peak_feedforward(contours.make("circle", radius=1.0), FeedConfig(), ideal_plant(), 1.5),
     "oversample"),
    (lambda: feasibility(contours.make("circle", radius=1.0), FeedConfig(), ideal_plant(), 0.0), "limit_fraction"),
    (lambda: feasibility(contours.make("circle", radius=1.0), FeedConfig(), ideal_plant(), 1.5), "limit_fraction"),
    (lambda: feasibility(contours.make("circle", radius=1.0), FeedConfig(), ideal_plant(), float("nan")),
     "limit_fraction"),
    (lambda: feasibility(contours.make("circle", radius=1.0), FeedConfig(), ideal_plant(), "0.9"),
     "limit_fraction"),
    (lambda: feedforward(contours.make("circle", radius=1.0), FeedConfig(), ideal_plant(), t=[0.0, np.inf]), "t"),
    (lambda: feed_schedule(1.0, [0.0]), "feed"),
    (lambda: max_feasible_omega(contours.make("circle", radius=1.0), ideal_plant(), rtol=0.0), "rtol"),
    (lambda: max_feasible_omega(contours.make("circle", radius=1.0), ideal_plant(), omega_max=1e5), "omega_max"),
    (lambda: max_feasible_omega(contours.make("circle", radius=1.0), ideal_plant(), omega_min=5.0, omega_max=2.0),
     "omega_min"),
])
def test_bad_input_raises_a_clear_value_error(call, field):
    with pytest.raises(ValueError, match=field):
        call()


def test_presets_on_the_suites_are_reported():
    """Every case of both suites gets a finite peak on every preset (the values are in the report)."""
    from contour_gym.envs.suites import heldout_cases, paper_cases

    for plant in (ideal_plant(), lab_plant(), bench_plant()):
        for name, contour, feed in paper_cases() + heldout_cases():
            res = feasibility(contour, feed, plant)
            assert all(math.isfinite(v) and v > 0 for v in res["peak_feedforward_v"]), name
