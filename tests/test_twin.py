"""The plain-Python twin (kernels/twin.py, written from docs/kernel.md) against the jitted loop.

Both implementations start from identical copies of the arrays the project's own
builders make (config.*.pack() through simulate.Batch, stage at rest at r(theta0)) and
run 2,500 samples in two calls (to cross the call boundary); S, A and the log must
agree to rtol 1e-9 (atol 1e-12 for values near zero) and the noise state exactly.
The kernel is called as a black box only.

The bench cases turn every effect of the bench plant on at once (drive current-loop
lag, structural mode motor -> table, CEE transport delay, friction and force ripple,
stiction, encoder interpolation noise, computation delay, filtered or true velocity, a
disturbance step) on a circle and on the astroid, for MF-ISMC (Newton CEE with its
arc-length window and dual start) and VG-CCC (Koren CEE).

Rounding orders the spec pins and that matter for 1e-9 agreement on the astroid (its
cusp at theta = 0 is where most runs start, and there the Newton CEE works on a
floored Hessian, amplifying last-bit differences by ~1e4 per sample):
  * the feed ramp: the polynomial in x first, then scaled, theta = th0 +
    (w*T)*(x*x*x*x*(2.5 + ...)), theta_dot = w*(x*x*x*(10 + ...));
  * the hypocycloid derivatives: r m (cos t - cos m t), not r (m cos t - m cos m t).
Two the spec leaves to notation, where the twin keeps the literal reading and the kernel
(black-box probing) rounds differently in the last bit, harmlessly at 1e-9:
  * the exact-error foot's h = sp2 + e.r'': the twin adds the dot product, the kernel
    evaluates sp2 + ex*x'' + ey*y'' left to right;
  * Koren's e_n - 0.5*kappa*e_t^2: the twin squares e_t first, the kernel evaluates
    0.5*kappa*e_t*e_t left to right.
The twin's own lemniscate derivatives (closed forms) differ from the kernel's in the last
bits; that case agrees to ~1e-11.
"""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.sim.config import ControllerConfig, FeedConfig, NewtonConfig, bench_plant, ideal_plant, lab_plant
from contour_gym.sim.discretize import mode_coefficients
from contour_gym.kernels import layout as K
from contour_gym.kernels import twin
from contour_gym.kernels.loop import advance_serial
from contour_gym.kernels.twin import advance_twin, contour_eval, normal_pair, splitmix64
from contour_gym.sim.batch import Batch, StageSpec

RTOL = 1e-9
ATOL = 1e-12
CHUNKS = (1100, 1400)  # 2,500 samples in two calls
LOG_EVERY = 5
FEED = FeedConfig(omega=math.pi, ramp_time=0.1)  # the ramp ends inside the run: metrics count too

_S_NAMES = {getattr(K, n): n for n in dir(K) if n.startswith("S_")}


def _s_col(j):
    base = max(v for v in _S_NAMES if v <= j)
    return _S_NAMES[base] + ("" if j == base else f"+{j - base}")


def _arrays(contour, plant, controller, feed=FEED, seed=11):
    batch = Batch([StageSpec(contour, feed=feed, plant=plant, controller=controller, seed=seed)], parallel=False)
    return batch.G, batch.GL, batch.F, batch.P, batch.C, batch.S, batch.A, batch.rng


