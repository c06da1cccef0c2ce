"""The plain-Python twin (kernels/twin.py, written from docs/kernel.md) against the jitted loop.

Both implementations start from identical copies of the arrays the project's own
builders make (config.*.pack() through simulate.Batch, stage at rest at r(theta0)) and
run 2,500 samples in two calls (to cross the call boundary); S, A and the log must
agree to rtol 1e-9 (atol 1e-12 for values near zero) and the noise state exactly.
The kernel is called as a black box only.

Two rounding orders the spec leaves open had to be chosen for 1e-9 agreement on the
astroid (its cusp at theta = 0 is where every run starts, and there the Newton CEE
works on a floored Hessian, amplifying last-bit differences by ~1e4 per sample):
  * the feed ramp: the kernel forms the polynomial in x first, theta = th0 +
    (w*T)*(x*x*x*x*(2.5 + ...)), theta_dot = w*(x*x*x*(10 + ...)); the literal left-to-right
    reading of the spec's "w*T*x^4*(...)" differs in the last bit and makes the
    astroid/ismc cases fail (first at sample 5 of the lab case, S_THETA_HAT);
  * the hypocycloid derivatives: r m (cos t - cos m t), not r (m cos t - m cos m t).
The twin's own lemniscate derivatives (closed forms) differ from the kernel's in the last
bits; that case agrees to ~1e-11.
"""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.config import ControllerConfig, FeedConfig, NewtonConfig, ideal_plant, lab_plant
from contour_gym.kernels import layout as K
from contour_gym.kernels.loop import advance_serial
from contour_gym.kernels.twin import advance_twin, contour_eval, normal_pair, splitmix64
from contour_gym.simulate import Batch, StageSpec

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


def _compare(arrays, label):
    Sk, Ak, rk, Lk = _run(advance_serial, arrays)
    St, At, rt, Lt = _run(advance_twin, arrays)
    assert Sk[0, K.S_M] == sum(CHUNKS) and Sk[0, K.S_STATUS] == K.STATUS_RUNNING, "the kernel run stopped early"
    assert Ak[0, K.A_COUNT] > 0, "no sample reached the metrics"
    ok = (np.allclose(St, Sk, rtol=RTOL, atol=ATOL)
          and np.allclose(At, Ak, rtol=RTOL, atol=ATOL)
          and np.allclose(Lt, Lk, rtol=RTOL, atol=ATOL, equal_nan=True)
          and np.array_equal(rt, rk))
    report = (f"{label}: max rel diff S {_max_rel(St, Sk):.3g}, A {_max_rel(At, Ak):.3g}, "
              f"log {_max_rel(Lt, Lk):.3g}, rng equal {bool(np.array_equal(rt, rk))}")
    print(report)
    if not ok:
        pytest.fail(report + "\n" + _first_difference(arrays, sum(CHUNKS)))
    assert not np.isnan(Lk).any(), "every log row should be written"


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
