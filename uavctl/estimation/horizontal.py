"""Horizontal position and velocity: one two-state Kalman filter [p, v] per world axis (x, y).

Prediction with the world horizontal acceleration (the AHRS's specific force rotated to the
world), p += v·dt + a·dt²/2, v += a·dt, with white acceleration noise of density q, whose
discrete covariance is q·[[dt³/3, dt²/2], [dt²/2, dt]]. Updates with the GNSS/RTK horizontal
position and the receiver's stated sigma, behind a chi-square gate (5 sigma, as PX4); a receiver
rejected for `reset_after_s` resets the position to it (it is the only position source). Hand-written
scalar maths: it runs at the estimator rate.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from uavctl.config import Strict
from uavctl.messages import GnssSample, HorizontalEstimate

_new = object.__new__
_empty = np.empty
_set_t = HorizontalEstimate.t_s.__set__
_set_pos = HorizontalEstimate.pos_xy_m.__set__
_set_vel = HorizontalEstimate.vel_xy_mps.__set__
_set_std = HorizontalEstimate.pos_std_m.__set__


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
        # Per axis: [p, v, Ppp, Ppv, Pvv].
        self._ax = [px, float(vel_xy[0]), cfg.init_pos_std_m**2, 0.0, cfg.init_vel_std_mps**2]
        self._ay = [py, float(vel_xy[1]), cfg.init_pos_std_m**2, 0.0, cfg.init_vel_std_mps**2]
        self._t: float | None = None
        self._fail_since: float | None = None
        self._est = self._report(0.0)

    def estimate(self) -> HorizontalEstimate:
        """The latest estimate (at the reset position before the first step)."""
        return self._est

    def _report(self, t_s: float) -> HorizontalEstimate:
        """The estimate, built through the slots (a frozen dataclass's `__init__` costs twice as much)."""
        sx, sy = self._ax, self._ay
        pos, vel = _empty(2), _empty(2)  # filled item by item: cheaper than np.array((a, b))
        pos[0], pos[1], vel[0], vel[1] = sx[0], sy[0], sx[1], sy[1]
        est = _new(HorizontalEstimate)
        _set_t(est, t_s)
        _set_pos(est, pos)
        _set_vel(est, vel)
        _set_std(est, math.sqrt(max(sx[2], sy[2])))
        return est

    def _predict(self, dt: float, ax: float, ay: float) -> None:
        """Both axes over dt: p += v·dt + a·dt²/2, v += a·dt, P = F·P·Fᵀ + Q with F = [[1, dt], [0, 1]]."""
        q = self._q
        # The noise and dt terms the axes share, each computed once (the same operations as per axis).
        q_pp, q_pv, q_vv = q * dt**3 / 3.0, q * dt * dt / 2.0, q * dt
        two_dt, dt2 = 2.0 * dt, dt * dt
        sx, sy = self._ax, self._ay
        p, v, ppp, ppv, pvv = sx
        sx[:] = (
            p + v * dt + 0.5 * ax * dt * dt,
            v + ax * dt,
            ppp + two_dt * ppv + dt2 * pvv + q_pp,
            ppv + dt * pvv + q_pv,
            pvv + q_vv,
        )
        p, v, ppp, ppv, pvv = sy
        sy[:] = (
            p + v * dt + 0.5 * ay * dt * dt,
            v + ay * dt,
            ppp + two_dt * ppv + dt2 * pvv + q_pp,
            ppv + dt * pvv + q_pv,
            pvv + q_vv,
        )

    @staticmethod
    def _innovation(s: list[float], z: float, r: float, d: float) -> tuple[float, float]:
        """Innovation and its variance for a position taken d seconds ago: H = [1, −d]
        (p(t − d) = p − v·d), so a late GNSS fix is compared with where the vehicle was then."""
        return z - (s[0] - d * s[1]), s[2] - 2.0 * d * s[3] + d * d * s[4] + r

    @staticmethod
    def _update(s: list[float], y: float, sv: float, d: float) -> None:
        """Scalar update with H = [1, −d]: K = P·Hᵀ/S, x += K·y, P −= K·S·Kᵀ (the optimal-gain form)."""
        ppp, ppv, pvv = s[2], s[3], s[4]
        m0, m1 = ppp - d * ppv, ppv - d * pvv  # P·Hᵀ
        k0, k1 = m0 / sv, m1 / sv
        s[0] += k0 * y
        s[1] += k1 * y
        s[2] = ppp - k0 * m0
        s[3] = ppv - k0 * m1
        s[4] = pvv - k1 * m1

    def step(
        self, t_s: float, accel_xy_w: tuple[float, float] | None, gnss: GnssSample | None
    ) -> HorizontalEstimate:
        """Predict to t_s with the acceleration (zero if None), then fuse the GNSS position if given."""
        sx, sy = self._ax, self._ay
        if self._t is not None and t_s > self._t:
            dt = t_s - self._t
            axw, ayw = (0.0, 0.0) if accel_xy_w is None else (float(accel_xy_w[0]), float(accel_xy_w[1]))
            self._predict(dt, axw, ayw)
        self._t = t_s
        if gnss is not None and gnss.fix != "none":
            r = gnss.sigma_h_m**2
            d = max(t_s - gnss.t_s, 0.0)  # the fix's age (the receiver's latency)
            gx, gy = gnss.pos_w.tolist()[:2]
            yx, svx = self._innovation(sx, gx, r, d)
            yy, svy = self._innovation(sy, gy, r, d)
            if yx * yx <= self._gate2 * svx and yy * yy <= self._gate2 * svy:
                self._fail_since = None
                self._update(sx, yx, svx, d)
                self._update(sy, yy, svy, d)
            else:
                if self._fail_since is None:
                    self._fail_since = t_s
                if t_s - self._fail_since >= self.config.reset_after_s:
                    sx[0], sx[2], sx[3] = gx, r, 0.0
                    sy[0], sy[2], sy[3] = gy, r, 0.0
                    self._fail_since = None
        self._est = self._report(t_s)
        return self._est
