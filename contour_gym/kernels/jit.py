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


def njit_leaf(func: Callable) -> Callable:
    if NRT_OFF:
        return njit(cache=True, _nrt=False)(func)
    return njit(cache=True)(func)
