"""The jit decorators of the kernels.

``njit_leaf`` is for helpers that take arrays but allocate none (contour evaluation, the
estimators, the feed). Compiled with numba's reference counting off, a call into them
costs no atomic incref/decref per array argument: that was about a tenth of the loop's
time (perf), and removing it is bit-identical. The option (``_nrt``) is not part of numba's
documented API, so it is used only where this numba accepts it.
"""
from typing import Callable

from numba import njit


def _nrt_switch_works() -> bool:
    try:
        probe = njit(_nrt=False)(lambda x: x + 1.0)
        return probe(1.0) == 2.0
    except Exception:  # an unknown option in some numba version: fall back to the default
        return False


NRT_OFF = _nrt_switch_works()

#: numba's options for the loop and its helpers. ``error_model="numpy"``: a float division by
#: zero gives numpy's (IEEE) inf or nan instead of raising ZeroDivisionError, as the twin's
#: division does (twin.py ``_div``). Every divisor in the loop is nonzero by validation or by a
#: guard before it (h floors, the window's denominator, |r'|, mu, k, tau, the encoder and DAC
#: steps, the ramp), so the raise was dead code, but the test and branch before every division
#: ran at every sample (perf: the most frequent branches of the loop); without them each
#: quotient is the same IEEE division, so results are bit for bit the same.
KERNEL_JIT = {"cache": True, "error_model": "numpy"}


def njit_leaf(func: Callable) -> Callable:
    if NRT_OFF:
        return njit(_nrt=False, **KERNEL_JIT)(func)
    return njit(**KERNEL_JIT)(func)
