"""The paper's six-state altitude EKF (eq. 16-26, errata of DESIGN section 12 fixed), on filterpy.

State X = [z, vz, az, b1, b2, b3] (eq. 16; X is the state, not the observation): height (m, world z
of the body origin), vertical speed, vertical acceleration, and the biases of the barometer (b1, m),
of a vertical-velocity sensor (b2, m/s) and of the accelerometer's vertical channel (b3, m/s^2).

Measurements, each fused on its own with its own H row and R (eq. 23's H = [I4 0] does not fit a
six-state X):
    accelerometer (specific force rotated to the world, minus g)   az + b3
    barometer                                                       z + b1
    RTK, m-level GNSS, ultrasonic                                   z        (unbiased references)
Observability: b3 is observable whenever any height source is fused (the height's curvature tells
az from the accelerometer's reading), and directly during the at-rest alignment. b1 is observable
only while an unbiased reference (RTK, GNSS, ultrasonic) is fused alongside the barometer; with the
barometer alone, z and b1 cannot be told apart, so b1's random walk is frozen then (P stays
bounded). b2 would be observable from GNSS vertical velocity (vz + b2), which our sensors do not
deliver: it gets no random walk and keeps its prior.

f is linear here (A is constant), so eq. 17-20 reduce to the exact constant-acceleration step and
the filter is in effect a linear Kalman filter; the EKF form is kept so that nonlinear terms (drag,
a tilted rangefinder model) can be added to f or h.

Robustness, after PX4 EKF2: a chi-square innovation gate per update (5 sigma); a sensor whose data
fail the gate for `fault_after_s` is declared faulty and dropped, and healthy again after passing
for `recover_after_s`; if a failing sensor is the only height source left for `reset_after_s`, the
height is reset to it. With every height source lost the filter dead-reckons on the accelerometer
and its covariance grows accordingly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from pydantic import Field

from uavctl.config import Strict
from uavctl.estimation.heights import SOURCE_PRIORITY, UNBIASED_SOURCES, ReferenceConfig, ReferenceSelector
from uavctl.messages import AltitudeEstimate, HeightSample, HeightSource

Z, VZ, AZ, B1, B2, B3 = range(6)

# The transition Jacobian A = ∂f/∂X of f(X) = [vz, az, 0, 0, 0, 0] (eq. 18); it is constant.
_A = np.zeros((6, 6))
_A[Z, VZ] = 1.0
_A[VZ, AZ] = 1.0

# Measurement rows (eq. 23 replaced by one row per sensor).
_H_ACCEL = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]])
_H_BARO = np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
_H_HEIGHT = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
_H_VZ = np.array([[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]])
_H_AZ = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
# The state indices where each of these rows is 1 (the others are 0), for the exact shortcuts below.
_UNIT_ROWS = {
    id(h): tuple(np.flatnonzero(h[0]).tolist()) for h in (_H_ACCEL, _H_BARO, _H_HEIGHT, _H_VZ, _H_AZ)
}


class EkfConfig(Strict):
    """Altitude EKF parameters. Noise defaults follow DESIGN section 5; gates and timings PX4 EKF2."""

    jerk_psd: Annotated[float, Field(gt=0.0, le=1e4)] = 1.0
    """m^2/s^5, spectral density of the vertical jerk driving az (a random walk); (0, 1e4]."""
    accel_noise_mps2: Annotated[float, Field(gt=0.0, le=10.0)] = 0.04
    """m/s^2, 1-sigma of one accel_up value: the mean of the 500 Hz IMU over a 100 Hz step,
    4e-3 m/s^2/sqrt(Hz) × sqrt(100 Hz) (DESIGN section 5); (0, 10]."""
    accel_bias_rw: Annotated[float, Field(ge=0.0, le=1.0)] = 6e-3
    """m/s^3/sqrt(Hz), accelerometer bias random walk (ADIS16448 model); [0, 1]."""
    baro_bias_rw: Annotated[float, Field(ge=0.0, le=1.0)] = 0.01
    """m/sqrt(s), barometer drift random walk, active only while an unbiased reference is fused; [0, 1]."""
    init_z_std_m: Annotated[float, Field(gt=0.0, le=100.0)] = 0.5
    """m, 1-sigma of the height given to `reset`; (0, 100]."""
    init_vz_std_mps: Annotated[float, Field(gt=0.0, le=100.0)] = 0.1
    """m/s, 1-sigma of the initial vertical speed (the vehicle starts at rest); (0, 100]."""
    init_az_std_mps2: Annotated[float, Field(gt=0.0, le=100.0)] = 0.1
    """m/s^2, 1-sigma of the initial vertical acceleration; (0, 100]."""
    init_baro_bias_std_m: Annotated[float, Field(gt=0.0, le=100.0)] = 0.5
    """m, 1-sigma of the barometer bias b1 at reset; (0, 100]."""
    init_vel_bias_std_mps: Annotated[float, Field(gt=0.0, le=100.0)] = 0.1
    """m/s, 1-sigma of b2 (unobservable here: it keeps this value); (0, 100]."""
    init_accel_bias_std_mps2: Annotated[float, Field(gt=0.0, le=10.0)] = 0.2
    """m/s^2, 1-sigma of the accelerometer bias b3 at reset (turn-on bias up to 0.2); (0, 10]."""
    gate_sigma: Annotated[float, Field(gt=0.0, le=100.0)] = 5.0
    """Innovation gate in standard deviations (PX4 EKF2_*_GATE = 5); (0, 100]."""
    fault_after_s: Annotated[float, Field(gt=0.0, le=60.0)] = 1.0
    """s, failing the gate this long makes a sensor faulty; (0, 60]."""
    recover_after_s: Annotated[float, Field(gt=0.0, le=60.0)] = 2.0
    """s, a faulty sensor passing the gate this long is healthy again; (0, 60]."""
    reset_after_s: Annotated[float, Field(gt=0.0, le=60.0)] = 5.0
    """s, a sensor failing this long while nothing else is fused resets the height to it (PX4: 5 s)."""
    align_s: Annotated[float, Field(ge=0.0, le=60.0)] = 1.0
    """s, after `reset` the vehicle is at rest this long (flights start at rest); 0 disables; [0, 60]."""
    zupt_sigma_mps: Annotated[float, Field(gt=0.0, le=1.0)] = 0.01
    """m/s, 1-sigma of the at-rest pseudo-measurements vz = 0 (and az = 0 in m/s^2); (0, 1]."""
    reference: ReferenceConfig = ReferenceConfig()
    """Which sources count as available for the height reference."""


class AltitudeFilter(ExtendedKalmanFilter):
    """filterpy's EKF with the paper's second-order prediction (eq. 17) and a scalar update."""

    def __init__(self) -> None:
        super().__init__(dim_x=6, dim_z=1)
        self._dt = -1.0

    @staticmethod
    def f(x: np.ndarray) -> np.ndarray:
        """Eq. 17's f(X): the time derivative of the state (constant-acceleration kinematics)."""
        return _A @ x

    def set_dt(self, dt: float, q: np.ndarray) -> None:
        """Set the step length and its process noise.

        Departure from eq. 20 (Ω = I + AΔt): P is propagated with Ω = I + AΔt + A²Δt²/2, the same
        second-order expansion eq. 17 uses for X, so X and P follow one transition; A³ = 0, so this
        is the exact exp(AΔt) of the constant-acceleration model.
        """
        if abs(dt - self._dt) > 1e-9:  # the estimator runs at a fixed rate: rebuild F rarely
            self._dt = dt
            self.F = np.eye(6) + _A * dt + (_A @ _A) * (0.5 * dt * dt)
        self.Q = q

    def predict_x(self, u: object = 0) -> None:
        """Eq. 17: X(k+1|k) = X + f(X)Δt + A·f(X)·Δt²/2.

        With f(X) = A·X = [vz, az, 0, 0, 0, 0] and A·f(X) = [az, 0, ...] (A only shifts entries), written
        out per element with the same operations numpy would do, so the result is bit-identical.
        """
        dt = self._dt
        c = 0.5 * dt * dt
        x0, x1, x2, x3, x4, x5 = self.x[:, 0].tolist()
        self.x = np.array(
            [
                [x0 + x1 * dt + x2 * c],
                [x1 + x2 * dt + 0.0 * c],
                [x2 + 0.0 * dt + 0.0 * c],
                [x3 + 0.0 * dt + 0.0 * c],
                [x4 + 0.0 * dt + 0.0 * c],
                [x5 + 0.0 * dt + 0.0 * c],
            ]
        )

    def innovation(self, z: float, h: np.ndarray, r: float) -> tuple[float, float]:
        """Innovation y = z − h·x and its variance S = h·P·hᵀ + r, for the gate."""
        y = z - (h @ self.x).item()
        s = (h @ self.P @ h.T).item() + r
        return y, s

    def update_scalar(self, z: float, h: np.ndarray, r: float) -> None:
        """filterpy's `update` specialised for one scalar measurement with a linear row `h`.

        Same maths (eq. 22, 25, and eq. 26 in the Joseph form filterpy uses): K = P·hᵀ/S,
        x += K·(z − h·x), P = (I − K·h)·P·(I − K·h)ᵀ + K·r·Kᵀ. The scalar S needs no matrix
        inverse, which makes one update about three times cheaper than the general call.
        """
        idx = _UNIT_ROWS.get(id(h))
        if idx is None:  # a general row
            pht = self.P @ h.T
            s = (h @ pht).item() + r
            k = pht / s
            y = z - (h @ self.x).item()
        else:
            # h has ones at `idx` and zeros elsewhere: P·hᵀ, h·P·hᵀ and h·x are sums of the selected
            # entries, exactly what the matrix products give (a product with 0 or 1 is exact).
            p, x = self.P, self.x
            if len(idx) == 1:
                (i,) = idx
                pht = p[:, i : i + 1].copy()
                s = pht.item(i) + r
                y = z - x.item(i)
            else:
                i, j = idx
                pht = p[:, i : i + 1] + p[:, j : j + 1]
                s = (pht.item(i) + pht.item(j)) + r
                y = z - (x.item(i) + x.item(j))
            k = pht / s
        self.x = self.x + k * y
        # k·h and k·kᵀ have one product per entry: the broadcast products equal the matrix products.
        ikh = self._I - k * h
        self.P = ikh @ self.P @ ikh.T + (k * k.T) * r
        self.y, self.S, self.K = y, s, k


