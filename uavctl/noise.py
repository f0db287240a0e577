"""Sensor noise processes, pre-drawn in blocks so that one sample costs a list lookup.

Each process owns one `np.random.Generator` (from `uavctl.rng.stream`) and draws standard normals
from it in fixed-size blocks; a process is advanced once per *sample* (never per read), so its
statistics depend only on the sample period. Values come out as plain Python floats for the
scalar math of the 500 Hz path.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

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
    """

    __slots__ = (
        "_bias",
        "_i",
        "_n",
        "_next_bias",
        "_rng",
        "_rw",
        "_sizes",
        "_total",
        "_white",
        "_white_sigma",
    )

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
        self._bias = np.empty((0, self._n))
        self._white = np.empty((0, self._n))
        self._total: list[list[float]] = []
        self._i = 0
        self._sizes = _block_sizes()

    def _refill(self) -> None:
        n = self._n
        w = self._rng.standard_normal((next(self._sizes), 2 * n))
        incr = w[:, n:] * self._rw
        csum = np.cumsum(incr, axis=0)
        self._bias = (
            self._next_bias + csum - incr
        )  # exclusive cumulative sum: sample j has the steps before j
        self._next_bias = self._next_bias + csum[-1]
        self._white = w[:, :n] * self._white_sigma
        self._total = (self._bias + self._white).tolist()
        self._i = 0

    def next(self) -> list[float]:
        """Advance to the next sample and return its bias + white noise (parts: `bias_now`, `white_now`)."""
        if self._i >= len(self._total):
            self._refill()
        i = self._i
        self._i = i + 1
        return self._total[i]

    def bias_now(self) -> list[float]:
        """The bias of the current sample (the one the last `next` returned)."""
        return self._bias[self._i - 1].tolist()

    def white_now(self) -> list[float]:
        """The white noise of the current sample."""
        return self._white[self._i - 1].tolist()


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
        self._scale = [s * math.sqrt(1.0 - self._phi**2) for s in sigma]
        x0 = rng.standard_normal(len(sigma)) * np.asarray(sigma, dtype=float)
        self._x = x0.tolist() if start == "stationary" else [0.0] * len(sigma)
        self._rows: list[list[float]] = []
        self._i = 0
        self._sizes = _block_sizes()

    def _refill(self) -> None:
        phi, scale = self._phi, self._scale
        x = self._x
        rows = []
        for w in self._rng.standard_normal((next(self._sizes), len(scale))).tolist():
            rows.append(x)
            x = [phi * xi + s * wi for xi, s, wi in zip(x, scale, w, strict=True)]
        self._x = x
        self._rows = rows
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
