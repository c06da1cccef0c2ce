"""Loads within a run (sim/loads.py) against truths independent of the kernel.

- A load step and intermittent loads: the closed loop runs on a frictionless ideal plant,
  logging every sample's command u and the true position; the axis
  dp/dt = v, dv/dt = -v/tau + (k/tau)(u + d) is then integrated by hand (a fine RK4 in plain
  Python) from the logged commands and the load d the plant row describes, sampled at each
  sample's start as the kernel applies it (edges mid-sample, so float rounding of the sample
  times cannot move an edge by a sample), and must match the kernel's positions.
- A friction change: the drive is shut (u_max = 1e-9 V), so an axis at rest feels only a
  load step; it must stick below the friction level times the factor and break away above
  it, from the change's time on.
"""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec
from contour_gym.sim.config import ControllerConfig, FeedConfig, PlantConfig, ideal_plant
from contour_gym.sim.feasibility import feedforward
from contour_gym.sim.loads import LOAD_EFFECTS, LOAD_KINDS, check_load_windows, random_load

TAU_S = K.TAU_S
FEED = FeedConfig(omega=math.pi, ramp_time=0.1)
N = 4000  # 0.4 s
FRICTIONLESS = dict(friction_pos=(0.0, 0.0), friction_neg=(0.0, 0.0))


def _run_logged(plant, n=N, feed=FEED):
    batch = Batch([StageSpec(contours.make("circle", radius=10.0), feed=feed, plant=plant,
                             controller=ControllerConfig())], parallel=False)
    log = batch.advance(n, log_every=1)[0]
    assert batch.status[0] == K.STATUS_RUNNING
    return log


def _hand_load(t, step_level, step_time, windows, ax):
    """The load (V) on axis ax at time t, written from the field descriptions of PlantConfig."""
    d = step_level[ax] if t >= step_time[ax] else 0.0
    for t_on, t_off, lx, ly in windows:
        if t_on <= t < t_off:
            d += (lx, ly)[ax]
    return d


def _rk4_axis_run(p0, u, d, k, tau, substeps=4):
    """Positions at every sample start of dp/dt = v, dv/dt = -v/tau + (k/tau)(u + d), u + d held
    over each sample; fourth-order Runge-Kutta with ``substeps`` steps per sample, from rest."""
    h = TAU_S / substeps
    p, v = p0, 0.0
    out = []
    for m in range(len(u)):
        out.append(p)
        w = u[m] + d[m]

        def f(pp, vv):
            return vv, -vv / tau + (k / tau) * w

        for _ in range(substeps):
            k1 = f(p, v)
            k2 = f(p + 0.5 * h * k1[0], v + 0.5 * h * k1[1])
            k3 = f(p + 0.5 * h * k2[0], v + 0.5 * h * k2[1])
            k4 = f(p + h * k3[0], v + h * k3[1])
            p += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            v += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return np.array(out)


LOAD_CASES = {
    "step": dict(disturbance_level=(0.8, -0.6), disturbance_time=(0.15005, 0.20005)),
    "intermittent": dict(load_windows=((0.05005, 0.12005, 1.2, -0.7), (0.18005, 0.22005, -0.5, 0.9),
                                       (0.30005, 0.33005, 2.0, 1.5))),
    "both": dict(disturbance_level=(-0.4, 0.3), disturbance_time=(0.10005, 0.10005),
                 load_windows=((0.12005, 0.26005, 1.0, 1.0), (0.20005, 0.25005, 0.5, -2.0))),
}


@pytest.mark.parametrize("case", sorted(LOAD_CASES))
def test_loads_against_a_hand_integrated_axis(case):
    loads = LOAD_CASES[case]
    plant = ideal_plant(**FRICTIONLESS, **loads)
    log = _run_logged(plant)
    t = log[:, K.LOG_T]
    assert np.array_equal(t, np.arange(N) * TAU_S)
    step_level = loads.get("disturbance_level", (0.0, 0.0))
    step_time = loads.get("disturbance_time", (0.0, 0.0))
    windows = loads.get("load_windows", ())
    for ax, (u_col, p_col) in enumerate(((K.LOG_U1, K.LOG_XT), (K.LOG_U2, K.LOG_YT))):
        d = [_hand_load(m * TAU_S, step_level, step_time, windows, ax) for m in range(N)]
        assert max(abs(x) for x in d) > 0.0
        want = _rk4_axis_run(log[0, p_col], list(log[:, u_col]), d, plant.k[ax], plant.tau[ax])
        assert np.max(np.abs(log[:, p_col] - want)) < 1e-9, ax
        # the same commands without the load land elsewhere: the comparison can fail
        unloaded = _rk4_axis_run(log[0, p_col], list(log[:, u_col]), [0.0] * N, plant.k[ax], plant.tau[ax])
        assert np.max(np.abs(log[:, p_col] - unloaded)) > 1e-3


