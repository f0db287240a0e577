"""Numba compilation of the per-tick kernels (the 500 Hz IMU, AHRS, attitude-control and mixer math),
and the numeric primitives the kernels share.

A kernel is a plain Python function on floats and float64 arrays, compiled by numba's `njit`
(nopython mode, no fastmath: IEEE arithmetic in source order, the same results as the interpreted
function). NUMBA_DISABLE_JIT=1 runs the same functions interpreted (slow: for debugging and for the
tests that check the compiled and interpreted kernels agree).

Compiled code is cached on disk, so only the first process on a machine compiles. numba keys each
function's cache on its own source file only, so a kernel that calls a kernel of another file (or reads
another file's constant) would keep stale machine code after that file changed. The cache therefore
lives in a directory named after a digest of the whole package's source: any change to any module
starts a fresh cache. It is under $NUMBA_CACHE_DIR if set, else the user's cache directory
(~/.cache/uavctl-kernels/<digest>); deleting it is always safe.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import time
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import TypeVar

import numba
import numpy as np
from numba import njit
from numba.core import types
from numba.extending import intrinsic, overload

F = TypeVar("F", bound=Callable)


def _source_digest() -> str:
    """First 16 hex digits of the SHA-256 of every .py file of the package (paths and contents)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where this version of the package's compiled kernels are cached."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "uavctl-kernels" / _source_digest()


def _prune(current: Path, max_age_s: float = 7 * 86400.0) -> None:
    """Remove the caches of other source versions left unused for a week (a developer's edits add one each)."""
    try:
        for old in current.parent.iterdir():
            if old != current and time.time() - old.stat().st_mtime > max_age_s:
                shutil.rmtree(old, ignore_errors=True)
    except OSError:
        pass  # no cache yet, or not ours to clean


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        return os.access(path, os.W_OK)
    except OSError:
        return False


# Before any kernel is decorated: numba picks a function's cache directory when it is decorated. Where no
# cache can be written (a read-only home), each process compiles its kernels (about 5 s) instead.
_CACHE = cache_dir()
_CACHING = _writable(_CACHE)
if _CACHING:
    numba.config.CACHE_DIR = str(_CACHE)
    _prune(_CACHE)


def kernel(fn: F) -> F:
    """Compile `fn` to machine code on first call (cached on disk when a cache directory is writable)."""
    return njit(cache=_CACHING, nogil=True)(fn)


def fma(a: float, b: float, c: float) -> float:
    """a·b + c rounded once (IEEE fused multiply-add); kernels use the hardware instruction.

    Kernels that must give the bits numpy gave through OpenBLAS, whose kernels accumulate with fma,
    use it. Interpreted (NUMBA_DISABLE_JIT=1; Python 3.11 has no math.fma) the exact value is computed
    in rationals and rounded to nearest.
    """
    if a == 0.0 or b == 0.0 or not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return a * b + c  # a zero product is exact, and so is this sum (with its sign of zero)
    return float(Fraction(a) * Fraction(b) + Fraction(c))


@intrinsic
def _llvm_fma(typingctx, a, b, c):
    """llvm.fma.f64: one correctly rounded a·b + c."""
    sig = types.float64(types.float64, types.float64, types.float64)
    return sig, lambda context, builder, signature, args: builder.fma(*args)


@overload(fma)
def _fma_compiled(a, b, c):
    """fma inside kernels."""
    return lambda a, b, c: _llvm_fma(a, b, c)


@kernel
def wrap_pi(angle: float) -> float:
    """uavctl.rotations.wrap_pi for kernels, the same expressions: np.fmod, as numba has no math.fmod
    (both are C's exact fmod)."""
    a = np.fmod(angle + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi
