"""The paper's six-state altitude EKF (eq. 16-26, errata of docs/design.md section 12 fixed), on filterpy.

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

Bad vertical accelerometer, after PX4 EKF2's `bad_acc_vertical`: a step in the accelerometer's bias
is taken by the slow b3 random walk as real acceleration, so z drifts from every unbiased reference
and the gate would declare the best sensor faulty. The signature that tells this from a faulty
reference: the residual of a reference against the IMU-only (dead-reckoned) height grows
quadratically, r(τ) = c0 + c1·τ + (a/2)·τ² with a = the unmodelled acceleration, by the same a in
every unbiased reference, whereas a jump in one reference is a step (a = 0) and a walk-off is a ramp
(a = 0) in that source only. `AccelCheck` fits that quadratic to each source's residuals since its
innovations last changed sign; a significant, well-fitting, common a flags "accel" bad for
`bad_accel_hold_s`. Meanwhile b3's random walk is inflated (it re-converges in about a second), its
variance and that of z and vz are inflated once by the detected error, and the unbiased references
are fused with their innovation clipped to the gate instead of rejected (PX4 does the same), so
they are not declared faulty for the IMU's fault.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import Field

from uavctl.config import Strict
from uavctl.estimation.accel_check import DIFFER_SIGMA, AccelCheck
from uavctl.estimation.ekf_core import (
    AZ,
    B1,
    B3,
    H_BARO,
    H_HEIGHT,
    IMU_CHECK,
    IMU_FDI,
    VZ,
    Z,
    altitude_filter,
    ekf_step,
    fuse_delayed,
    fuse_height,
)
from uavctl.estimation.fdi import (
    BLAMED,
    HEALTHY,
    ISOLATED,
    STATE_NAMES,
    SUSPECT,
    FdiConfig,
    FdiEvent,
    HeightFdi,
)
from uavctl.estimation.heights import (
    SOURCE_PRIORITY,
    UNBIASED_SOURCES,
    ReferenceConfig,
    ReferenceSelector,
)
from uavctl.flightlog import FlightLog, HealthEvent
from uavctl.messages import AltitudeEstimate, HeightSample, HeightSource
from uavctl.registry import settings


class EkfConfig(Strict):
    """Altitude EKF parameters. Noise defaults follow docs/design.md section 5; gates and timings PX4 EKF2."""

    jerk_psd: Annotated[float, Field(gt=0.0, le=1e4)] = 1.0
    """m^2/s^5, spectral density of the vertical jerk driving az (a random walk); (0, 1e4]."""
    accel_noise_mps2: Annotated[float, Field(gt=0.0, le=10.0)] = 0.04
    """m/s^2, 1-sigma of one accel_up value: the mean of the 500 Hz IMU over a 100 Hz step,
    4e-3 m/s^2/sqrt(Hz) × sqrt(100 Hz) (docs/design.md section 5); (0, 10]."""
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
    accel_check_sigma: Annotated[float, Field(gt=0.0, le=100.0)] = 4.0
    """Significance (in standard errors) of the fitted common acceleration needed to flag the
    accelerometer bad; (0, 100]."""
    accel_check_min_mps2: Annotated[float, Field(gt=0.0, le=10.0)] = 0.1
    """m/s^2, smallest fitted accelerometer error that flags it bad; (0, 10]."""
    accel_check_min_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.5
    """s, shortest run of same-sign innovations of one source that is fitted; (0, 10]."""
    accel_check_window_s: Annotated[float, Field(gt=0.0, le=30.0)] = 2.0
    """s, longest stretch of a source's residuals that is fitted; (0, 30]."""
    bad_accel_hold_s: Annotated[float, Field(gt=0.0, le=60.0)] = 3.0
    """s, the accelerometer stays flagged bad this long after the last detection (PX4 holds
    `bad_acc_vertical` for BADACC_PROBATION); (0, 60]."""
    bad_accel_noise_mps2: Annotated[float, Field(gt=0.0, le=100.0)] = 1.0
    """m/s^2, 1-sigma given to the accelerometer's reading while it is flagged bad: az then follows the
    height sources' curvature more than the reading (a frozen or stepped accelerometer would otherwise hold
    az, which the height controller's acceleration loop feeds back); (0, 100]."""
    bad_accel_bias_rw: Annotated[float, Field(gt=0.0, le=10.0)] = 0.5
    """m/s^3/sqrt(Hz), b3 random walk while the accelerometer is flagged bad: a 0.4 m/s^2 step is
    within one sigma after about a second; (0, 10]."""
    reference: ReferenceConfig = ReferenceConfig()
    """Which sources count as available for the height reference."""
    fdi: FdiConfig = FdiConfig()
    """Fault detection and isolation of the height sources (uavctl/estimation/fdi.py)."""
    trust_sigma: Annotated[float, Field(gt=0.0, le=100.0)] = 3.0
    """When an unbiased source the FDI vouches for fails the gate (the filter, not the source, is off), z's
    variance is grown until its innovation is this many sigma, and it is fused; (0, 100]."""