def test_a_load_acts_from_its_time_and_no_load_is_the_plant_of_before():
    """A 1 V step changes nothing before its time and the contour error after it; with the load
    fields at their defaults (or a friction change time but factor 1) the run is bit for bit the
    plant without them."""
    base = ideal_plant()
    loaded = base.replace(disturbance_level=(1.0, 1.0), disturbance_time=(0.15005, 0.15005))
    log0, log1 = _run_logged(base), _run_logged(loaded)
    err = np.abs(log1[:, K.LOG_ESTAR] - log0[:, K.LOG_ESTAR])
    t = log0[:, K.LOG_T]
    assert np.all(err[t <= 0.1501] == 0.0) and err[(t > 0.15) & (t < 0.2)].max() > 1e-4
    same = base.replace(load_windows=(), friction_change_factor=(1.0, 1.0), friction_change_time=(0.3, 0.3))
    assert np.array_equal(_run_logged(same), log0)


def _shut_drive_run(plant, n=3000):
    """The stage at rest with the drive shut (u_max = 1e-9 V): only the load can move it; returns
    (first sample at which axis x moved or None, final x velocity)."""
    plant = plant.replace(u_max=1e-9, dac_bits=0)
    ctrl = ControllerConfig(error_limit=1e3)
    batch = Batch([StageSpec(contours.make("circle", radius=10.0), feed=FeedConfig(omega=1e-4, ramp_time=0.0),
                             plant=plant, controller=ctrl)], parallel=False)
    x0 = batch.S[0, K.S_POS]
    log = batch.advance(n, log_every=1)[0]
    moved = np.flatnonzero(log[:, K.LOG_XT] != x0)
    return (int(moved[0]) if moved.size else None), batch.S[0, K.S_VEL]


@pytest.mark.parametrize("factor, stick", [(1.5, 0.0), (0.5, 0.0), (1.5, 0.2), (2.0, 0.1)])
def test_a_friction_change_moves_the_break_away_threshold_by_its_factor(factor, stick):
    f = 0.8  # V, both directions
    change_at = 0.1  # s
    load_at = 0.15005  # s, after the change
    base = ideal_plant(friction_pos=(f, f), friction_neg=(f, f), stiction_excess=(stick, stick),
                       friction_change_factor=(factor, factor), friction_change_time=(change_at, change_at))
    threshold = f * (1.0 + stick) * factor
    margin = 0.02  # V, far above the shut drive's 1e-9 V
    for level, moves in ((threshold - margin, False), (threshold + margin, True)):
        moved, _ = _shut_drive_run(base.replace(disturbance_level=(level, 0.0), disturbance_time=(load_at, load_at)))
        assert (moved is not None) == moves, (level, threshold)
        if moves:  # it breaks away in the first sample the load acts
            assert moved == math.ceil(load_at / TAU_S) + 1
    # before the change the threshold is the old one: a load between the two levels acts at once
    old = f * (1.0 + stick)
    level = 0.5 * (old + threshold)
    moved, _ = _shut_drive_run(base.replace(disturbance_level=(level, 0.0), disturbance_time=(0.02005, 0.02005)))
    if factor > 1.0:  # above the old level: it breaks away before the change (then slides on)
        assert moved == math.ceil(0.02005 / TAU_S) + 1
    else:  # below the old level, above the new one: it waits for the change
        assert moved == math.ceil(change_at / TAU_S) + 1 or moved == round(change_at / TAU_S) + 1


def test_load_fields_are_validated_and_packed():
    with pytest.raises(ValueError, match=r"load_windows\[0\].t_off = 0.1 is outside the allowed range \(0.2, 1e\+06\]"):
        PlantConfig(load_windows=((0.2, 0.1, 1.0, 1.0),))
    with pytest.raises(ValueError, match=r"load_windows\[1\] = \(1.0, 2.0\) must have 4 numbers"):
        PlantConfig(load_windows=((0.0, 0.1, 1.0, 1.0), (1.0, 2.0)))
    with pytest.raises(ValueError, match=rf"the allowed number is 0 to {K.MAX_LOAD_WINDOWS}"):
        PlantConfig(load_windows=[(i, i + 0.5, 0.0, 0.0) for i in range(K.MAX_LOAD_WINDOWS + 1)])
    with pytest.raises(ValueError, match=r"load_windows\[0\].level_y = 200 is outside the allowed range"):
        PlantConfig(load_windows=[(0, 1, 0, 200)])
    with pytest.raises(ValueError, match=r"friction_change_factor\[1\] = 0 is outside the allowed range"):
        PlantConfig(friction_change_factor=(1.0, 0))
    # a list of lists (JSON) becomes tuples; the row holds every window where the layout says
    windows = [[0.1, 0.2, 1.0, -1.0], [0.3, 0.5, 0.5, 2.0]]
    plant = PlantConfig(load_windows=windows, friction_change_factor=1.5, friction_change_time=(0.2, 0.4))
    assert plant.load_windows == tuple(tuple(w) for w in windows)
    row = plant.pack()
    assert row[K.P_LOAD_N] == 2
    np.testing.assert_array_equal(row[K.P_LOAD_WIN:K.P_LOAD_WIN + 8], np.ravel(windows))
    assert list(row[K.P_FRIC_FACTOR:K.P_FRIC_FACTOR + 2]) == [1.5, 1.5]
    assert list(row[K.P_FRIC_TIME:K.P_FRIC_TIME + 2]) == [0.2, 0.4]
    default = PlantConfig().pack()
    assert default[K.P_LOAD_N] == 0 and list(default[K.P_FRIC_FACTOR:K.P_FRIC_FACTOR + 2]) == [1.0, 1.0]
    assert check_load_windows(()) == ()
    assert set(LOAD_EFFECTS) <= set(PlantConfig.__dataclass_fields__)


def test_the_feedforward_cancels_the_load_and_scales_the_friction():
    """feasibility's u_ff under a load is u_ff without it minus the load (0 outside the windows),
    and under a friction change the friction term grows by the factor: on a circle the x axis
    moves at theta in (pi/2, pi) with r_d < 0, so its friction term is -friction_neg."""
    curve = contours.make("circle", radius=10.0)
    base = ideal_plant()
    t = np.array([0.05, 0.3, 0.45, 0.6, 0.9])
    _, u0 = feedforward(curve, FEED, base, t=t)
    loaded = base.replace(load_windows=((0.25, 0.5, 1.5, -0.5),), disturbance_level=(0.0, 0.7),
                          disturbance_time=(0.55, 0.55))
    _, u1 = feedforward(curve, FEED, loaded, t=t)
    np.testing.assert_allclose(u0 - u1, [[0, 0], [1.5, -0.5], [1.5, -0.5], [0, 0.7], [0, 0.7]], atol=1e-12)
    changed = base.replace(friction_change_factor=(2.0, 1.0), friction_change_time=(0.5, 0.5))
    _, u2 = feedforward(curve, FEED, changed, t=t)
    theta = FEED.omega * (t - 0.5 * FEED.ramp_time)
    after = (t >= 0.5) & (np.sin(theta) > 0)  # x' = -R sin theta < 0: friction -friction_neg
    np.testing.assert_allclose((u2 - u0)[:, 0], np.where(after, -base.friction_neg[0], 0.0), atol=1e-12)
    np.testing.assert_array_equal(u2[:, 1], u0[:, 1])


@pytest.mark.parametrize("kind", LOAD_KINDS)
def test_random_loads_stay_in_their_documented_ranges(kind):
    rng = np.random.default_rng(3)
    for _ in range(50):
        duration, ramp = float(rng.uniform(0.5, 3.0)), 0.25
        changes = random_load(rng, duration, ramp, kind)
        plant = PlantConfig(**changes)  # valid
        if kind == "step":
            assert all(0.2 <= abs(x) <= 2.0 for x in plant.disturbance_level)
            assert ramp <= plant.disturbance_time[0] <= 0.8 * duration
        elif kind == "friction":
            assert all(0.5 <= x <= 2.0 for x in plant.friction_change_factor)
            assert ramp <= plant.friction_change_time[0] <= 0.8 * duration
        else:
            w = plant.load_windows
            assert 2 <= len(w) <= 6
            edges = np.ravel([(a, b) for a, b, _, _ in w])
            assert np.all(np.diff(edges) > 0.0) and edges[0] >= 0.0 and edges[-1] <= duration
            assert all(0.2 <= abs(x) <= 2.0 for _, _, lx, ly in w for x in (lx, ly))
        lo, hi = LOAD_EFFECTS["friction_change_factor" if kind == "friction" else "disturbance_level"][1]
        values = (plant.friction_change_factor if kind == "friction" else
                  plant.disturbance_level if kind == "step" else [x for _, _, lx, ly in plant.load_windows
                                                                   for x in (lx, ly)])
        assert all(lo <= x <= hi for x in values)
    with pytest.raises(ValueError, match="kind = 'ramp' is not one of"):
        random_load(rng, 1.0, 0.25, "ramp")
