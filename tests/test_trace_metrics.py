"""Trace metrics of kernel runs: the same samples as the accumulators, the constant-feed window."""
import math

import numpy as np
import pytest

from contour_gym import contours
from contour_gym.contours.feed import plan_feed
from contour_gym.kernels import layout as K
from contour_gym.sim.batch import Batch, StageSpec
from contour_gym.sim.config import ControllerConfig, FeedConfig, bench_plant
from contour_gym.sim.path_deviation import path_deviation
from contour_gym.sim.spectrum import oscillation
from contour_gym.sim.trace_metrics import constant_feed_window, trace_metrics


@pytest.fixture(scope="module")
def circle_run():
    """The paper's gains on the bench, r = 20 mm at 20 pi mm/s (R_pi K = 4), every sample logged."""
    curve, feed = contours.make("circle", radius=20.0), FeedConfig(omega=math.pi)
    batch = Batch([StageSpec(curve, feed, bench_plant(), ControllerConfig())])
    log = batch.run(log_every=1)[0]
    return curve, feed, log, batch.metrics()[0]


def test_the_traced_side_is_the_accumulators_true_contour_error(circle_run):
    curve, feed, log, acc = circle_run
    m = trace_metrics(log, curve, feed)
    counted = log[log[:, K.LOG_T] >= feed.ramp_time]
    assert counted.shape[0] == acc["samples"]  # the accumulators' samples, no more, no fewer
    # recomputed from the true positions by the contours' exact distance, not the kernel's, over
    # the arc the trace covers after the ramp (a circle's foot parameter is the polar angle)
    xy = counted[:, [K.LOG_XT, K.LOG_YT]]
    angle = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
    own = path_deviation(curve, xy, (angle[0], angle[-1]))
    assert own["traced_to_path_max"] == pytest.approx(acc["contour_error_true_max"], rel=1e-9)
    assert m["path_deviation_max"] == pytest.approx(own["path_deviation_max"], rel=1e-9)
    assert m["path_deviation_max"] >= acc["contour_error_true_max"]  # two-sided is never less
    assert 0.0 < m["path_deviation_mean"] < m["path_deviation_max"]


def test_oscillation_is_the_spectrum_of_the_constant_feed_commands(circle_run):
    curve, feed, log, _ = circle_run
    m = trace_metrics(log, curve, feed)
    steady = log[log[:, K.LOG_T] >= feed.ramp_time]
    want = oscillation(steady[:, [K.LOG_U1, K.LOG_U2]], K.TAU_S)
    assert m["oscillation_v"] == want["oscillation_v"] and m["oscillation_hz"] == want["oscillation_hz"]
    assert 50.0 <= m["oscillation_hz"] <= 2000.0


def test_planned_feed_window_leaves_out_the_start_and_the_stop():
    path = contours.polyline(np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 20.0]]), blend_tolerance=0.01)
    feed = plan_feed(path, feedrate=40.0)
    start, end = constant_feed_window(feed)
    t = np.arange(0.0, feed.duration, 1e-4)
    speed = feed.state(t)[:, 1]
    accel = feed.state(t)[:, 2]
    assert 0.0 < start < end < feed.duration
    # rest to cruise before the window, cruise to rest after it
    assert speed[t < start].max() <= speed[(t >= start) & (t < end)].max() + 1e-9
    assert np.abs(accel[t < start]).max() > 0.0 and np.abs(accel[t >= end]).max() > 0.0
    first = (t >= start) & (t < start + 0.01)
    assert np.abs(accel[first]).max() == 0.0  # it opens on a stretch at constant speed
    assert constant_feed_window(FeedConfig(ramp_time=0.3)) == (0.3, math.inf)


def test_a_sparse_log_is_refused(circle_run):
    curve, feed, _, _ = circle_run
    batch = Batch([StageSpec(curve, feed, bench_plant(), ControllerConfig())])
    sparse = batch.run(log_every=10)[0]
    with pytest.raises(ValueError, match="log_every"):
        trace_metrics(sparse, curve, feed)


def test_env_reports_the_core_trace_metrics_when_asked():
    """Circle-v1 with trace_metrics: the last info["metrics"] holds the trace metrics of the core's
    own run of the same stage (zero actions keep the paper's gains); without it, none of them."""
    import gymnasium as gym

    import contour_gym  # noqa: F401  (registers the ids)
    from contour_gym.sim.trace_metrics import TRACE_KEYS

    infos = {}
    for flag in (False, True):
        env = gym.make("contour_gym/Circle-v1", trace_metrics=flag)
        env.reset(seed=3)
        while True:
            _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
            if term or trunc:
                break
        infos[flag] = info["metrics"]
        task = env.unwrapped.task
    assert not set(TRACE_KEYS) & set(infos[False])
    spec = task.batch.specs[0]
    core = Batch([StageSpec(spec.contour, spec.feed, spec.plant, spec.controller, spec.seed)])
    want = trace_metrics(core.run(log_every=1)[0], spec.contour, spec.feed)
    for key in TRACE_KEYS:
        assert infos[True][key] == want[key], key
    assert {k: infos[True][k] for k in infos[False]} == infos[False]  # the rest as without it
