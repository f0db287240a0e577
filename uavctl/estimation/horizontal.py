"""Horizontal position and velocity: one two-state Kalman filter [p, v] per world axis (x, y).

Prediction with the world horizontal acceleration (the AHRS's specific force rotated to the
world), p += v·dt + a·dt²/2, v += a·dt, with white acceleration noise of density q, whose
discrete covariance is q·[[dt³/3, dt²/2], [dt²/2, dt]]. Updates with the GNSS/RTK horizontal
position and the receiver's stated accuracy (R = hAcc²), behind a chi-square gate (5 sigma, as PX4);
a receiver rejected for `reset_after_s` resets the position to it (it is the only position source).
Hand-written scalar maths in one kernel per step: it runs at the estimator rate.

A spoofing monitor (SpoofMonitor) watches what a receiver shows, never the truth: a step up of the
C/N0 without the AGC falling (a spoofer must outpower the authentic signals to capture the loops, and
the loops switch within a sample; a jammer only lowers C/N0, and switching off it drops the AGC), and
the receiver's Doppler velocity change over a window disagreeing with the IMU's integrated acceleration
(χ²(2) when consistent), checked only while the receiver shows a spoofer's signature (AGC up, C/N0 not
down). Once it fires, GNSS is held out (the filter dead-reckons on the IMU, no reset
to the receiver) until the receiver has lost lock (fix none: it let go of the counterfeit) and its
positions have passed the gate `retrust_passes` times in a row.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Annotated

import numpy as np
from pydantic import Field

from uavctl.config import Strict
from uavctl.jit import kernel
from uavctl.messages import GnssSample, GnssStatus, HorizontalEstimate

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
    cn0_jump_db: Annotated[float, Field(gt=0.0, le=60.0)] | None = 2.5
    """dB, a reported C/N0 rising this much within `cn0_window_s` while the AGC does not fall means
    spoofing; null: no C/N0 check; (0, 60]. 2.5 dB: below the few dB a spoofer needs to capture
    (uavctl/gnss/config.py), about 6 σ of the difference of two reported C/N0 (0.3 dB noise each)."""
    cn0_window_s: Annotated[float, Field(gt=0.0, le=60.0)] = 1.0
    """s, the window of the C/N0 jump: a capture is a step within one sample, a jammer receding as the
    vehicle flies away raises C/N0 by a fraction of a dB per second; (0, 60]."""
    agc_drop_db: Annotated[float, Field(ge=0.0, le=30.0)] = 0.5
    """dB, a C/N0 rise with the AGC's jamming indicator falling more than this is a jammer switching
    off, not a spoofer (whose signals add power); [0, 30]."""
    vel_window_s: Annotated[float, Field(gt=0.0, le=60.0)] = 2.0
    """s, the window W of the velocity check: the receiver's velocity change over W against the IMU's
    integrated acceleration over the same W; (0, 60]."""
    vel_accel_bias_mps2: Annotated[float, Field(ge=0.0, le=10.0)] = 0.1
    """m/s^2, the world-acceleration bias the velocity check allows for, which grows the disagreement
    as b·W: an attitude error of 0.6 deg, as the AHRS shows in cruise manoeuvres (with 0.05 the
    check fired falsely at a waypoint of cruise_rtk_loss); [0, 10]."""
    vel_arm_agc_db: Annotated[float, Field(ge=0.0, le=30.0)] = 0.5
    """dB, the velocity check runs only while the AGC shows extra power above this ... ; [0, 30]."""
    vel_arm_cn0_dbhz: Annotated[float, Field(ge=0.0, le=60.0)] = 40.0
    """dB-Hz, ... and the C/N0 is at least this: a spoofer's signature (power up, C/N0 not down; a jammer
    lowers C/N0). In the clear the check stays off: an AHRS attitude error then disagrees with GNSS as
    well, and holding GNSS out would only make it worse; [0, 60]."""
    vel_false_alarm: Annotated[float, Field(gt=0.0, lt=1.0)] | None = 1e-6
    """probability that one sample of a consistent receiver fails the velocity check (χ²(2) quantile);
    null: no velocity check; (0, 1)."""
    retrust_passes: Annotated[int, Field(ge=1, le=1000)] = 10
    """consecutive gate passes before a receiver held out as spoofed is used again; [1, 1000]."""


class HorizontalEstimator:
    """`step(t_s, accel_xy_w, gnss)` at the estimator rate; `reset(pos_xy)`; `estimate()`."""

    def __init__(
        self, config: HorizontalConfig | None = None, pos_xy0: tuple[float, float] | np.ndarray = (0.0, 0.0)
    ) -> None:
        self.config = config or HorizontalConfig()
        self._q = self.config.accel_noise_density**2
        self._gate2 = self.config.gate_sigma**2
        self.monitor = SpoofMonitor(self.config)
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
        self._use = "none"  # what became of the newest GNSS sample (HorizontalEstimate.gnss_use)
        self.monitor.clear()
        s = self._s
        self._est = HorizontalEstimate(0.0, s[:, 0].copy(), s[:, 1].copy(), math.sqrt(max(s[0, 2], s[1, 2])))

    def estimate(self) -> HorizontalEstimate:
        """The latest estimate (at the reset position before the first step)."""
        return self._est

    def step(self, t_s: float, accel_xy_w: tuple[float, float] | None, gnss: GnssSample | None) -> HorizontalEstimate:
        """Predict to t_s with the acceleration (zero if None), then fuse the GNSS position if given."""
        predict = self._t is not None and t_s > self._t
        dt = t_s - self._t if predict else 0.0
        ax, ay = (0.0, 0.0) if accel_xy_w is None else accel_xy_w
        self._t = t_s
        q = self._q
        # The discrete white-acceleration noise (** is C's pow here, not a product).
        q_pp, q_pv, q_vv = q * dt**3 / 3.0, q * dt * dt / 2.0, q * dt
        pos, vel = _empty(2), _empty(2)
        mon = self.monitor
        mon.integrate(t_s, dt, ax, ay)
        if gnss is not None and gnss.status is not None:
            mon.watch(t_s, gnss.status)
        if gnss is None or gnss.fix == "none":
            std = _advance(self._s, pos, vel, predict, dt, ax, ay, q_pp, q_pv, q_vv)
            if gnss is not None:
                self._use = "spoofed" if mon.spoofed else "none"
            self._est = HorizontalEstimate(t_s, pos, vel, std, self._use)
            return self._est
        r = gnss.sigma_h_m**2
        d = max(t_s - gnss.t_s, 0.0)  # the fix's age (the receiver's latency)
        gx, gy = gnss.pos_w.tolist()[:2]
        if not mon.spoofed and gnss.vel_w is not None and gnss.status is not None:
            mon.check_velocity(gnss)
        if mon.spoofed:
            std = _advance(self._s, pos, vel, predict, dt, ax, ay, q_pp, q_pv, q_vv)
            predict = False
            yx, svx = _innovation(self._s[0], gx, r, d)
            yy, svy = _innovation(self._s[1], gy, r, d)
            if mon.retrust(yx * yx <= self._gate2 * svx and yy * yy <= self._gate2 * svy):
                self._fail_since = None
            else:
                self._use = "spoofed"
                self._est = HorizontalEstimate(t_s, pos, vel, std, self._use)
                return self._est
        # A rejected fix resets the position once the receiver has failed the gate for reset_after_s.
        reset_on_fail = self._fail_since is not None and t_s - self._fail_since >= self.config.reset_after_s
        passed, std = _advance_and_fuse(
            self._s, pos, vel, predict, dt, ax, ay, q_pp, q_pv, q_vv, gx, gy, r, d, self._gate2, reset_on_fail
        )
        if passed or reset_on_fail:
            self._fail_since = None
        elif self._fail_since is None:
            self._fail_since = t_s
        self._use = "fused" if passed or reset_on_fail else "rejected"
        self._est = HorizontalEstimate(t_s, pos, vel, std, self._use)
        return self._est


class SpoofMonitor:
    """Spoofing detection from what the receiver reports: a C/N0 jump and the velocity disagreement.

    `spoofed` says whether GNSS is held out; `detected_at` (s) and `reason` ("cn0" | "velocity") record
    the latest detection.
    """

    def __init__(self, cfg: HorizontalConfig) -> None:
        self._jump = cfg.cn0_jump_db
        self._cn0_window = cfg.cn0_window_s
        self._agc_drop = cfg.agc_drop_db
        self._cn0: deque[tuple[float, float, float]] = deque()  # (t, C/N0, AGC) of the window
        self._retrust = cfg.retrust_passes
        self._window = cfg.vel_window_s
        self._arm_agc, self._arm_cn0 = cfg.vel_arm_agc_db, cfg.vel_arm_cn0_dbhz
        self._bias = cfg.vel_accel_bias_mps2
        self._q = cfg.accel_noise_density**2
        # the χ²(2) quantile of the two axes' squared normalised disagreements: P(χ²₂ > x) = e^(−x/2)
        self._vel_limit = None if cfg.vel_false_alarm is None else -2.0 * math.log(cfg.vel_false_alarm)
        self._imu: deque[tuple[float, float, float]] = deque()  # (t, ∫ax dt, ∫ay dt)
        self._vel: deque[tuple[float, float, float, float, float]] = deque()  # (t, vx, vy, ∫ax, ∫ay)
        self.clear()

    def clear(self) -> None:
        """Forget everything (on reset)."""
        self.spoofed = False
        self.detected_at: float | None = None
        self.reason = ""
        self.cn0_rise = math.nan  # dB, the latest C/N0 rise over the window
        self._cn0.clear()
        self._lost_lock = False
        self._passes = 0
        self.vel_nis = math.nan  # the latest velocity-check statistic
        self._imu.clear()
        self._vel.clear()

    def _detect(self, t_s: float, reason: str) -> None:
        self.spoofed = True
        self.detected_at = t_s
        self.reason = reason
        self._lost_lock = False
        self._passes = 0
        self._vel.clear()

    def watch(self, t_s: float, status: GnssStatus) -> None:
        """A C/N0 step up within the window, without the AGC falling, means a spoofer took the loops."""
        if status.fix_type == "none":
            if self.spoofed:
                self._lost_lock = True  # the receiver let go of the signals it tracked
            self._cn0.clear()
            return
        hist = self._cn0
        hist.append((t_s, status.cn0_dbhz, status.agc_db))
        while hist[0][0] < t_s - self._cn0_window - 1e-9:
            hist.popleft()
        if self._jump is None or self.spoofed:
            return
        _, low, agc_then = min(hist, key=lambda h: h[1])
        self.cn0_rise = status.cn0_dbhz - low
        if self.cn0_rise > self._jump and status.agc_db - agc_then >= -self._agc_drop:
            self._detect(t_s, "cn0")

    def integrate(self, t_s: float, dt: float, ax: float, ay: float) -> None:
        """Integrate the IMU's world acceleration (every filter step): the velocity change it explains."""
        hist = self._imu
        if hist:
            _, ix, iy = hist[-1]
            hist.append((t_s, ix + ax * dt, iy + ay * dt))
            while hist[0][0] < t_s - self._window - 1.0:  # keep W plus the receiver's latency
                hist.popleft()
        else:
            hist.append((t_s, 0.0, 0.0))

    def _imu_at(self, t_s: float) -> tuple[float, float] | None:
        """The integrated IMU velocity at the newest filter step at or before t_s."""
        for t, ix, iy in reversed(self._imu):
            if t <= t_s + 1e-9:
                return ix, iy
        return None

    def check_velocity(self, gnss: GnssSample) -> None:
        """The receiver's velocity change over W against the IMU's, normalised: χ²(2) when consistent.

        e = (v_gnss(t) − v_gnss(t − W)) − ∫ a dt over the same W (both at the samples' own times), with
        variance 2·sAcc² + q²·W + (b·W)² per axis (receiver noise at both ends, the filter's white
        acceleration noise q, an acceleration bias b).
        """
        if self._vel_limit is None:
            return
        status = gnss.status
        if status.agc_db <= self._arm_agc or status.cn0_dbhz < self._arm_cn0:  # no spoofer's signature
            self._vel.clear()
            return
        t = gnss.t_s
        imu = self._imu_at(t)
        if imu is None:
            return
        vx, vy = gnss.vel_w.tolist()[:2]
        samples = self._vel
        samples.append((t, vx, vy, imu[0], imu[1]))
        while samples[0][0] < t - self._window - 1e-9:
            samples.popleft()
        t0, vx0, vy0, ix0, iy0 = samples[0]
        w = t - t0
        if w < self._window - 1e-9:
            return
        ex = (vx - vx0) - (imu[0] - ix0)
        ey = (vy - vy0) - (imu[1] - iy0)
        sacc = gnss.status.sigma_vel_mps
        var = 2.0 * sacc * sacc + self._q * w + (self._bias * w) ** 2
        self.vel_nis = (ex * ex + ey * ey) / var
        if self.vel_nis > self._vel_limit:
            self._detect(t, "velocity")

    def retrust(self, passed: bool) -> bool:
        """While held out: count gate passes once the receiver has shown it left the counterfeit."""
        self._passes = self._passes + 1 if passed and self._lost_lock else 0
        if self._passes < self._retrust:
            return False
        self.spoofed = False
        return True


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
        _reset(s[0], gx, r, d)
        _reset(s[1], gy, r, d)
    return passed, _advance(s, pos, vel, False, dt, ax, ay, q_pp, q_pv, q_vv)


@kernel
def _reset(s: np.ndarray, z: float, r: float, d: float) -> None:
    """One axis reset to a fix taken d seconds ago, keeping the velocity: p = z + v·d, the fix carried to
    now, with Var(p) = r + d²·Pvv and Cov(p, v) = d·Pvv (p is the fix plus d times the velocity)."""
    v, pvv = s[1], s[4]
    s[0] = z + d * v
    s[2] = r + d * d * pvv
    s[3] = d * pvv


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
