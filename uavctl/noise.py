"""Sensor noise processes, pre-drawn in blocks so that one sample costs a lookup.

Each process owns one `np.random.Generator` (from `uavctl.rng.stream`) and draws standard normals
from it in fixed-size blocks; a process is advanced once per *sample* (never per read), so its
statistics depend only on the sample period. `BiasedWhite` keeps its block as float64 arrays for the
sensors' compiled kernels; the other processes hand out rows of plain Python floats.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from itertools import islice

import numpy as np

from uavctl.jit import kernel

BLOCK = 512  # samples drawn at a time, once running (the first blocks are smaller: short runs stay cheap)


def _block_sizes() -> Iterator[int]:
    """16, 32, ..., BLOCK, BLOCK, ...: the same schedule in every run, so the draws are reproducible."""
    n = 16
    while True:
        yield n
        n = min(2 * n, BLOCK)


def _ramp() -> int:
    """How many samples the growing first blocks (the sizes below BLOCK) hold together."""
    total = 0
    for size in _block_sizes():
        if size == BLOCK:
            return total
        total += size
    raise AssertionError("unreachable: the sizes reach BLOCK")


_RAMP = _ramp()


def block_row(c: int) -> int:
    """The row of sample c (0-based) in its block (`_block_sizes`): the lockstep kernel reads a flight's
    pre-drawn rows without drawing them."""
    if c >= _RAMP:  # past the growing blocks: every block is BLOCK rows
        return (c - _RAMP) % BLOCK
    for size in _block_sizes():
        if c < size:
            return c
        c -= size
    raise AssertionError("unreachable: the sizes never end")


def white_sigma(density: float, rate_hz: float) -> float:
    """Per-sample σ of white noise with spectral density `density` (unit/√Hz) sampled at `rate_hz`.

    σ = N·√f_s: the discrete equivalent of continuous white noise of density N averaged over one
    sample period 1/f_s (the convention of the Gazebo/PX4 IMU model and Kalibr).
    """
    return density * math.sqrt(rate_hz)


def random_walk_step(density: float, rate_hz: float) -> float:
    """σ of one step of a bias random walk of density `density` (unit/s/√Hz) advanced at `rate_hz`.

    b_{n+1} = b_n + N_b·√Δt·w_n, so Var[b(t) − b(0)] = N_b²·t: the variance grows linearly in time.
    """
    return density / math.sqrt(rate_hz)


class BiasedWhite:
    """Turn-on bias + bias random walk + white noise on n axes, advanced once per sample.

    The turn-on bias b0 ~ N(0, σ_on²) is drawn once; then per sample n:
      bias_n  = b0 + Σ_{j<n} s_rw·w_j   (random walk, s_rw = random_walk_step(...))
      white_n = σ_w·v_n                 (σ_w = white_sigma(...))
    with w, v independent standard normals. A reading is truth + bias_n + white_n.

    The current block is held as float64 arrays (`total` = bias + white, `bias`, `white`, one row per
    sample) for the sensors' kernels; `advance()` gives the row of the next sample (drawing a block when
    needed): it is a generator's own __next__, one C call per sample.
    """

    __slots__ = ("_n", "_next_bias", "_rng", "_rows_left", "_rw", "_white_sigma", "advance", "bias", "total", "white")

    def __init__(
        self,
        rng: np.random.Generator,
        white_sigma: Sequence[float],
        turn_on_sigma: Sequence[float],
        rw_step: Sequence[float],
        bias_offset: Sequence[float] | None = None,
    ) -> None:
        self._rng = rng
        self._n = len(white_sigma)
        self._white_sigma = np.asarray(white_sigma, dtype=float)
        self._rw = np.asarray(rw_step, dtype=float)
        self._next_bias = rng.standard_normal(self._n) * np.asarray(turn_on_sigma, dtype=float)
        if bias_offset is not None:  # a constant added to the turn-on bias (a drawn calibration error)
            self._next_bias = self._next_bias + np.asarray(bias_offset, dtype=float)
        self.bias = np.empty((0, self._n))
        self.white = np.empty((0, self._n))
        self.total = np.empty((0, self._n))
        self._rows_left = self._rows()
        self.advance: Callable[[], int] = self._rows_left.__next__

    def skip(self, m: int) -> None:
        """Advance m samples (m >= 1) in one call: m calls of `advance`, the blocks drawn as they would be."""
        next(islice(self._rows_left, m - 1, None))

    def _rows(self) -> Iterator[int]:
        """The row indices of the samples, drawing each block as its first sample comes."""
        for size in _block_sizes():
            self._refill(size)
            yield from range(size)

    def _refill(self, size: int) -> None:
        n = self._n
        w = self._rng.standard_normal((size, 2 * n))
        incr = w[:, n:] * self._rw
        csum = np.cumsum(incr, axis=0)
        self.bias = self._next_bias + csum - incr  # exclusive cumulative sum: sample j has the steps before j
        self._next_bias = self._next_bias + csum[-1]
        self.white = w[:, :n] * self._white_sigma
        self.total = self.bias + self.white


@kernel
def _ar1_block(x: np.ndarray, phi: float, scale: np.ndarray, w: np.ndarray, rows: np.ndarray) -> None:
    """rows[n] = x_n, then x_{n+1} = φ·x_n + s·w_n per axis; x (updated in place) ends at the next block's x_0."""
    for n in range(w.shape[0]):
        for a in range(x.shape[0]):
            rows[n, a] = x[a]
            x[a] = phi * x[a] + scale[a] * w[n, a]


