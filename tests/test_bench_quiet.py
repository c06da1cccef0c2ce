"""The bench preset does not sing (issue 22): no command line of 0.15 V or more between 50 Hz
and 2 kHz under the paper's gains, the shipped tuned gains or VG-CCC on R_pi K=8 and R_2pi K=4,
and the tuned gains' loops keep a positive margin."""
import json
import os

import pytest

from contour_gym import contours
from contour_gym.sim.batch import Batch, StageSpec
from contour_gym.sim.cases import REFERENCE_SETS
from contour_gym.sim.config import ControllerConfig, FeedConfig, bench_plant
from contour_gym.sim.trace_metrics import trace_metrics

TUNED = os.path.join(os.path.dirname(__file__), "..", "contour_gym", "shipped", "tuned_gains.json")


def _controllers():
    with open(TUNED) as fh:
        gains = json.load(fh)["gains"]
    return {"paper's gains": ControllerConfig(kind="mf-ismc"), "VG-CCC": ControllerConfig(kind="vg-ccc"),
            "tuned gains": ControllerConfig(kind="mf-ismc", **gains)}


def test_no_limit_cycle_on_the_bench():
    cases = [c for c in REFERENCE_SETS["R_pi"] if c[0] == 8] + [c for c in REFERENCE_SETS["R_2pi"] if c[0] == 4]
    specs, labels = [], []
    for name, controller in _controllers().items():
        for k_, omega, radius in cases:
            specs.append(StageSpec(contours.make("circle", radius=radius), FeedConfig(omega=omega), bench_plant(),
                                   controller))
            labels.append(f"{name}, K = {k_}, omega = {omega:.3g} rad/s")
    batch = Batch(specs, parallel=True)
    logs = batch.run(log_every=1)
    for label, spec, log in zip(labels, specs, logs):
        m = trace_metrics(log, spec.contour, spec.feed)
        assert m["oscillation_v"] < 0.15, f"{label}: {m['oscillation_v']:.3f} V at {m['oscillation_hz']:.0f} Hz"


@pytest.mark.parametrize("name", ["tuned gains", "VG-CCC"])
def test_the_tuned_gains_and_vg_keep_positive_margins_on_the_bench(name):
    from contour_gym.sim.margins import axis_margins, margin_summary

    summary = margin_summary(axis_margins(_controllers()[name], bench_plant()))
    assert summary["gain_margin_db"] > 0.0 and summary["phase_margin_deg"] > 0.0, summary
