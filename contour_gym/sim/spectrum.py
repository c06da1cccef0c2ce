"""The largest spectral line of a drive command: how a control engineer sees a limit cycle.

A closed loop near its stability edge sings: the command carries a sine at a fixed frequency
that no contour asks for. Its amplitude (V, the sine's peak) and frequency (Hz) are read from
the command's spectrum over a band that excludes the contour's own low harmonics (a circle at
feed is below 10 Hz) and the sample-rate effects (>2 kHz of the 5 kHz Nyquist limit).

The spectrum is taken with a Hann window on the mean- and trend-removed command, zero-padded
eight-fold so a line between two bins loses under 1 % of its height (Hann's scalloping is 15 %
without padding): a sine of amplitude A reads A (2 |X| / sum of the window) to about 1 %.
"""
from typing import Dict, Tuple

import numpy as np

#: the band of the oscillation metric (Hz): above a contour's harmonics, below the sample effects
BAND_HZ = (50.0, 2000.0)
#: zero-padding factor of the transform (a line then lies within 1/16 bin of a padded bin)
PAD = 8
#: fewest samples a spectrum is taken over (a 50 Hz line needs several periods to be a line)
MIN_SAMPLES = 256


def amplitude_spectrum(u: np.ndarray, dt: float) -> Tuple[np.ndarray, np.ndarray]:
    """(frequencies in Hz, sine amplitudes in V) of one command signal u (V, one value per
    sample of dt s): Hann window on the mean- and trend-removed signal, padded PAD-fold."""
    u = np.asarray(u, dtype=float)
    if u.ndim != 1 or u.size < MIN_SAMPLES:
        raise ValueError(f"u must be a 1-D command of at least {MIN_SAMPLES} samples, got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        raise ValueError("u must be finite (a diverged run has no spectrum)")
    if not dt > 0.0:
        raise ValueError(f"dt = {dt!r} is outside the allowed range (0, inf) s")
    n = u.size
    t = np.arange(n)
    detrended = u - np.polyval(np.polyfit(t, u, 1), t)
    window = np.hanning(n)
    size = 1 << int(np.ceil(np.log2(PAD * n)))
    spectrum = np.abs(np.fft.rfft(detrended * window, size)) * (2.0 / window.sum())
    return np.fft.rfftfreq(size, dt), spectrum


def command_line(u: np.ndarray, dt: float, band_hz: Tuple[float, float] = BAND_HZ) -> Tuple[float, float]:
    """The largest line of one command signal u (V, one value per sample of dt s) in band_hz:
    returns (amplitude in V, the sine's peak; frequency in Hz)."""
    freqs, spectrum = amplitude_spectrum(u, dt)
    lo, hi = float(band_hz[0]), float(band_hz[1])
    nyquist = 0.5 / dt
    if not 0.0 <= lo < hi <= nyquist:
        raise ValueError(f"band_hz = {band_hz!r} is outside the allowed range 0 <= low < high <= {nyquist:g} Hz")
    inside = (freqs >= lo) & (freqs <= hi)
    if not np.any(inside):
        raise ValueError(f"band_hz = {band_hz!r} holds no frequency of a {len(u)}-sample spectrum")
    k = int(np.argmax(np.where(inside, spectrum, -1.0)))
    return float(spectrum[k]), float(freqs[k])


def oscillation(u_xy: np.ndarray, dt: float, band_hz: Tuple[float, float] = BAND_HZ) -> Dict[str, float]:
    """The largest command line over both axes of u_xy (n, 2) in V: oscillation_v (V, peak),
    oscillation_hz and oscillation_axis (0 = x, 1 = y)."""
    u_xy = np.asarray(u_xy, dtype=float)
    if u_xy.ndim != 2 or u_xy.shape[1] != 2:
        raise ValueError(f"u_xy must have shape (n, 2), got {u_xy.shape}")
    lines = [command_line(u_xy[:, axis], dt, band_hz) for axis in (0, 1)]
    axis = int(np.argmax([amp for amp, _ in lines]))
    return {"oscillation_v": lines[axis][0], "oscillation_hz": lines[axis][1], "oscillation_axis": float(axis)}
