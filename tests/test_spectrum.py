"""The oscillation metric against synthetic commands whose line is known."""
import numpy as np
import pytest

from contour_gym.sim.spectrum import command_line, oscillation

DT = 1e-4


def _command(n, amp, freq, rng):
    t = np.arange(n) * DT
    # a circle's own command (large, 0.5 Hz), a friction-like offset, noise, and the line
    return (3.0 * np.sin(2 * np.pi * 0.5 * t) + 0.4 + 0.01 * rng.standard_normal(n)
            + amp * np.sin(2 * np.pi * freq * t + 0.7))


@pytest.mark.parametrize("amp, freq", [(1.03, 178.0), (0.2, 61.3), (0.5, 436.7), (0.05, 1733.1)])
def test_known_sine_recovered_to_two_percent(amp, freq):
    rng = np.random.default_rng(1)
    got_amp, got_freq = command_line(_command(20_000, amp, freq, rng), DT)
    assert got_amp == pytest.approx(amp, rel=0.02)
    assert got_freq == pytest.approx(freq, rel=0.02)


def test_line_outside_band_is_not_reported():
    rng = np.random.default_rng(2)
    u = _command(20_000, 2.0, 30.0, rng)  # a strong 30 Hz line, below the band
    amp, _ = command_line(u, DT)
    assert amp < 0.05


def test_two_axes_report_the_larger_line():
    rng = np.random.default_rng(3)
    u = np.stack([_command(10_000, 0.3, 200.0, rng), _command(10_000, 0.8, 300.0, rng)], axis=1)
    out = oscillation(u, DT)
    assert out["oscillation_axis"] == 1.0
    assert out["oscillation_v"] == pytest.approx(0.8, rel=0.02)
    assert out["oscillation_hz"] == pytest.approx(300.0, rel=0.02)


@pytest.mark.parametrize("kwargs, word", [
    (dict(u=np.zeros(10), dt=DT), "256"),
    (dict(u=np.full(1000, np.nan), dt=DT), "finite"),
    (dict(u=np.zeros(1000), dt=0.0), "dt"),
    (dict(u=np.zeros(1000), dt=DT, band_hz=(100.0, 9000.0)), "band_hz"),
])
def test_bad_input_named(kwargs, word):
    with pytest.raises(ValueError, match=word):
        command_line(**kwargs)
