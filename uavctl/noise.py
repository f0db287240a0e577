"""Sensor noise processes, pre-drawn in blocks so that one sample costs a lookup.

Each process owns one `np.random.Generator` (from `uavctl.rng.stream`) and draws standard normals
from it in fixed-size blocks; a process is advanced once per *sample* (never per read), so its
statistics depend only on the sample period. `BiasedWhite` keeps its block as float64 arrays for the
sensors' compiled kernels; the other processes hand out rows of plain Python floats.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

from uavctl.jit import kernel

BLOCK = 512  # samples drawn at a time, once running (the first blocks are smaller: short runs stay cheap)


def _block_sizes() -> Iterator[int]:
    """16, 32, ..., BLOCK, BLOCK, ...: the same schedule in every run, so the draws are reproducible."""
    n = 16
    while True:
        yield n
        n = min(2 * n, BLOCK)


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
    sample) for the sensors' kernels; `advance` gives the row of the next sample.
    """

    __slots__ = ("_i", "_n", "_next_bias", "_rng", "_rw", "_sizes", "_white_sigma", "bias", "total", "white")

    def __init__(
        self,
        rng: np.random.Generator,
        white_sigma: Sequence[float],
        turn_on_sigma: Sequence[float],
        rw_step: Sequence[float],
    ) -> None:
        self._rng = rng
        self._n = len(white_sigma)
        self._white_sigma = np.asarray(white_sigma, dtype=float)
        self._rw = np.asarray(rw_step, dtype=float)
        self._next_bias = rng.standard_normal(self._n) * np.asarray(turn_on_sigma, dtype=float)
        self.bias = np.empty((0, self._n))
        self.white = np.empty((0, self._n))
        self.total = np.empty((0, self._n))
        self._i = 0
        self._sizes = _block_sizes()

    def _refill(self) -> None:
        n = self._n
        w = self._rng.standard_normal((next(self._sizes), 2 * n))
        incr = w[:, n:] * self._rw
        csum = np.cumsum(incr, axis=0)
        self.bias = self._next_bias + csum - incr  # exclusive cumulative sum: sample j has the steps before j
        self._next_bias = self._next_bias + csum[-1]
        self.white = w[:, :n] * self._white_sigma
        self.total = self.bias + self.white
        self._i = 0

    def advance(self) -> int:
        """Advance to the next sample; its row in `total`, `bias` and `white` (drawing a block when needed)."""
        i = self._i
        if i >= len(self.total):
            self._refill()
            i = 0
        self._i = i + 1
        return i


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
    "stationary" draws x_0 ~ N(0, σ²).
    """

    __slots__ = ("_i", "_phi", "_rng", "_rows", "_scale", "_sizes", "_x")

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
        self._rows: list[list[float]] = []
        self._i = 0
        self._sizes = _block_sizes()

    def _refill(self) -> None:
        w = self._rng.standard_normal((next(self._sizes), len(self._scale)))
        rows = np.empty_like(w)
        _ar1_block(self._x, self._phi, self._scale, w, rows)
        self._rows = rows.tolist()
        self._i = 0

    def next(self) -> list[float]:
        """The process value at the next sample."""
        if self._i >= len(self._rows):
            self._refill()
        i = self._i
        self._i = i + 1
        return self._rows[i]


class StandardNormals:
    """Standard normal rows of width n, pre-drawn in blocks (for noise whose σ depends on the reading)."""

    __slots__ = ("_i", "_n", "_rng", "_rows", "_sizes")

    def __init__(self, rng: np.random.Generator, n: int) -> None:
        self._rng = rng
        self._n = n
        self._rows: list[list[float]] = []
        self._i = 0
        self._sizes = _block_sizes()

    def next(self) -> list[float]:
        if self._i >= len(self._rows):
            self._rows = self._rng.standard_normal((next(self._sizes), self._n)).tolist()
            self._i = 0
        i = self._i
        self._i = i + 1
        return self._rows[i]


class Uniforms:
    """Uniform [0, 1) rows of width n, pre-drawn in blocks (`Generator.random` gives the same numbers
    drawn in one call or in many, so a block is the sequence of per-sample draws)."""

    __slots__ = ("_i", "_n", "_rng", "_rows", "_sizes")

    def __init__(self, rng: np.random.Generator, n: int) -> None:
        self._rng = rng
        self._n = n
        self._rows: list[list[float]] = []
        self._i = 0
        self._sizes = _block_sizes()

    def next(self) -> list[float]:
        if self._i >= len(self._rows):
            self._rows = self._rng.random((next(self._sizes), self._n)).tolist()
            self._i = 0
        i = self._i
        self._i = i + 1
        return self._rows[i]
