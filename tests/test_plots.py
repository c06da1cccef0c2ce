"""Plot helpers checked on hand-made inputs."""
import numpy as np


def test_a_gain_staircase_ends_where_the_run_ends():
    """baselines.plots.gain_steps: a 10 s decision on a run logged to 2.5 s is drawn to 2.5 s;
    10 ms decisions on a run logged past them keep their own periods."""
    from baselines.plots import gain_steps
    from contour_gym.kernels import layout as K

    log = np.full((6, K.LOG_T + 1), np.nan)
    log[:, K.LOG_T] = np.linspace(0.0, 2.5, 6)
    time, values = gain_steps(np.array([4.4]), 10.0, log)
    np.testing.assert_allclose(time, [0.0, 2.5])
    np.testing.assert_allclose(values, [4.4, 4.4])
    time, values = gain_steps(np.array([1.0, 2.0, 3.0]), 0.01, log)
    np.testing.assert_allclose(time, [0.0, 0.01, 0.02, 0.03])
    np.testing.assert_allclose(values, [1.0, 2.0, 3.0, 3.0])
    time, _ = gain_steps(np.array([1.0, 2.0]), 10.0, log[:0])  # no log: whole periods
    np.testing.assert_allclose(time, [0.0, 10.0, 20.0])


def test_a_decision_period_is_titled_in_ms_below_a_second_and_in_s_from_one_up():
    from baselines.plots import period_label

    assert [period_label(p) for p in (0.0001, 0.01, 0.1, 1.0, 10.0)] == ["0.1 ms", "10 ms", "100 ms", "1 s", "10 s"]
