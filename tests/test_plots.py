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


def _circle_log(radius_mm, omega_rad_s, seconds, lag_mm=0.002):
    """A 1 kHz log of a run around a circle at omega: the reference on it, the position lagging
    ``lag_mm`` inside it."""
    from contour_gym.kernels import layout as K

    t = np.arange(0.0, seconds, 1e-3)
    log = np.full((len(t), K.LOG_ESTAR_TRUE + 1), np.nan)
    log[:, K.LOG_T] = t
    log[:, K.LOG_XR], log[:, K.LOG_YR] = radius_mm * np.cos(omega_rad_s * t), radius_mm * np.sin(omega_rad_s * t)
    log[:, K.LOG_X] = (radius_mm - lag_mm) * np.cos(omega_rad_s * t)
    log[:, K.LOG_Y] = (radius_mm - lag_mm) * np.sin(omega_rad_s * t)
    return log


def test_switches_are_marked_at_the_reference_position_of_their_times():
    from baselines.plots import switch_marks

    radius, omega = 10.0, 2.0
    log = _circle_log(radius, omega, 2.0)
    style = {"color": "C1", "marker": "s"}
    times = [0.3105, 1.2]  # one between two log rows
    marks = switch_marks("agent:x", {"log": log, "gain_switch_times_s": times}, style)
    truth = radius * np.column_stack([np.cos(omega * np.array(times)), np.sin(omega * np.array(times))])
    # linear interpolation between 1 ms rows: within (omega * 1 ms)^2 / 8 of the radius
    np.testing.assert_allclose(marks.xy_mm, truth, rtol=0, atol=radius * (omega * 1e-3) ** 2 / 8 * 1.01)
    assert (marks.color, marks.marker) == ("C1", "s") and "agent:x (2 gain switches" in marks.label
    assert "(1 gain switch:" in switch_marks("p", {"log": log, "gain_switch_times_s": [0.5]}, style).label
    assert switch_marks("p", {"log": log, "gain_switch_times_s": []}, style) is None
    assert switch_marks("p", {"log": log}, style) is None  # a trace of an earlier version


def test_the_path_plot_draws_the_marks_in_their_panel_and_names_them_in_the_legend(tmp_path, monkeypatch):
    import contour_gym.viz.paths as paths
    from contour_gym.contours import Circle

    figures = []
    monkeypatch.setattr(paths, "save_png", lambda fig, path, title=None: figures.append(fig))
    log = _circle_log(10.0, 2.0, 3.2)
    xy = np.array([[10.0, 0.0], [0.0, 10.0]])
    marks = {"b": paths.PathMarks(xy, "b (2 gain switches)", "C1", "D"),
             "c": paths.PathMarks(xy[:1], "c (1 gain switch)", "C2")}  # c has no panel: left out
    paths.plot_paths(str(tmp_path / "p.png"), Circle(10.0), {"a": log, "b": log}, "t", marks)
    fig = figures[0]
    panel_a, panel_b = fig.axes[:2]
    drawn = [ln for ln in panel_b.lines if ln.get_marker() == "D"]
    assert len(drawn) == 1 and np.array_equal(np.column_stack(drawn[0].get_data()), xy)
    assert drawn[0].get_color() == "C1" and drawn[0].get_linestyle() == "None"
    assert not [ln for ln in panel_a.lines if ln.get_marker() not in ("None", "", None)]
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "b (2 gain switches)" in texts and not any(t.startswith("c (") for t in texts)
    import matplotlib.pyplot as plt

    plt.close(fig)
