"""Horizontal position and velocity: one two-state Kalman filter [p, v] per world axis (x, y).

Prediction with the world horizontal acceleration (the AHRS's specific force rotated to the
world), p += v·dt + a·dt²/2, v += a·dt, with white acceleration noise of density q, whose
discrete covariance is q·[[dt³/3, dt²/2], [dt²/2, dt]]. Updates with the GNSS/RTK horizontal
position and the receiver's stated sigma, behind a chi-square gate (5 sigma, as PX4); a receiver
rejected for `reset_after_s` resets the position to it (it is the only position source). Hand-written
scalar maths in one kernel per step: it runs at the estimator rate.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from uavctl.config import Strict
from uavctl.jit import kernel
from uavctl.messages import GnssSample, HorizontalEstimate

_empty = np.empty


class HorizontalConfig(Strict):
    """Horizontal filter parameters."""

    accel_noise_density: Annotated[float, Field(gt=0.0, le=10.0)] = 0.1
    """m/s^2/sqrt(Hz), white noise of the world horizontal acceleration: the sensor's 4e-3 and the
    slowly varying error of an attitude error (0.5 deg is 0.09 m/s^2), which a [p, v] model can only
    treat as noise; with RTK at 10 Hz it leaves such a bias 0.6 cm of position error; (0, 10]."""
    init_pos_std_m: Annotated[float, Field(gt=0.0, le=1000.0)] = 1.0
    """m, 1-sigma of the position given to `reset`; (0, 1000]."""
    init_vel_std_mps: Annotated[float, Field(gt=0.0, le=100.0)] = 0.1
    """m/s, 1-sigma of the initial velocity (the vehicle starts at rest); (0, 100]."""
    gate_sigma: Annotated[float, Field(gt=0.0, le=100.0)] = 5.0
    """Innovation gate in standard deviations (PX4 EKF2_GPS_P_GATE = 5); (0, 100]."""
    reset_after_s: Annotated[float, Field(gt=0.0, le=60.0)] = 5.0
    """s, a receiver failing the gate this long resets the position to it; (0, 60]."""


class HorizontalEstimator:
    """`step(t_s, accel_xy_w, gnss)` at the estimator rate; `reset(pos_xy)`; `estimate()`."""

    def __init__(
        self, config: HorizontalConfig | None = None, pos_xy0: tuple[float, float] | np.ndarray = (0.0, 0.0)
    ) -> None:
        self.config = config or HorizontalConfig()
        self._q = self.config.accel_noise_density**2
        self._gate2 = self.config.gate_sigma**2
        self.reset(pos_xy0)

    def reset(self, pos_xy: tuple[float, float] | np.ndarray, vel_xy: tuple[float, float] = (0.0, 0.0)) -> None:
        """Start again at pos_xy (m) with velocity vel_xy (m/s)."""
        cfg = self.config
        px, py = (float(c) for c in pos_xy)
        # Rows x, y: [p, v, Ppp, Ppv, Pvv].
        self._s = np.array(
            [
                [px, float(vel_xy[0]), cfg.init_pos_std_m**2, 0.0, cfg.init_vel_std_mps**2],
                [py, float(vel_xy[1]), cfg.init_pos_std_m**2, 0.0, cfg.init_vel_std_mps**2],
            ]
        )
        self._t: float | None = None
        self._fail_since: float | None = None
        s = self._s
        self._est = HorizontalEstimate(0.0, s[:, 0].copy(), s[:, 1].copy(), math.sqrt(max(s[0, 2], s[1, 2])))

    def estimate(self) -> HorizontalEstimate:
        """The latest estimate (at the reset position before the first step)."""
        return self._est

    def step(self, t_s: float, accel_xy_w: tuple[float, float] | None, gnss: GnssSample | None) -> HorizontalEstimate:
        """Predict to t_s with the acceleration (zero if None), then fuse the GNSS position if given."""
        predict = self._t is not None and t_s > self._t
        dt = t_s - self._t if predict else 0.0
        ax, ay = (0.0, 0.0) if accel_xy_w is None else (float(accel_xy_w[0]), float(accel_xy_w[1]))
        self._t = t_s
        q = self._q
        # The discrete white-acceleration noise (** is C's pow here, not a product).
        q_pp, q_pv, q_vv = q * dt**3 / 3.0, q * dt * dt / 2.0, q * dt
        pos, vel = _empty(2), _empty(2)
        if gnss is None or gnss.fix == "none":
            std = _advance(self._s, pos, vel, predict, dt, ax, ay, q_pp, q_pv, q_vv)
            self._est = HorizontalEstimate(t_s, pos, vel, std)
            return self._est
        r = gnss.sigma_h_m**2
        d = max(t_s - gnss.t_s, 0.0)  # the fix's age (the receiver's latency)
        gx, gy = gnss.pos_w.tolist()[:2]
        # A rejected fix resets the position once the receiver has failed the gate for reset_after_s.
        reset_on_fail = self._fail_since is not None and t_s - self._fail_since >= self.config.reset_after_s
        passed, std = _advance_and_fuse(
            self._s, pos, vel, predict, dt, ax, ay, q_pp, q_pv, q_vv, gx, gy, r, d, self._gate2, reset_on_fail
        )
        if passed or reset_on_fail:
            self._fail_since = None
        elif self._fail_since is None:
            self._fail_since = t_s
        self._est = HorizontalEstimate(t_s, pos, vel, std)
        return self._est


@kernel
def _advance(
    s: np.ndarray,
    pos: np.ndarray,
    vel: np.ndarray,
    predict: bool,
    dt: float,
    ax: float,
    ay: float,
    q_pp: float,
    q_pv: float,
    q_vv: float,
) -> float:
    """A step without a fix, in place (rows of s: [p, v, Ppp, Ppv, Pvv]); fills pos, vel and returns
    the larger position std."""
    if predict:
        _predict_xy(s, dt, ax, ay, q_pp, q_pv, q_vv)
    pos[0], pos[1], vel[0], vel[1] = s[0, 0], s[1, 0], s[0, 1], s[1, 1]
    ppp = s[1, 2] if s[1, 2] > s[0, 2] else s[0, 2]  # max(x, y) as Python's builtin
    return math.sqrt(ppp)


@kernel
def _advance_and_fuse(
    s: np.ndarray,
    pos: np.ndarray,
    vel: np.ndarray,
    predict: bool,
    dt: float,
    ax: float,
    ay: float,
    q_pp: float,
    q_pv: float,
    q_vv: float,
    gx: float,
    gy: float,
    r: float,
    d: float,
    gate2: float,
    reset_on_fail: bool,
) -> tuple[bool, float]:
    """`_advance` with the fix (gx, gy) fused behind the gate, or the position reset to it if it fails
    and `reset_on_fail`; returns whether it passed, and the larger position std."""
    if predict:
        _predict_xy(s, dt, ax, ay, q_pp, q_pv, q_vv)
    yx, svx = _innovation(s[0], gx, r, d)
    yy, svy = _innovation(s[1], gy, r, d)
    passed = yx * yx <= gate2 * svx and yy * yy <= gate2 * svy
    if passed:
        _update(s[0], yx, svx, d)
        _update(s[1], yy, svy, d)
    elif reset_on_fail:
        s[0, 0], s[0, 2], s[0, 3] = gx, r, 0.0
        s[1, 0], s[1, 2], s[1, 3] = gy, r, 0.0
    return passed, _advance(s, pos, vel, False, dt, ax, ay, q_pp, q_pv, q_vv)


@kernel
def _predict_xy(s: np.ndarray, dt: float, ax: float, ay: float, q_pp: float, q_pv: float, q_vv: float) -> None:
    """Both axes (rows of s) over dt with the accelerations ax, ay."""
    _predict(s[0], dt, ax, q_pp, q_pv, q_vv)
    _predict(s[1], dt, ay, q_pp, q_pv, q_vv)


@kernel
def _predict(s: np.ndarray, dt: float, a: float, q_pp: float, q_pv: float, q_vv: float) -> None:
    """One axis over dt: p += v·dt + a·dt²/2, v += a·dt, P = F·P·Fᵀ + Q with F = [[1, dt], [0, 1]]."""
    p, v, ppp, ppv, pvv = s[0], s[1], s[2], s[3], s[4]
    s[0] = p + v * dt + 0.5 * a * dt * dt
    s[1] = v + a * dt
    s[2] = ppp + 2.0 * dt * ppv + dt * dt * pvv + q_pp
    s[3] = ppv + dt * pvv + q_pv
    s[4] = pvv + q_vv


@kernel
def _innovation(s: np.ndarray, z: float, r: float, d: float) -> tuple[float, float]:
    """Innovation and its variance for a position taken d seconds ago: H = [1, −d]
    (p(t − d) = p − v·d), so a late GNSS fix is compared with where the vehicle was then."""
    return z - (s[0] - d * s[1]), s[2] - 2.0 * d * s[3] + d * d * s[4] + r


@kernel
def _update(s: np.ndarray, y: float, sv: float, d: float) -> None:
    """Scalar update with H = [1, −d]: K = P·Hᵀ/S, x += K·y, P −= K·S·Kᵀ (the optimal-gain form)."""
    ppp, ppv, pvv = s[2], s[3], s[4]
    m0, m1 = ppp - d * ppv, ppv - d * pvv  # P·Hᵀ
    k0, k1 = m0 / sv, m1 / sv
    s[0] += k0 * y
    s[1] += k1 * y
    s[2] = ppp - k0 * m0
    s[3] = ppv - k0 * m1
    s[4] = pvv - k1 * m1