class GaussMarkov:
    """First-order Gauss–Markov process on n axes, exactly discretized at the sample period.

    x_{n+1} = φ·x_n + σ·√(1 − φ²)·w_n with φ = exp(−Δt/τ): stationary variance σ², correlation
    time τ. `start` "zero" begins at x_0 = 0 (a drift since power-on calibration: Var = σ²(1 − φ^{2n}));
    "stationary" draws x_0 ~ N(0, σ²). `next()` gives the process value at the next sample.
    """

    __slots__ = ("_phi", "_rng", "_scale", "_x", "next")

    def __init__(
        self,
        rng: np.random.Generator,
        sigma: Sequence[float],
        tau_s: float,
        rate_hz: float,
        start: str = "zero",
    ) -> None:
        if start not in ("zero", "stationary"):
            raise ValueError(f"start: {start!r} (allowed: 'zero', 'stationary')")
        self._rng = rng
        self._phi = math.exp(-1.0 / (tau_s * rate_hz))
        self._scale = np.array([s * math.sqrt(1.0 - self._phi**2) for s in sigma])
        x0 = rng.standard_normal(len(sigma)) * np.asarray(sigma, dtype=float)
        self._x = x0 if start == "stationary" else np.zeros(len(sigma))  # the next row's value
        self.next: Callable[[], list[float]] = self._rows().__next__  # one C call per sample

    def _rows(self) -> Iterator[list[float]]:
        for size in _block_sizes():
            w = self._rng.standard_normal((size, len(self._scale)))
            rows = np.empty_like(w)
            _ar1_block(self._x, self._phi, self._scale, w, rows)
            yield from rows.tolist()


def _row_blocks(draw: Callable[[tuple[int, int]], np.ndarray], n: int) -> Iterator[list[float]]:
    """Rows of width n from blocks `draw((size, n))` of the sizes `_block_sizes` gives."""
    for size in _block_sizes():
        yield from draw((size, n)).tolist()


class StandardNormals:
    """Standard normal rows of width n, pre-drawn in blocks (for noise whose σ depends on the reading).

    `next()` gives the next row: the block generator's own __next__, one C call per sample.
    """

    __slots__ = ("next",)

    def __init__(self, rng: np.random.Generator, n: int) -> None:
        self.next: Callable[[], list[float]] = _row_blocks(rng.standard_normal, n).__next__


class Uniforms:
    """Uniform [0, 1) rows of width n, pre-drawn in blocks (`Generator.random` gives the same numbers
    drawn in one call or in many, so a block is the sequence of per-sample draws).

    `next()` gives the next row: the block generator's own __next__, one C call per sample.
    """

    __slots__ = ("next",)

    def __init__(self, rng: np.random.Generator, n: int) -> None:
        self.next: Callable[[], list[float]] = _row_blocks(rng.random, n).__next__
