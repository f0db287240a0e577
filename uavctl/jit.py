"""Numba compilation of the per-tick kernels (the 500 Hz IMU, AHRS, attitude-control and mixer math).

A kernel is a plain Python function on floats and float64 arrays, compiled by numba's `njit`
(nopython mode, no fastmath: IEEE arithmetic in source order, the same results as the interpreted
function). `cache=True` keeps the machine code in `__pycache__`, so only the first process compiles.
NUMBA_DISABLE_JIT=1 runs the same functions interpreted (slow: for debugging and for the tests that
check the compiled and interpreted kernels agree).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from numba import njit

F = TypeVar("F", bound=Callable)


def kernel(fn: F) -> F:
    """Compile `fn` to machine code on first call (cached on disk)."""
    return njit(cache=True, nogil=True)(fn)