def _q_index(b1_observable: bool, bad_accel: bool) -> int:
    """Which of the four process-noise variants (`AltitudeEkf._set_dt`) a step uses."""
    return 2 * b1_observable + bad_accel


@dataclass(slots=True)
class _Health:
    """Gate bookkeeping of one sensor, with its fixed traits (looked up once per sample)."""

    index: float  # its index in `AltitudeEkf.sensor_names` (the innovation log's sensor column)
    baro: bool  # measures z + b1 (else z)
    unbiased: bool  # in UNBIASED_SOURCES
    healthy: bool = True
    fail_since: float | None = None  # s, start of the current run of gate failures
    pass_since: float | None = None  # s, start of the current run of gate passes


class AltitudeEkf:
    """The paper's altitude EKF with fault detection and isolation (module docstring), as an
    AltitudeEstimator: `step(t_s, accel_up_mps2, heights)` at the estimator rate, `reset(z0)`."""

    kind = "ekf"
    sensor_names: tuple[str, ...] = (*SOURCE_PRIORITY, "accel")

    def __init__(self, params: EkfConfig | Mapping | None = None, **kwargs: object) -> None:
        """`params`: the settings (or a mapping of them; None: defaults), as for any plug-in (docs/plugins.md)."""
        self.config = cfg = settings(EkfConfig, params, "AltitudeEkf")
        self._kf = altitude_filter()()
        self._ref = ReferenceSelector(cfg.reference)
        self._r_accel = cfg.accel_noise_mps2**2
        self._r_accel_bad = cfg.bad_accel_noise_mps2**2
        self._r_zupt = cfg.zupt_sigma_mps**2
        self._gate2 = cfg.gate_sigma**2
        self._timeout = cfg.reference.source_timeout_s
        self._q_dt = -1.0  # s, the step F and the Q variants were built for (`_set_dt`)
        self._q_views = list(self._kf.q_variants())
        self._check = AccelCheck(cfg)
        self._recover_after = cfg.recover_after_s
        self._h_delayed = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]])  # a delayed sample's row (`_fuse`)
        self._hp, self._pht = np.empty((1, 6)), np.empty((6, 1))  # its h·P and P·hᵀ
        self.fdi = HeightFdi(cfg.fdi, SOURCE_PRIORITY, self._timeout, cfg.baro_bias_rw)
        # the two IMU-only tracks live in the filter's buffer, which the step kernel advances (ekf_core's layout)
        mem = self._kf.mem
        self._check.imu = mem[IMU_CHECK : IMU_CHECK + 3]
        self.fdi.consistency.imu = mem[IMU_FDI : IMU_FDI + 4]
        self.reset(0.0)

    def reset(self, z0: float) -> None:
        """Start again at height z0 (m), at rest; the at-rest alignment runs for `align_s`."""
        cfg = self.config
        kf = self._kf
        kf.x[:, 0] = (z0, 0.0, 0.0, 0.0, 0.0, 0.0)
        kf.P[...] = np.diag(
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
        self._health = {
            s: _Health(float(i), s == "baro", s in UNBIASED_SOURCES) for i, s in enumerate(SOURCE_PRIORITY)
        }
        self._last_fused: dict[str, float] = {}
        self._last_unbiased = -math.inf  # s, when an unbiased reference was last fused
        self._bad_accel_until = -math.inf
        self._bad_accel = False
        self._accel_stuck = False  # the IMU stage found the accelerometer frozen (`set_accel_stuck`)
        self._accel_missing = False  # the last step had no accelerometer data (frozen, or an IMU gap)
        self._check.reset(z0)
        self.fdi.reset(z0)
        self._readmit: set[str] = set()  # sources readmitted by the FDI, whose next sample grows P
        self._active: HeightSource = "none"
        self._new_ref = False  # the reference changed: its next sample may grow P instead of jumping
        self._states: tuple[int, ...] = (HEALTHY,) * len(self.sensor_names)
        self._reasons: tuple[str, ...] = ("",) * len(self.sensor_names)
        self.events: list[FdiEvent] = []
        self._track: list[tuple[float, ...]] = []  # (t, z, vz, P_zz, P_zv, P_vv) per step, for NEES
        self._nis: list[tuple[float, float, float]] = []  # (t, sensor index, y²/S) per height sample
        self._ref.clear()
        self._est = self._report(0.0, "none", self._healthy())

    def record_into(self, log: FlightLog) -> None:
        """Give the flight log this filter's track, its innovations and the sensor state changes."""
        log.ekf_track = np.array(self._track, dtype=float).reshape(-1, 6)
        log.ekf_nis = np.array(self._nis, dtype=float).reshape(-1, 3)
        log.health_events = [HealthEvent(e.t_s, e.sensor, e.state, e.reason) for e in self.events]

    def set_accel_stuck(self, stuck: bool) -> None:
        """The IMU stage found the accelerometer frozen (or live again): it names the reason of the
        steps without accelerometer data (`attitude.AccelFreeze`)."""
        self._accel_stuck = stuck

    @property
    def sensor_states(self) -> tuple[int, ...]:
        """Each sensor's state code in `sensor_names` order (fdi.HEALTHY, SUSPECT, ISOLATED); the same
        tuple object until one changes."""
        return self._states

    def _update_states(self, t_s: float) -> None:
        """Combine the FDI verdicts, the gate's and the accelerometer check's into each sensor's state,
        and record the changes as events."""
        codes, reasons = [], []
        for name in self.sensor_names:
            if name == "accel":
                if self._accel_missing:
                    code, reason = ISOLATED, "stuck" if self._accel_stuck else "no data"
                elif self._bad_accel:
                    code, reason = ISOLATED, "accel check"
                else:
                    code, reason = HEALTHY, ""
            else:
                fs, gs = self.fdi.states[name], self._health[name]
                if fs.code == ISOLATED:
                    code, reason = ISOLATED, fs.reason
                elif not gs.healthy:
                    code, reason = ISOLATED, "innovation gate"
                elif fs.code == SUSPECT:
                    code, reason = SUSPECT, fs.reason
                elif gs.fail_since is not None:
                    code, reason = SUSPECT, "innovation gate"
                else:
                    code, reason = HEALTHY, ""
            codes.append(code)
            reasons.append(reason)
        if tuple(codes) != self._states or tuple(reasons) != self._reasons:
            old = zip(self._states, self._reasons, strict=True)
            for name, (c0, r0), c1, r1 in zip(self.sensor_names, old, codes, reasons, strict=True):
                if c0 != c1 or r0 != r1:
                    self.events.append(FdiEvent(t_s, name, STATE_NAMES[c1], r1))
            self._states, self._reasons = tuple(codes), tuple(reasons)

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

    def _set_dt(self, dt: float) -> None:
        """Build F for a step of dt (`AltitudeFilter.set_dt`) and eq. 21's Q in its four variants, which
        `ekf_step` picks from (`_q_index`): white jerk into [z, vz, az], random walks of b1 (if observable)
        and b3 (inflated while the accelerometer is flagged bad). Called when dt changes (rarely: the
        estimator runs at a fixed rate)."""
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
        # b2: no random walk (unobservable)
        variants = self._kf.q_variants()
        for learn in (False, True):
            for bad in (False, True):
                qv = variants[_q_index(learn, bad)]
                qv[...] = q
                qv[B1, B1] = cfg.baro_bias_rw**2 * dt if learn else 0.0
                qv[B3, B3] = (cfg.bad_accel_bias_rw if bad else cfg.accel_bias_rw) ** 2 * dt
        self._kf.set_dt(dt, variants[0])
        self._q_dt = dt

    def step(self, t_s: float, accel_up_mps2: float | None, heights: Sequence[HeightSample]) -> AltitudeEstimate:
        """Predict to t_s, fuse the mean accelerometer reading and each height sample, report."""
        kf = self._kf
        bad_accel = t_s < self._bad_accel_until
        if bad_accel != self._bad_accel:
            self._bad_accel, self._health_now = bad_accel, None
        predict, dt, q_index = False, 0.0, 0
        if self._t is None:
            cfg = self.config
            self._align_until = t_s + cfg.align_s if cfg.align_s > 0.0 else None
        elif t_s > self._t:
            dt = t_s - self._t
            if abs(dt - self._q_dt) > 1e-9:
                self._set_dt(dt)
            q_index = 2 * (t_s - self._last_unbiased <= self._timeout) + bad_accel  # `_q_index`: b1 observable?
            kf.Q = self._q_views[q_index]
            predict = True
        self._t = t_s
        zupt = False
        if self._align_until is not None:
            if t_s <= self._align_until:
                zupt = True
            else:
                self._align_until = None
        has_accel = accel_up_mps2 is not None
        missing = not has_accel and predict
        if missing != self._accel_missing:
            self._accel_missing, self._health_now = missing, None
        dz, dv, anchored, y, s, z, vz, az, z_std, vz_std, p_zv = ekf_step(
            kf.mem,
            q_index,
            kf.dt,
            dt,
            predict,
            zupt,
            self._r_zupt,
            has_accel,
            accel_up_mps2 if has_accel else 0.0,
            self._r_accel_bad if bad_accel else self._r_accel,
            bad_accel,
        )
        if zupt or has_accel:
            kf.y, kf.S = y, s
        if anchored:
            self._check.reanchored(dz, dv, t_s)
        if not heights:
            health = self._health_now or self._healthy()
            self._est = AltitudeEstimate(t_s, z, vz, az, z_std, vz_std, self._active_ref(t_s, health), health)
            self._track.append((t_s, z, vz, z_std * z_std, p_zv, vz_std * vz_std))
            return self._est
        for sample in heights:
            latest = self._fuse(sample, t_s)
        if (self._check.ready and self._check_accel(t_s)) or latest is None:
            x, p = kf.x, kf.P
            latest = x.item(Z), x.item(VZ), x.item(AZ), math.sqrt(p.item(Z, Z)), math.sqrt(p.item(VZ, VZ))
        p = kf.P
        fdi = self.fdi
        if fdi.consistency.snapshot_due(t_s):
            fdi.after_step(t_s, kf.x.item(VZ), p.item(VZ, VZ), p.item(B3, B3), self._bad_accel or self._accel_missing)
        if fdi.changed:
            fdi.changed, self._health_now = False, None
        health = self._health_now or self._healthy()
        self._est = AltitudeEstimate(t_s, *latest, self._active_ref(t_s, health), health)
        z, vz, _, z_std, vz_std = latest
        self._track.append((t_s, z, vz, z_std * z_std, p.item(Z, VZ), vz_std * vz_std))
        return self._est

    def _active_ref(self, t_s: float, health: dict[str, bool]) -> HeightSource:
        """The active reference; a change of it lets the new one's next sample grow P (`_fuse`)."""
        ref = self._ref.active(t_s, health)
        if ref != self._active:
            self._active, self._new_ref = ref, ref != "none"
        return ref

    def _healthy(self) -> dict[str, bool]:
        """Each sensor's health (not isolated by the gate or the FDI), kept until it changes
        (`_health_now = None` marks a change); the sensor states are brought up to date with it."""
        hs, fdi = self._health, self.fdi
        self._health_now = health = {
            "ultrasonic": hs["ultrasonic"].healthy and not fdi.isolated("ultrasonic"),
            "rtk": hs["rtk"].healthy and not fdi.isolated("rtk"),
            "baro": hs["baro"].healthy and not fdi.isolated("baro"),
            "gnss": hs["gnss"].healthy and not fdi.isolated("gnss"),
            "accel": not self._bad_accel and not self._accel_missing,
        }
        self._update_states(self._t if self._t is not None else 0.0)
        return health

    def _check_accel(self, t_s: float) -> bool:
        """Flag the accelerometer bad on a common quadratic divergence of the unbiased references.

        On a new detection the filter's z, vz and b3 are known to be off by about the fitted amounts,
        so their variances are inflated once by those squares (their errors are then inside the
        covariance again); the references behind the detection are not held faulty for it. Returns
        whether P changed.
        """
        found = self._check.detect(t_s)
        if found is None:
            return False
        sources, fit = found
        if self._accel_vetoed(sources, t_s):
            return False
        inflated = not self._bad_accel
        if not self._bad_accel:
            kf = self._kf
            p = kf.P
            # The reference's height and speed now are the IMU-only ones plus c0 and c1.
            zs, vs, _ = self._check.imu.tolist()
            p[Z, Z] += (zs + fit.c0 - kf.x.item(Z)) ** 2
            p[VZ, VZ] += (vs + fit.c1 - kf.x.item(VZ)) ** 2
            p[B3, B3] += fit.a**2
            for src in sources:
                st = self._health[src]
                st.healthy, st.fail_since = True, None
        self._bad_accel_until = t_s + self.config.bad_accel_hold_s
        self._bad_accel, self._health_now = True, None
        return inflated

    def _accel_vetoed(self, sources: list[str], t_s: float) -> bool:
        """True if another fresh source (the barometer too, which the check does not fit) agrees with the
        inertial prediction and changed significantly differently (3 sigma) from the sources behind the
        detection: then those sources drift, not the accelerometer (a spoofed RTK walking away)."""
        fdi = self.fdi
        con = fdi.consistency
        for other in con.seen:
            if other in sources or fdi.isolated(other) or t_s - con.t(other) > self._timeout or not fdi.vouches(other):
                continue
            if all(con.differ(src, other, DIFFER_SIGMA**2) for src in sources if src in con.seen):
                return True
        return False

    def _report(self, t_s: float, source: HeightSource, health: dict[str, bool]) -> AltitudeEstimate:
        x, p = self._kf.x, self._kf.P
        return AltitudeEstimate(
            t_s, x.item(Z), x.item(VZ), x.item(AZ), math.sqrt(p.item(Z, Z)), math.sqrt(p.item(VZ, VZ)), source, health
        )

    def _fused(self, src: str, t_s: float) -> None:
        """Record that `src` was fused at t_s (and when an unbiased reference last was, for b1's Q)."""
        last = self._last_fused
        last[src] = t_s
        if src in UNBIASED_SOURCES:
            self._last_unbiased = max(
                last.get("ultrasonic", -math.inf), last.get("rtk", -math.inf), last.get("gnss", -math.inf)
            )

    def _fuse(self, sample: HeightSample, t_s: float) -> tuple[float, float, float, float, float] | None:
        """Gate one height sample, update the sensor's health, and fuse it if it passes.

        Returns the estimate's z, vz, az, σz, σvz if the kernel was the last to change x and P, else None.
        """
        cfg = self.config
        kf = self._kf
        t_sample, src, z_m, sigma_m = sample
        st = self._health[src]
        unbiased = st.unbiased
        fdi = self.fdi
        verdict = fdi.states[src]
        # PX4: with bad vertical accel data a reference is not rejected but clipped to the gate.
        clip = unbiased and self._bad_accel
        # A passing sample is fused if its sensor is healthy, or becomes healthy with this pass, and the FDI
        # has not isolated it.
        isolated = verdict.code == ISOLATED
        fuse = not isolated and (
            st.healthy or (st.pass_since is not None and t_s - st.pass_since >= self._recover_after)
        )
        r = sigma_m**2
        delay = t_s - t_sample
        # The sample was taken `delay` seconds ago (RTK arrives 0.11 s late): compare it with the height
        # then, z(t − Δ) = z − vz·Δ + ½·az·Δ² (exact for constant acceleration), instead of now. Like PX4's
        # delayed fusion horizon, without storing past states; at a 2 m/s climb the RTK would otherwise
        # read 0.2 m low and fail its gate. None: a sample of now (the kernels' own rows).
        h = None
        if delay > 1e-9:
            h = self._h_delayed  # [1, −Δ, ½Δ², 1 for the barometer, 0, 0], filled in place (used within this call)
            h[0, 1] = -delay
            h[0, 2] = 0.5 * delay * delay
            h[0, 3] = 1.0 if st.baro else 0.0
        if fuse and ((self._readmit and src in self._readmit) or (self._new_ref and src == self._active)):
            self._grow_for(sample, t_s, r, h)
        if h is not None:
            p, hp, pht = kf.P, self._hp, self._pht
            np.matmul(h, p, out=hp)
            np.matmul(p, h.T, out=pht)
            y, s, passed, uy, us, *latest = fuse_delayed(kf.mem, h, hp, pht, z_m, r, self._gate2, clip, fuse)
        else:
            y, s, passed, uy, us, *latest = fuse_height(kf.mem, st.baro, z_m, r, self._gate2, clip, fuse)
        nis = y * y / s
        self._nis.append((t_s, st.index, nis))
        fdi.observe(t_s, src, z_m, sigma_m, nis)
        if fdi.readmitted:
            self._readmit |= fdi.readmitted
            fdi.readmitted.clear()
        if verdict.code == ISOLATED:
            if not isolated and unbiased and self._bad_accel:
                # The references disagreed because this one lies, not because the accelerometer does: the
                # FDI's IMU track (on the b3 of before the flag) agrees with the others. Clear the flag.
                self._bad_accel_until = t_s
            # The FDI has it: the gate's bookkeeping restarts when the FDI readmits it.
            st.healthy, st.fail_since, st.pass_since = True, None, None
            self._ref.note(sample)
            return latest
        if not passed and fuse and unbiased and self._trusted(sample, t_s):
            # The source agrees with the consensus (or, new, with another source) but not with the filter:
            # the filter is off, not the source. Grow z's variance instead of rejecting it.
            kf.P[Z, Z] += max(y * y / cfg.trust_sigma**2 - s, 0.0)
            kf.update_scalar(sample.z_m, H_HEIGHT if h is None else h, r)
            uy, us, passed = kf.y, kf.S, True
            x, p = kf.x, kf.P
            latest = [x.item(Z), x.item(VZ), x.item(AZ), math.sqrt(p.item(Z, Z)), math.sqrt(p.item(VZ, VZ))]
        if passed and fuse:
            kf.y, kf.S = uy, us
        self._ref.note(sample)
        if unbiased and verdict.reason != BLAMED:  # (not isolated here)
            # Sources the FDI blames do not vote in the accelerometer check (a lying reference must not make
            # the accelerometer look bad).
            self._check.note(sample, y, s, t_s)
        if passed:
            st.fail_since = None
            if st.pass_since is None:
                st.pass_since = t_s
            if fuse:
                if not st.healthy:
                    st.healthy, self._health_now = True, None
                self._fused(src, t_s)
            return latest
        st.pass_since = None
        if st.fail_since is None:
            st.fail_since = t_s
        failing = t_s - st.fail_since
        if st.healthy and failing >= cfg.fault_after_s:
            st.healthy, self._health_now = False, None
        others = max((t for o, t in self._last_fused.items() if o != src), default=-math.inf)
        if not isolated and failing >= cfg.reset_after_s and others < t_s - cfg.reset_after_s:
            self._reset_height_to(sample, (H_BARO if src == "baro" else H_HEIGHT) if h is None else h, r)
            st.healthy, st.fail_since, st.pass_since = True, None, t_s
            self._health_now = None
            self._fused(src, t_s)
            return None
        return latest

    def _reset_height_to(self, sample: HeightSample, h: np.ndarray, r: float) -> None:
        """PX4-style height reset: the only source left disagrees for long, so believe it.

        Unlike PX4, z does not jump: its variance grows by the innovation squared and the sample is
        fused, so the estimate moves to the source as fast as the Kalman gain (now near 1) allows.
        """
        kf = self._kf
        y = sample.z_m - (h @ kf.x).item()
        kf.P[Z, Z] += y * y
        kf.update_scalar(sample.z_m, h, r)

    def _trusted(self, sample: HeightSample, t_s: float) -> bool:
        """An unbiased source failing the gate is trusted over the filter if the FDI's inertial test vouches
        for it, or, without a basis for that test yet (a source coming into range), if it agrees with
        another fresh, non-isolated unbiased source within the gate."""
        fdi = self.fdi
        src = sample.source
        if fdi.states[src].code != HEALTHY:
            return False
        if fdi.vouches(src):
            return fdi.sample_agrees(src, t_s, sample.z_m, sample.sigma_m)
        if fdi.tested(src):
            return False
        con = fdi.consistency
        for other in con.seen:
            if other == src or other not in UNBIASED_SOURCES or fdi.isolated(other):
                continue
            if t_s - con.t(other) <= self._timeout and fdi.states[other].code == HEALTHY:
                # the other source's smoothed height now: its residual plus the IMU-only height
                r, var = con.track(other)
                d = sample.z_m - (r + con.z_imu)
                if d * d <= self._gate2 * (sample.sigma_m**2 + var):
                    return True
        return False

    def _grow_for(self, sample: HeightSample, t_s: float, r: float, h: np.ndarray | None) -> None:
        """A readmitted source, or a new reference: grow the variance its innovation is out of (z for an
        unbiased source, b1 for the barometer) instead of letting the state jump or the gate reject it.

        `h` is the measurement row `_fuse` compares the sample with (the delayed one for a late sample),
        None for a sample of now; the innovation here must be the one the update will see."""
        kf = self._kf
        src = sample.source
        readmitted = src in self._readmit
        self._readmit.discard(src)
        if src == self._active:
            self._new_ref = False
        if h is None:
            h = H_BARO if src == "baro" else H_HEIGHT
        y = sample.z_m - (h @ kf.x).item()
        s = (h @ kf.P @ h.T).item() + r
        k2 = self.config.trust_sigma**2
        # Only a sample the FDI's inertial test finds consistent may grow P (the first sample of a new
        # reference can be an outlier: the barometer under jamming spikes by metres).
        if y * y > k2 * s and self.fdi.sample_agrees(src, t_s, sample.z_m, sample.sigma_m):
            # A readmitted barometer may carry a new bias: b1 takes it if an unbiased reference makes b1
            # observable; otherwise (and for a new reference) the filter's height is what is off.
            b1_observable = t_s - self._last_unbiased <= self._timeout
            i = B1 if src == "baro" and readmitted and b1_observable else Z
            kf.P[i, i] += y * y / k2 - s