def _run(fn, arrays, chunks=CHUNKS, log_every=LOG_EVERY):
    G, GL, F, P, C, S, A, rng = [a.copy() for a in arrays]
    logs = []
    for n in chunks:
        L = np.full((S.shape[0], -(-n // log_every), K.NL), np.nan)
        fn(n, G, GL, F, P, C, S, A, rng, L, log_every)
        logs.append(L)
    return S, A, rng, np.concatenate(logs, axis=1)


def _max_rel(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    both_nan = np.isnan(x) & np.isnan(y)
    d = np.where(both_nan, 0.0, np.abs(x - y) / (np.abs(y) + ATOL))
    return float(np.max(d)) if d.size else 0.0


def _first_difference(arrays, n):
    """Step both implementations one sample at a time; name the first sample and S column that differ."""
    k = [a.copy() for a in arrays]
    t = [a.copy() for a in arrays]
    nolog = np.zeros((k[5].shape[0], 0, K.NL))
    for i in range(n):
        advance_serial(1, *k, nolog, 0)
        advance_twin(1, *t, nolog, 0)
        bad = ~np.isclose(t[5], k[5], rtol=RTOL, atol=ATOL, equal_nan=True)
        if bad.any() or not np.array_equal(t[7], k[7]):
            cols = [f"{_s_col(j)}: kernel {k[5][0, j]!r} twin {t[5][0, j]!r}" for j in np.flatnonzero(bad[0])]
            return f"first difference at sample {i}: " + "; ".join(cols)
    return "no difference when stepping one sample at a time"


def _compare(arrays, label, chunks=CHUNKS):
    Sk, Ak, rk, Lk = _run(advance_serial, arrays, chunks)
    St, At, rt, Lt = _run(advance_twin, arrays, chunks)
    assert Sk[0, K.S_M] == sum(chunks) and Sk[0, K.S_STATUS] == K.STATUS_RUNNING, "the kernel run stopped early"
    assert Ak[0, K.A_COUNT] > 0, "no sample reached the metrics"
    ok = (np.allclose(St, Sk, rtol=RTOL, atol=ATOL)
          and np.allclose(At, Ak, rtol=RTOL, atol=ATOL)
          and np.allclose(Lt, Lk, rtol=RTOL, atol=ATOL, equal_nan=True)
          and np.array_equal(rt, rk))
    report = (f"{label}: max rel diff S {_max_rel(St, Sk):.3g}, A {_max_rel(At, Ak):.3g}, "
              f"log {_max_rel(Lt, Lk):.3g}, rng equal {bool(np.array_equal(rt, rk))}")
    print(report)
    if not ok:
        pytest.fail(report + "\n" + _first_difference(arrays, sum(chunks)))
    assert not np.isnan(Lk).any(), "every log row should be written"
    return Sk, Ak, Lk


CONTOURS = {
    "circle": lambda: contours.make("circle", radius=10.0),
    "astroid": lambda: contours.make("hypocycloid", r=10.0, n=4),
}
CONTROLLERS = {
    "ismc": lambda: ControllerConfig(kind="mf-ismc", gamma=20.0, cee="newton"),
    "vg": lambda: ControllerConfig(kind="vg-ccc", cee="koren"),
}
PLANTS = {"ideal": ideal_plant, "lab": lab_plant}


@pytest.mark.parametrize("plant", sorted(PLANTS))
@pytest.mark.parametrize("controller", sorted(CONTROLLERS))
@pytest.mark.parametrize("contour", sorted(CONTOURS))
def test_twin_matches_kernel(contour, controller, plant):
    arrays = _arrays(CONTOURS[contour](), PLANTS[plant](), CONTROLLERS[controller]())
    _compare(arrays, f"{contour}/{controller}/{plant}")


def test_twin_matches_kernel_lemniscate_full_hessian_filter_monitor_disturbance():
    plant = lab_plant(disturbance_level=(0.4, -0.3), disturbance_time=(0.05, 0.05))
    controller = ControllerConfig(
        kind="mf-ismc", gamma=20.0, cee="newton", monitor_cee="osculating",
        newton=NewtonConfig(hessian="full", filter_bandwidth=3000.0),
    )
    arrays = _arrays(contours.make("lemniscate", a=10.0), plant, controller)
    assert arrays[4][0, K.C_HESS] == 1.0 and arrays[4][0, K.C_FILT_W] == 3000.0
    assert arrays[4][0, K.C_MON_CEE] == K.CEE_OSCULATING
    _compare(arrays, "lemniscate/full-hessian/filter/osculating-monitor/disturbance")


# every bench effect at a value inside its config.BENCH_EFFECTS range, independent of the calibration
BENCH_ALL_ON = dict(
    drive_bandwidth=3142.0, mode_frequency=(300.0, 375.0), mode_damping=(0.05, 0.03), cee_delay_samples=2,
    friction_ripple=(0.1, 0.15), friction_ripple_period=(5.0, 3.0), force_ripple=(0.1, 0.05),
    force_ripple_period=(2.0, 1.5), stiction_excess=(0.2, 0.3), encoder_noise_counts=0.2, delay_samples=1,
    velocity_filter_bandwidth=3000.0, disturbance_level=(0.3, -0.2), disturbance_time=(0.05, 0.12),
    # loads within the run (sim/loads.py): on/off windows, overlapping ones add, and a friction change
    load_windows=((0.02, 0.07, 0.5, -0.4), (0.06, 0.11, -0.3, 0.6), (0.15, 0.2, 1.0, 0.2)),
    friction_change_factor=(1.5, 0.7), friction_change_time=(0.08, 0.13),
)
BENCH_CASES = {
    # the project's bench preset as it is (its calibration included), plus a disturbance step
    "bench-preset": (lambda: bench_plant(disturbance_level=(0.3, -0.2), disturbance_time=(0.05, 0.12)), FEED),
    # every effect on; theta0 = 1.2 puts an axis reversal (stick-slip with stiction) and, on the
    # astroid, the cusp at pi/2 inside the run at full feed
    "bench-all-on": (lambda: bench_plant(**BENCH_ALL_ON), FeedConfig(omega=math.pi, ramp_time=0.1, theta0=1.2)),
    # both ring buffers at their longest and the controller on the true motor velocity (no filter)
    "bench-max-delay": (lambda: bench_plant(**dict(BENCH_ALL_ON, delay_samples=K.MAX_DELAY,
                                                   cee_delay_samples=K.MAX_DELAY, velocity_filter_bandwidth=0.0)),
                        FEED),
}


def _assert_every_effect_on(P, plant, with_filter=True):
    """The packed plant row really carries every bench effect (so the agreement run covers it)."""
    for col in (K.P_DRIVE_W, K.P_CEE_DELAY, K.P_NOISE, K.P_DELAY, K.P_ENC_LSB):
        assert P[col] > 0.0, col
    assert (P[K.P_VEL_W] > 0.0) == with_filter
    for i in range(2):
        for col in (K.P_MODE_F, K.P_FRIC_RIP, K.P_FORCE_RIP, K.P_STICK, K.P_DIST_LEVEL, K.P_FPOS, K.P_FNEG,
                    K.P_FRIC_TIME):
            assert P[col + i] != 0.0, (col, i)
        assert P[K.P_FRIC_FACTOR + i] != 1.0 and P[K.P_LOAD_N] > 1
        # the mode's ten coefficients where the spec reads them (P_MODE + 10 i)
        want = mode_coefficients(plant.mode_frequency[i], plant.mode_damping[i], K.TAU_S)
        np.testing.assert_array_equal(P[K.P_MODE + 10 * i:K.P_MODE + 10 * i + 10], want)


@pytest.mark.parametrize("case", sorted(BENCH_CASES))
@pytest.mark.parametrize("controller", sorted(CONTROLLERS))
@pytest.mark.parametrize("contour", sorted(CONTOURS))
def test_twin_matches_kernel_bench(contour, controller, case):
    make_plant, feed = BENCH_CASES[case]
    plant = make_plant()
    arrays = _arrays(CONTOURS[contour](), plant, CONTROLLERS[controller](), feed=feed)
    if case != "bench-preset":
        _assert_every_effect_on(arrays[3][0], plant, with_filter=case != "bench-max-delay")
    # the stage starts at rest with the table on the motor
    S0 = arrays[5][0]
    assert S0[K.S_TABLE] == S0[K.S_POS] and S0[K.S_TABLE + 1] == S0[K.S_POS + 1]
    Sk, Ak, Lk = _compare(arrays, f"{contour}/{controller}/{case}")
    if arrays[3][0, K.P_MODE_F] > 0.0:  # the structural mode moved the table off the motor
        assert Sk[0, K.S_TABLE] != Sk[0, K.S_POS] and Sk[0, K.S_TABLE_VEL] != Sk[0, K.S_VEL]
    assert Ak[0, K.A_ESTAR_TRUE_SUM] != Ak[0, K.A_ESTAR_SUM]
    assert not np.array_equal(Lk[0, :, K.LOG_XT], Lk[0, :, K.LOG_X])


@pytest.mark.parametrize("contour", sorted(CONTOURS))
def test_twin_matches_kernel_on_a_stopping_run(contour):
    """A run that ends with a stop inside the 2,500 samples (the deceleration from 0.125 s, at
    rest from 0.175 s; the astroid's end is a cusp), on the bench with loads, one of them pushing
    the stage past its end point: the schedule, the overshoot and the settling accumulators agree."""
    feed = FeedConfig(omega=math.pi, ramp_time=0.05, revolutions=0.0625, stop_time=0.05, dwell_time=0.2)
    # a load that pushes the stage on along the path as it comes to rest, so it passes the end point
    plant = bench_plant(**dict(BENCH_ALL_ON, load_windows=BENCH_ALL_ON["load_windows"] + ((0.16, 0.25, -1.5, 3.0),)))
    arrays = _arrays(CONTOURS[contour](), plant, CONTROLLERS["ismc"](), feed=feed)
    assert arrays[2][0, K.F_KIND] == K.FEED_RATE_STOP and feed.rest_time < sum(CHUNKS) * K.TAU_S
    Sk, Ak, Lk = _compare(arrays, f"{contour}/stop")
    assert Ak[0, K.A_STOP_REST] == pytest.approx(feed.rest_time, abs=1e-12)
    print("overshoot (mm)", Ak[0, K.A_OVERSHOOT], "last sample outside the band", Ak[0, K.A_SETTLE_OUT])
    assert Ak[0, K.A_SETTLE_OUT] > feed.rest_time / K.TAU_S  # still settling at the run's end
    assert Ak[0, K.A_OVERSHOOT] > 0.0


def test_twin_bench_astroid_exercises_the_newton_guards(monkeypatch):
    """The bench astroid run (twin alone) takes the Newton CEE's second start (the bumpless
    hand-over) and hits its arc-length window, so the agreement runs above cover both."""
    counts = {"calls": 0, "switched": 0, "clamped": 0}
    newton = twin.newton_cee

    def counting(g, C, px, py, theta, theta_dot, geo_ref, th_state, filt_state, win):
        out = newton(g, C, px, py, theta, theta_dot, geo_ref, th_state, filt_state, win)
        counts["calls"] += 1
        counts["switched"] += bool(out[4])
        counts["clamped"] += bool(0.0 < win < math.inf and abs(out[0] - theta) >= win * (1.0 - 1e-12))
        return out

    monkeypatch.setattr(twin, "newton_cee", counting)
    for case in ("bench-all-on", "bench-max-delay"):
        make_plant, feed = BENCH_CASES[case]
        arrays = _arrays(CONTOURS["astroid"](), make_plant(), CONTROLLERS["ismc"](), feed=feed)
        _run(advance_twin, arrays)
    assert counts["calls"] == 2 * sum(CHUNKS)
    assert counts["switched"] > 0 and counts["clamped"] > 0, counts


def _one_stage(plant, controller=None, contour=None, feed=FEED):
    arrays = _arrays(contour or contours.make("circle", radius=10.0), plant,
                     controller or ControllerConfig(kind="mf-ismc", cee="newton"), feed=feed)
    return [a.copy() for a in arrays]


def test_twin_encoder_truncates_the_motor_position_by_hand():
    """Step 2 through the twin: the encoder counts the motor (not the table) and truncates,
    floor(x/lsb)*lsb, where rounding would give a different count."""
    G, GL, F, P, C, S, A, rng = _one_stage(ideal_plant(encoder_counts_per_mm=8000.0))
    lsb = P[0, K.P_ENC_LSB]
    assert lsb == 1.0 / 8000.0 and P[0, K.P_NOISE] == 0.0
    # motor at 10.0001249 mm (80000.9992 counts) and -0.00004 mm (-0.32 counts); the table elsewhere
    S[0, K.S_POS:K.S_POS + 2] = (10.0001249, -0.00004)
    S[0, K.S_TABLE:K.S_TABLE + 2] = (10.5, 0.25)
    L = np.full((1, 1, K.NL), np.nan)
    advance_twin(1, G, GL, F, P, C, S, A, rng, L, 1)
    px, py = L[0, 0, K.LOG_X], L[0, 0, K.LOG_Y]
    assert px == 80000 * lsb and py == -1 * lsb  # round() would give 80001 and 0 counts
    assert px == pytest.approx(10.0, abs=1e-12) and py == pytest.approx(-0.000125, abs=1e-15)
    assert (S[0, K.S_PMEAS], S[0, K.S_PMEAS + 1]) == (px, py)
    # the exact errors: of the measured (motor) position and of the true table position (circle R = 10)
    assert L[0, 0, K.LOG_ESTAR] == pytest.approx(math.hypot(10.0, 0.000125) - 10.0, rel=1e-6)
    assert (L[0, 0, K.LOG_XT], L[0, 0, K.LOG_YT]) == (10.5, 0.25)
    assert L[0, 0, K.LOG_ESTAR_TRUE] == pytest.approx(math.hypot(10.5, 0.25) - 10.0, rel=1e-12)
    assert S[0, K.S_ESTAR_TRUE] == L[0, 0, K.LOG_ESTAR_TRUE]

    # with interpolation noise the counter truncates the noisy motor position
    plant = ideal_plant(encoder_counts_per_mm=8000.0, encoder_noise_counts=0.3)
    G, GL, F, P, C, S, A, rng = _one_stage(plant)
    S[0, K.S_POS:K.S_POS + 2] = (10.0000625, 0.0000625)  # half a count above 80000 and 0
    state, z0, z1 = normal_pair(int(rng[0]))
    noise = P[0, K.P_NOISE]
    assert noise == 0.3 * lsb
    advance_twin(1, G, GL, F, P, C, S, A, rng, L, 1)
    assert int(rng[0]) == state
    for x, z, col in ((10.0000625, z0, K.LOG_X), (0.0000625, z1, K.LOG_Y)):
        assert L[0, 0, col] == math.floor((x + noise * z) / lsb) * lsb


def test_twin_cee_delay_drive_lag_and_rigid_table_by_hand():
    """Steps 3, 5 and 9 through the twin, sample by sample: the controller's CEE comes from the
    buffer slot written cee_delay samples earlier (zeros before), the CEE derivative is stored
    undelayed, the monitor is not delayed, the drive lags the command, a rigid table moves with
    the motor."""
    d = 3
    plant = ideal_plant(cee_delay_samples=d, drive_bandwidth=2000.0)
    controller = ControllerConfig(kind="vg-ccc", cee="koren", monitor_cee="tangent")
    G, GL, F, P, C, S, A, rng = _one_stage(plant, controller)
    nolog = np.zeros((1, 0, K.NL))
    e_d = math.exp(-2000.0 * K.TAU_S)
    raw, raw_d = [], []
    for m in range(12):
        ud0 = S[0, K.S_UDRIVE:K.S_UDRIVE + 2].copy()
        advance_twin(1, G, GL, F, P, C, S, A, rng, nolog, 0)
        raw.append(S[0, K.S_EPS_PREV:K.S_EPS_PREV + 2].copy())  # eps_raw of sample m
        raw_d.append(S[0, K.S_EPSD:K.S_EPSD + 2].copy())
        slot = K.S_CEEBUF + 4 * (m % (K.MAX_DELAY + 1))
        np.testing.assert_array_equal(S[0, slot:slot + 2], raw[m])
        np.testing.assert_array_equal(S[0, slot + 2:slot + 4], raw_d[m])
        want = raw[m - d] if m >= d else np.zeros(2)
        np.testing.assert_array_equal(S[0, K.S_EPS:K.S_EPS + 2], want)
        u = S[0, K.S_U:K.S_U + 2]  # delay_samples = 0: the applied command is this sample's u
        np.testing.assert_array_equal(S[0, K.S_UDRIVE:K.S_UDRIVE + 2], u + (ud0 - u) * e_d)
        np.testing.assert_array_equal(S[0, K.S_TABLE:K.S_TABLE + 2], S[0, K.S_POS:K.S_POS + 2])
        np.testing.assert_array_equal(S[0, K.S_TABLE_VEL:K.S_TABLE_VEL + 2], S[0, K.S_VEL:K.S_VEL + 2])
    assert np.abs(np.array(raw[d:])).max() > 0.0
    assert np.abs(S[0, K.S_EPS_MON:K.S_EPS_MON + 2]).max() > 0.0  # the monitor ran, undelayed


def test_twin_geometry_matches_contours():
    """The twin's hand-derived r, r', r'' against the project's contour objects (a black box)."""
    th = np.linspace(-7.0, 13.0, 401)
    pts = [[0.0, 0.0], [10.0, 0.0], [12.0, 8.0], [3.0, 10.0], [-4.0, 5.0]]
    for c in (contours.make("circle", radius=10.0), contours.make("hypocycloid", r=10.0, n=4),
              contours.make("hypocycloid", r=3.0, n=5), contours.make("lemniscate", a=10.0),
              contours.make("spline", points=pts), contours.make("spline", points=pts, closed=False)):
        g = [float(x) for x in c.packed()]
        mine = np.array([contour_eval(g, float(t)) for t in th])
        ref = np.concatenate([c.point(th), c.derivative(th), c.second_derivative(th)], axis=1)
        np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-12, err_msg=repr(c))


def test_twin_noise_generator_reference_values():
    # splitmix64 from state 0: the published first outputs of the reference implementation
    s, a = splitmix64(0)
    s, b = splitmix64(s)
    assert (a, b) == (0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4)
    st, z0, z1 = normal_pair(12345)
    assert 0 <= st < 2 ** 64 and math.isfinite(z0) and math.isfinite(z1)


def test_twin_matches_kernel_on_a_toolpath_with_a_planned_feed():
    """A G-code slot (lines, an arc, blended corners) on its jerk-limited profile, bench plant:
    the toolpath geometry and the profile feed of docs/kernel.md, in both implementations."""
    from contour_gym.contours.feed import plan_feed

    path = contours.from_gcode("G1 X2 F1800\nG1 X3 Y0.5\nG3 X3 Y4.5 I0 J2\nG1 X0\n")
    profile = plan_feed(path)
    # the 2,500 samples compared run through the first corner's blend and into the arc
    V = profile.speed_per_rad
    blends = [p for p in path.packed_pieces if p.kind == 2]
    assert profile.state(0.25)[0, 0] > V * blends[1].t1
    for controller in sorted(CONTROLLERS):
        arrays = _arrays(path, bench_plant(), CONTROLLERS[controller](), feed=profile)
        assert arrays[2][0, K.F_KIND] == K.FEED_PROFILE
        _compare(arrays, f"toolpath/{controller}")


# the Newton CEE's options of the paper's reading (contour_gym.paper.cee_reading): Remark 3's warm start,
# a damped step, and no guards, or the guards kept; the monitor is Remark 1's tangent line
NEWTON_READINGS = {
    "previous-damped-plain": NewtonConfig(warm_start="previous", step_fraction=0.45, window_mm=0.0, dual_start=False),
    "previous-damped-guarded": NewtonConfig(warm_start="previous", step_fraction=0.3, iterations=3),
}


@pytest.mark.parametrize("plant", ["lab", "bench-all-on"])
@pytest.mark.parametrize("reading", sorted(NEWTON_READINGS))
@pytest.mark.parametrize("contour", sorted(CONTOURS))
def test_twin_matches_kernel_for_the_warm_start_and_step_fraction_options(contour, reading, plant):
    newton = NEWTON_READINGS[reading]
    controller = ControllerConfig(kind="mf-ismc", gamma=20.0, cee="newton", monitor_cee="tangent", newton=newton)
    if plant == "lab":
        make_plant, feed = lab_plant, FEED
    else:
        make_plant, feed = BENCH_CASES[plant]
    arrays = _arrays(CONTOURS[contour](), make_plant(), controller, feed=feed)
    assert arrays[4][0, K.C_WARM_ADVANCE] == 0.0 and arrays[4][0, K.C_BETA] == newton.step_fraction
    Sk, Ak, _ = _compare(arrays, f"{contour}/{reading}/{plant}")
    # the options change the run (so the agreement above covers code the default runs do not)
    default = _arrays(CONTOURS[contour](), make_plant(), controller.replace(newton=NewtonConfig()), feed=feed)
    Sd, Ad, _, _ = _run(advance_serial, default)
    assert Ak[0, K.A_DELTA_SUM] != Ad[0, K.A_DELTA_SUM]


def test_twin_matches_kernel_with_a_cutting_load():
    """The cutting load (P_CUT_*): on a circle, whose tangent turns through both axes, with windows
    opening and closing inside the compared samples, and on a planned toolpath with a blend."""
    from contour_gym.contours.feed import plan_feed

    plant = bench_plant().replace(cutting_level=(1.2, 0.8), cutting_windows=((0.02, 0.07), (0.07005, 0.12),
                                                                             (0.15, 0.2)))
    for controller in sorted(CONTROLLERS):
        arrays = _arrays(CONTOURS["circle"](), plant, CONTROLLERS[controller]())
        assert arrays[3][0, K.P_CUT_N] == 3
        _compare(arrays, f"cutting circle/{controller}")
    path = contours.from_gcode("G1 X2 F1800\nG1 X3 Y0.5\nG3 X3 Y4.5 I0 J2\nG1 X0\n")
    _compare(_arrays(path, plant, CONTROLLERS["ismc"](), feed=plan_feed(path)), "cutting toolpath/ismc")


def test_twin_matches_kernel_with_a_fixed_spindle_cutting_load():
    """The velocity-dependent cutting load (P_CUT_EXP, P_CUT_VNOM): on the circle, with the table's
    velocity along the tangent below and above the nominal feed (the ramp, then the steady rate)."""
    circle = CONTOURS["circle"]()
    v_nom = FEED.omega * circle.length() / (2.0 * math.pi)
    plant = bench_plant().replace(cutting_level=(1.2, 0.8), cutting_windows=((0.0, 0.07), (0.09, 0.2)),
                                  cutting_exponent=0.75, cutting_feed=0.9 * v_nom)
    for controller in sorted(CONTROLLERS):
        arrays = _arrays(circle, plant, CONTROLLERS[controller]())
        assert arrays[3][0, K.P_CUT_EXP] == 0.75
        _compare(arrays, f"fixed-spindle circle/{controller}")
        # the option changes the run (the agreement covers the power's code)
        Sk, Ak, _, _ = _run(advance_serial, arrays)
        Sc, Ac, _, _ = _run(advance_serial, _arrays(circle, plant.replace(cutting_exponent=0.0),
                                                     CONTROLLERS[controller]()))
        assert Ak[0, K.A_ABSU_SUM] != Ac[0, K.A_ABSU_SUM]
