"""The zero-order-hold axis step against independent truths: a fine RK4 integration, and stick-slip rules."""
import numpy as np
import pytest

from contour_gym.kernels.plant import zoh_axis

TAU_S = 1e-4


def rk4_axis(p, v, u, k, tau, dt, steps=20000):
    """Fourth-order Runge-Kutta of dp/dt = v, dv/dt = -v/tau + k/tau u (no friction)."""
    h = dt / steps

    def f(state):
        return np.array([state[1], -state[1] / tau + k / tau * u])

    s = np.array([p, v], dtype=float)
    for _ in range(steps):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


@pytest.mark.parametrize(
    "p, v, u, k, tau",
    [
        (0.0, 0.0, 3.0, 28.2, 0.11),
        (1.5, 40.0, -7.0, 41.8, 0.17),
        (-2.0, -15.0, 9.5, 28.2 * 0.8, 0.11 * 1.3),
        (0.3, 200.0, -10.0, 41.8, 0.02),
    ],
)
def test_zoh_matches_fine_integration_without_friction(p, v, u, k, tau):
    for dt in (TAU_S, 50 * TAU_S):
        got = zoh_axis(p, v, u, k, tau, 0.0, 0.0, 0.0, dt, np.exp(-dt / tau))
        want = rk4_axis(p, v, u, k, tau, dt)
        assert abs(got[0] - want[0]) < 1e-9
        assert abs(got[1] - want[1]) < 1e-9 * max(1.0, abs(want[1]))


def test_zoh_crossing_zero_without_friction_is_the_linear_solution():
    # with no friction, stopping at v = 0 and restarting from rest is the same ODE
    p, v, u, k, tau, dt = 0.0, 0.05, -10.0, 41.8, 0.17, 1e-3
    got = zoh_axis(p, v, u, k, tau, 0.0, 0.0, 0.0, dt, np.exp(-dt / tau))
    want = rk4_axis(p, v, u, k, tau, dt)
    assert abs(got[0] - want[0]) < 1e-9 and abs(got[1] - want[1]) < 1e-9


@pytest.mark.parametrize("u", [-0.91, -0.5, 0.0, 0.3, 0.84])
def test_axis_at_rest_sticks_inside_the_friction_band(u):
    p, v = 1.25, 0.0
    for _ in range(1000):
        p, v = zoh_axis(p, v, u, 28.2, 0.11, 0.84, 0.91, 0.0, TAU_S, np.exp(-TAU_S / 0.11))
    assert p == 1.25 and v == 0.0


@pytest.mark.parametrize("u, sign", [(0.85, 1.0), (-0.92, -1.0), (5.0, 1.0)])
def test_axis_breaks_away_outside_the_band(u, sign):
    p, v = zoh_axis(0.0, 0.0, u, 28.2, 0.11, 0.84, 0.91, 0.0, TAU_S, np.exp(-TAU_S / 0.11))
    assert np.sign(v) == sign and np.sign(p) == sign


def test_moving_axis_feels_the_opposing_level():
    # v > 0 with u = 2 V: the net input is u - f_pos; compare with the frictionless step at u - f_pos
    k, tau = 28.2, 0.11
    d = np.exp(-TAU_S / tau)
    got = zoh_axis(0.0, 10.0, 2.0, k, tau, 0.84, 0.91, 0.0, TAU_S, d)
    want = zoh_axis(0.0, 10.0, 2.0 - 0.84, k, tau, 0.0, 0.0, 0.0, TAU_S, d)
    assert got == want
    got = zoh_axis(0.0, -10.0, -2.0, k, tau, 0.84, 0.91, 0.0, TAU_S, d)
    want = zoh_axis(0.0, -10.0, -2.0 + 0.91, k, tau, 0.0, 0.0, 0.0, TAU_S, d)
    assert got == want


def test_velocity_never_changes_sign_inside_a_sample_and_stops_exactly():
    rng = np.random.default_rng(7)
    k, tau = 28.2, 0.11
    for _ in range(2000):
        v0 = rng.uniform(-0.5, 0.5)
        u = rng.uniform(-3.0, 3.0)
        dt = rng.uniform(1e-5, 1e-3)
        p1, v1 = zoh_axis(0.0, v0, u, k, tau, 0.84, 0.91, 0.0, dt, np.exp(-dt / tau))
        # a sign change is only allowed through rest and a break-away beyond the other level
        if v0 > 0 and v1 < 0:
            assert u < -0.91
        if v0 < 0 and v1 > 0:
            assert u > 0.84
        if v0 != 0 and v1 == 0:
            assert -0.91 <= u <= 0.84


def test_stop_inside_a_sample_against_fine_integration_with_friction():
    # decelerating axis with u inside the band: the exact stop time and position from the
    # frictionless formula with the opposing level, versus a fine explicit integration
    k, tau, f_pos, f_neg = 28.2, 0.11, 0.84, 0.91
    p0, v0, u = 0.0, 0.2, 0.0
    dt = 1e-3
    got = zoh_axis(p0, v0, u, k, tau, f_pos, f_neg, 0.0, dt, np.exp(-dt / tau))
    # fine integration of dv/dt = -v/tau + k/tau (u - f_pos) until v reaches 0, then rest
    steps = 200000
    h = dt / steps
    p, v = p0, v0
    for _ in range(steps):
        if v <= 0.0:
            v = 0.0
            break
        a = -v / tau + k / tau * (u - f_pos)
        # midpoint step
        vm = v + 0.5 * h * a
        am = -vm / tau + k / tau * (u - f_pos)
        p += h * vm
        v += h * am
    assert got[1] == 0.0
    assert abs(got[0] - p) < 1e-9
