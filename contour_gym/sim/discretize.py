"""Exact discretisations of the linear parts the kernel steps with packed coefficients (NumPy only).

``mode_coefficients`` turns the motor-to-table structural mode into the ten numbers the
kernel uses per axis (layout.P_MODE); ``expm`` is the matrix exponential they come from.
"""
import math

import numpy as np


def expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring a Taylor series (small, well-scaled matrices)."""
    m = np.asarray(m, dtype=float)
    norm = np.abs(m).sum(axis=1).max()
    squarings = max(0, int(math.ceil(math.log2(norm / 0.25)))) if norm > 0.25 else 0
    a = m / 2.0 ** squarings
    term = np.eye(len(m))
    out = np.eye(len(m))
    for k in range(1, 30):  # ||a|| <= 1/4: the remainder after 30 terms is far below round-off
        term = term @ a / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def mode_coefficients(frequency_hz: float, damping: float, dt: float) -> np.ndarray:
    """The exact step over dt (s) of the table's mode for a forcing linear over the step.

    The table position y follows the motor position p_m through a lightly damped mode
    (base excitation: a ball screw or coupling as the spring):
        y'' = w^2 (p_m - y) + 2 zeta w (v_m - y'),  i.e.  Y/P_m = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2).
    With x = (y, y') and the forcing f = w^2 p_m + 2 zeta w v_m taken linear from f0 to f1
    over the step, x1 = Phi x0 + Ga f0 + Gb f1. Returns
    (phi11, phi12, phi21, phi22, ga1, ga2, gb1, gb2, w^2, 2 zeta w).
    """
    w = 2.0 * math.pi * frequency_hz
    a = np.array([[0.0, 1.0], [-w * w, -2.0 * damping * w]])
    # augmented state (x, f, f'): x' = A x + B f, f' = const, f'' = 0
    big = np.zeros((4, 4))
    big[:2, :2] = a
    big[1, 2] = 1.0
    big[2, 3] = 1.0
    e = expm(big * dt)
    phi = e[:2, :2]
    g_f = e[:2, 2]  # response to a constant f
    g_fd = e[:2, 3]  # response to f' (f = f0 + f' t)
    ga = g_f - g_fd / dt
    gb = g_fd / dt
    return np.array([phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1], ga[0], ga[1], gb[0], gb[1],
                     w * w, 2.0 * damping * w])
