"""The program preview (env kwarg ``program_preview``): the run's peak feedrate, curvature and
normal acceleration in the observation, against analytic values and a finite-difference twin."""
import math

import gymnasium as gym
import numpy as np
import pytest

import contour_gym  # noqa: F401  (registers the ids)
from contour_gym.kernels.program_features import PROGRAM_FEATURE_NAMES


def preview_of(env_id="contour_gym/Contouring-v1", seed=0, **kwargs):
    env = gym.make(env_id, program_preview=True, **kwargs)
    obs, info = env.reset(seed=seed)
    names = env.unwrapped.task.obs_names
    assert names[-3:] == list(PROGRAM_FEATURE_NAMES)
    return obs[-3:].astype(float), env, info


@pytest.mark.parametrize("radius,omega", [(10.0, math.pi), (7.5, 2 * math.pi), (37.5, math.pi)])
def test_circle_peaks_are_the_analytic_ones(radius, omega):
    got, _, _ = preview_of(radius=radius, omega=omega)
    kappa_r0 = 10.0 / radius
    want = [radius * omega / 100.0, kappa_r0 / (1 + kappa_r0), radius * omega ** 2 / 1000.0]
    np.testing.assert_allclose(got, want, rtol=1e-6)


def finite_difference_peaks(curve, omega, ramp, duration, dt=2e-5):
    """Peaks of |v|, |v x a| / |v| from the reference position differenced in time, with
    theta(t) integrated from the ramp's rate law (quintic smoothstep) by the trapezoid rule.
    Samples below 1 % of the peak speed are left out of the acceleration: at a cusp the
    difference quotient turns through 180 degrees in one step, while the true normal
    acceleration there goes to zero (the astroid's is 3 A |sin t cos t| omega^2)."""
    t = np.arange(0.0, duration, dt)
    x = np.clip(t / ramp, 0.0, 1.0)
    rate = omega * x ** 3 * (10 - 15 * x + 6 * x * x)
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])
    p = curve.point(theta)
    v = np.gradient(p, dt, axis=0)
    a = np.gradient(v, dt, axis=0)
    speed = np.hypot(v[:, 0], v[:, 1])
    cross = np.abs(v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0])
    speed, cross = speed[2:-2], cross[2:-2]
    moving = speed > 0.01 * speed.max()
    return speed.max(), (cross[moving] / speed[moving]).max()


# peak bounded curvature: 1 at a cusp; Bernoulli's lemniscate of half-width A peaks at 3 / A
@pytest.mark.parametrize("contour,kwargs,curvature", [("astroid", {"a": 40.0}, 1.0),
                                                      ("lemniscate", {"a": 30.0}, 0.5),
                                                      ("hypocycloid", {"r": 6.0, "n": 5}, 1.0)])
def test_peaks_match_a_finite_difference_twin(contour, kwargs, curvature):
    got, env, info = preview_of(contour=contour, contour_kwargs=kwargs)
    scenario = env.unwrapped.task.scenarios[0]
    speed, accel = finite_difference_peaks(scenario.contour, scenario.feed.omega, scenario.feed.ramp_time,
                                           scenario.feed.duration)
    # the env reads 2000 times over the run; the peaks of a smooth reference are flat
    if contour == "astroid":
        assert got[2] == pytest.approx(1.5 * 40.0 * math.pi ** 2 / 1000.0, rel=1e-4)  # 3 A / 2 omega^2
    assert got[0] == pytest.approx(speed / 100.0, rel=2e-3)
    assert got[2] == pytest.approx(accel / 1000.0, rel=2e-2)
    assert got[1] == pytest.approx(curvature, abs=2e-3)


def test_preview_is_fixed_in_an_episode_and_redrawn_at_reset():
    env = gym.make("contour_gym/Randomized-v1", program_preview=True)
    obs, _ = env.reset(seed=3)
    first = obs[-3:].copy()
    for _ in range(30):
        obs, *_ = env.step(env.action_space.sample())
        np.testing.assert_array_equal(obs[-3:], first)
    seen = {tuple(env.reset()[0][-3:]) for _ in range(8)}
    assert len(seen) > 4  # different draws, different programs


def test_local_columns_are_unchanged_by_the_preview():
    plain = gym.make("contour_gym/Randomized-v1")
    with_preview = gym.make("contour_gym/Randomized-v1", program_preview=True)
    a, _ = plain.reset(seed=5)
    b, _ = with_preview.reset(seed=5)
    np.testing.assert_array_equal(a, b[:-3])
    rng = np.random.default_rng(0)
    for _ in range(40):
        action = rng.uniform(-1, 1, plain.action_space.shape).astype(np.float32)
        a, ra, *_ = plain.step(action)
        b, rb, *_ = with_preview.step(action)
        np.testing.assert_array_equal(a, b[:-3])
        assert ra == rb


def test_vector_env_autoreset_reads_the_new_program():
    venv = gym.make_vec("contour_gym/Randomized-v1", num_envs=2, vectorization_mode="vector_entry_point",
                        program_preview=True)
    obs, _ = venv.reset(seed=1)
    task = venv.unwrapped.task
    before = obs[0, -3:].copy()
    done = False
    for _ in range(1000):
        obs, _, term, trunc, _ = venv.step(venv.action_space.sample())
        if done:  # Gymnasium's next-step autoreset: this is stage 0's first observation
            break
        done = bool(term[0] or trunc[0])
    assert done
    assert not np.array_equal(obs[0, -3:], before)
    s = task.scenarios[0]
    speed, accel = finite_difference_peaks(s.contour, s.feed.omega, s.feed.ramp_time, s.feed.duration)
    assert obs[0, -3] == pytest.approx(speed / 100.0, rel=2e-3)
    assert obs[0, -1] == pytest.approx(accel / 1000.0, rel=2e-2)


def test_bad_flag_names_the_parameter():
    with pytest.raises(ValueError, match="program_preview"):
        gym.make("contour_gym/Contouring-v1", program_preview=1)
