"""The stages' random numbers: one splitmix64 stream per stage (rng[b], a uint64), advanced in
place, and standard normal pairs from it (the encoder's interpolation noise)."""
import numpy as np
from numba import njit

_TWO_POW_M53 = 1.0 / 9007199254740992.0


@njit(cache=True)
def next_u64(rng, b):
    """splitmix64: advance rng[b] and return 64 random bits (a uint64)."""
    z = rng[b] + np.uint64(0x9E3779B97F4A7C15)
    rng[b] = z
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def normal_pair(rng, b):
    """Two independent standard normal numbers (Box-Muller on two 53-bit uniforms)."""
    u1 = (float(next_u64(rng, b) >> np.uint64(11)) + 1.0) * _TWO_POW_M53  # (0, 1]
    u2 = float(next_u64(rng, b) >> np.uint64(11)) * _TWO_POW_M53
    radius = np.sqrt(-2.0 * np.log(u1))
    angle = 2.0 * np.pi * u2
    return radius * np.cos(angle), radius * np.sin(angle)