@dataclass(slots=True)
class _Health:
    """Gate bookkeeping of one sensor."""

    healthy: bool = True
    fail_since: float | None = None  # s, start of the current run of gate failures
    pass_since: float | None = None  # s, start of the current run of gate passes


class AltitudeEkf:
    """Altitude estimator protocol: `step(t_s, accel_up_mps2, heights)` at the estimator rate, `reset(z0)`."""

    kind = "ekf"
    sensor_names: tuple[str, ...] = SOURCE_PRIORITY

    def __init__(self, config: EkfConfig | None = None) -> None:
        self.config = cfg = config or EkfConfig()
        self._kf = AltitudeFilter()
        self._ref = ReferenceSelector(cfg.reference)
        self._r_accel = cfg.accel_noise_mps2**2
        self._r_zupt = cfg.zupt_sigma_mps**2
        self._gate2 = cfg.gate_sigma**2
        self._q_dt = -1.0
        self._q_frozen = self._q_learning = np.zeros((6, 6))
        self.reset(0.0)

    def reset(self, z0: float) -> None:
        """Start again at height z0 (m), at rest; the at-rest alignment runs for `align_s`."""
        cfg = self.config
        kf = self._kf
        kf.x = np.array([[z0], [0.0], [0.0], [0.0], [0.0], [0.0]])
        kf.P = np.diag(
            [
                cfg.init_z_std_m**2,
                cfg.init_vz_std_mps**2,
                cfg.init_az_std_mps2**2,
                cfg.init_baro_bias_std_m**2,
                cfg.init_vel_bias_std_mps**2,
                cfg.init_accel_bias_std_mps2**2,
            ]
        )
        self._t: float | None = None
        self._align_until: float | None = None
        self._health = {s: _Health() for s in SOURCE_PRIORITY}
        self._last_fused: dict[str, float] = {}
        self._ref.clear()
        self._est = self._report(0.0, "none")

    def estimate(self) -> AltitudeEstimate:
        """The latest estimate (at z0 before the first step)."""
        return self._est

    @property
    def state(self) -> np.ndarray:
        """The state [z, vz, az, b1, b2, b3] (a copy)."""
        return self._kf.x[:, 0].copy()

    @property
    def covariance(self) -> np.ndarray:
        """The 6x6 state covariance (a copy)."""
        return self._kf.P.copy()

    def _process_noise(self, dt: float, b1_observable: bool) -> np.ndarray:
        """Eq. 21's Q for one step: white jerk into [z, vz, az], random walks of b1 (if observable) and b3.

        Both variants are cached for the last dt (the estimator runs at a fixed rate).
        """
        if abs(dt - self._q_dt) > 1e-9:
            cfg = self.config
            q = np.zeros((6, 6))
            # Discrete white-jerk noise on the constant-acceleration triple (integrated jerk PSD).
            q[:3, :3] = cfg.jerk_psd * np.array(
                [
                    [dt**5 / 20.0, dt**4 / 8.0, dt**3 / 6.0],
                    [dt**4 / 8.0, dt**3 / 3.0, dt**2 / 2.0],
                    [dt**3 / 6.0, dt**2 / 2.0, dt],
                ]
            )
            q[B3, B3] = cfg.accel_bias_rw**2 * dt  # b2: no random walk (unobservable)
            self._q_frozen = q
            self._q_learning = q.copy()
            self._q_learning[B1, B1] = cfg.baro_bias_rw**2 * dt
            self._q_dt = dt
        return self._q_learning if b1_observable else self._q_frozen

    def step(
        self, t_s: float, accel_up_mps2: float | None, heights: Sequence[HeightSample]
    ) -> AltitudeEstimate:
        """Predict to t_s, fuse the mean accelerometer reading and each height sample, report."""
        kf = self._kf
        cfg = self.config
        if self._t is None:
            self._align_until = t_s + cfg.align_s if cfg.align_s > 0.0 else None
        elif t_s > self._t:
            dt = t_s - self._t
            last_unbiased = max(self._last_fused.get(s, -math.inf) for s in UNBIASED_SOURCES)
            b1_observable = t_s - last_unbiased <= cfg.reference.source_timeout_s
            kf.set_dt(dt, self._process_noise(dt, b1_observable))
            kf.predict()
        self._t = t_s

        if self._align_until is not None:
            if t_s <= self._align_until:
                # At-rest alignment (not in the paper; the standard INS zero-velocity update): vz = 0
                # and az = 0 make b3 observable from the accelerometer alone before the flight starts.
                kf.update_scalar(0.0, _H_VZ, self._r_zupt)
                kf.update_scalar(0.0, _H_AZ, self._r_zupt)
            else:
                self._align_until = None
        if accel_up_mps2 is not None:
            # Not gated: the accelerometer drives the prediction (az follows it within a few steps).
            kf.update_scalar(accel_up_mps2, _H_ACCEL, self._r_accel)
        for sample in heights:
            self._fuse(sample, t_s)

        self._est = self._report(t_s, self._ref.active(t_s, self._healthy()))
        return self._est

    def _healthy(self) -> dict[str, bool]:
        return {s: h.healthy for s, h in self._health.items()}

    def _report(self, t_s: float, source: HeightSource) -> AltitudeEstimate:
        x, p = self._kf.x, self._kf.P
        return AltitudeEstimate(
            t_s=t_s,
            z_m=x[Z, 0],
            vz_mps=x[VZ, 0],
            az_mps2=x[AZ, 0],
            z_std_m=math.sqrt(p[Z, Z]),
            vz_std_mps=math.sqrt(p[VZ, VZ]),
            source=source,
            health=self._healthy(),
        )

    def _fuse(self, sample: HeightSample, t_s: float) -> None:
        """Gate one height sample, update the sensor's health, and fuse it if it passes."""
        cfg = self.config
        kf = self._kf
        src = sample.source
        h = _H_BARO if src == "baro" else _H_HEIGHT
        r = sample.sigma_m**2
        y, s = kf.innovation(sample.z_m, h, r)
        passed = y * y <= self._gate2 * s
        st = self._health[src]
        self._ref.note(sample)
        if passed:
            st.fail_since = None
            if st.pass_since is None:
                st.pass_since = t_s
            if not st.healthy and t_s - st.pass_since >= cfg.recover_after_s:
                st.healthy = True
            if st.healthy:
                kf.update_scalar(sample.z_m, h, r)
                self._last_fused[src] = t_s
            return
        st.pass_since = None
        if st.fail_since is None:
            st.fail_since = t_s
        failing = t_s - st.fail_since
        if st.healthy and failing >= cfg.fault_after_s:
            st.healthy = False
        others = max((t for o, t in self._last_fused.items() if o != src), default=-math.inf)
        if failing >= cfg.reset_after_s and others < t_s - cfg.reset_after_s:
            self._reset_height_to(sample, h, r)
            st.healthy, st.fail_since, st.pass_since = True, None, t_s
            self._last_fused[src] = t_s

    def _reset_height_to(self, sample: HeightSample, h: np.ndarray, r: float) -> None:
        """PX4-style height reset: the only source left disagrees for long, so believe it.

        z jumps by the innovation and its correlations are cleared; vz, az and the biases are kept.
        For the barometer z = baro − b1, so var z = r + var b1 and cov(z, b1) = −var b1.
        """
        kf = self._kf
        y = sample.z_m - (h @ kf.x).item()
        x = kf.x.copy()
        x[Z, 0] += y
        kf.x = x
        p = kf.P.copy()
        p[Z, :] = 0.0
        p[:, Z] = 0.0
        p[Z, Z] = r
        if sample.source == "baro":
            p[Z, Z] += p[B1, B1]
            p[Z, B1] = p[B1, Z] = -p[B1, B1]
        kf.P = p
