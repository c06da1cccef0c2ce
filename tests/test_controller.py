"""ISMC in the linear case against the analytic closed-loop poles of (20)-(23).

With no friction, no quantization, the nominal plant and gamma = 0, the error
dynamics of each axis are linear and independent of the reference. In the
boundary layer (|sigma| < mu), substitution of (20) into (17)-(18) gives
  d/dt sigma = -(k kappa / tau) sigma + (k / tau) d_tilde,  d/dt d_hat = -c sigma,
  d/dt p = sigma - a p - b q,  d/dt q = -b q + sigma,
so the poles are -a, -b and the roots of s^2 + (k kappa / tau) s + c k / tau.
The test measures them from the simulated loop: the map of a small state
perturbation over 100 samples, whose eigenvalues are exp(s * 100 tau_s).
"""
import numpy as np
import pytest

from contour_gym import contours
from contour_gym.sim.config import ControllerConfig, FeedConfig, ideal_plant
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec

LINEAR_PLANT = ideal_plant(friction_pos=0.0, friction_neg=0.0, dac_bits=0, encoder_counts_per_mm=0.0)
STATE_COLUMNS = lambda ax: [K.S_POS + ax, K.S_VEL + ax, K.S_Q + ax, K.S_DHAT + ax]  # noqa: E731


def measured_poles(a, b, kappa, c, axis, n=100, h=1e-7):
    ctrl = ControllerConfig(kind="ismc", a=a, b=b, kappa=kappa, c=c)
    spec = StageSpec(contours.make("circle", radius=10.0), FeedConfig(omega=np.pi), LINEAR_PLANT, ctrl)
    base = Batch([spec])
    base.advance(5000)  # past the start ramp: the reference moves, sigma is in the boundary layer
    assert np.all(abs(base.S[0, K.S_SIGMA:K.S_SIGMA + 2]) < 0.1 * np.array(ctrl.mu))
    cols = STATE_COLUMNS(axis)

    def advanced(delta):
        b2 = Batch([spec])
        b2.S[:] = base.S
        b2.S[0, cols] += delta
        b2.advance(n)
        return b2.S[0, cols]

    ref = advanced(np.zeros(4))
    jac = np.column_stack([(advanced(h * np.eye(4)[j]) - ref) / h for j in range(4)])
    z = np.linalg.eigvals(jac)
    return np.sort(np.log(z.astype(complex)).real / (n * K.TAU_S))


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("a, b", [(20.0, 35.0), (20.0, 60.0)])
def test_error_poles_at_minus_a_and_minus_b(axis, a, b):
    k, tau = LINEAR_PLANT.k[axis], LINEAR_PLANT.tau[axis]
    kappa, c = 4.0, 50.0
    poles = measured_poles(a, b, kappa, c, axis)
    block = np.sort(np.roots([1.0, k * kappa / tau, c * k / tau]).real)
    expected = np.sort(np.concatenate([[-a, -b], block]))
    for want in (-a, -b):
        got = poles[np.argmin(abs(poles - want))]
        assert abs(got - want) < 0.01 * abs(want), (poles, expected)
    # the sliding-variable and adaptation block, from the same substitution; its fast pole
    # (about -1000 1/s, s tau_s = 0.1) carries the sampling's O(s tau_s) shift, hence 10 %
    for want in block:
        got = poles[np.argmin(abs(poles - want))]
        assert abs(got - want) < 0.10 * abs(want), (poles, expected)


def test_switching_condition_21_bounds_the_error_under_a_constant_disturbance():
    # kappa above the bound of (21) keeps sigma in the boundary layer without adaptation
    k, tau, mu, b = 28.2, 0.11, 0.125, 20.0
    M = 0.5  # V of external disturbance on both axes
    kappa_needed = (k * M) / (mu * k) + b * tau / k
    plant = LINEAR_PLANT.replace(disturbance_level=(M, M))
    errs = []
    for kappa in (1.1 * kappa_needed, 0.3 * kappa_needed):
        ctrl = ControllerConfig(kind="ismc", kappa=kappa, c=0.0)
        batch = Batch([StageSpec(contours.make("circle", radius=10.0), FeedConfig(omega=np.pi), plant, ctrl)])
        batch.run()
        errs.append(batch.metrics()[0]["tracking_rms"])
    assert errs[0] < errs[1]
