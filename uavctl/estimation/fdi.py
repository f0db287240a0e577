"""Fault detection and isolation (FDI) for the height sources of the altitude EKF.

The EKF's 5 σ gate compares each sample with the filter's own prediction. That fails exactly when it is
needed: once the filter follows a faulty reference (a frozen barometer, a spoofed RTK that keeps its
fix flag), the *healthy* sources disagree with the filter and the gate rejects them. The detectors here
judge each source against things the faulty reference cannot pull along:

- `StuckDetector`: the readings change by no more than the quantization for `stuck_s` while the
  sensor's own noise or the inertial prediction should have moved them (PX4's stuck-sensor check).
- `InertialConsistency`: each source's height minus an IMU-only (dead-reckoned) height, smoothed, is
  compared with its value at a snapshot taken `horizon_s` earlier while every source agreed. A healthy
  source's residual changes only by the IMU track's own error since then, whose variance the filter's
  covariance at the snapshot bounds: var = var(noise) + (σvz·τ)² + (σb3·τ²/2)² (+ the barometer's bias
  random walk q·τ). The normalised change d²/var is a windowed test on the innovation of that source
  against the inertial prediction; a source that fails it while another source passes is the one that
  disagrees with the consensus of the sources and the IMU, and is isolated; when every source fails it
  alike, the IMU is the odd one out and no source is isolated (the EKF's accelerometer check takes over).
- `WindowedNis`: the sum of the normalised innovations squared over the last N samples against the
  filter, χ²(N) for a consistent filter (Bar-Shalom et al., Estimation with Applications to Tracking,
  5.4); a failing window marks the source suspect (it does not isolate: when the filter follows a faulty
  reference, the healthy sources fail this test too).

`SensorState` is what the flight's time series, the recording and result.json show: healthy, suspect
or isolated, with the reason.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Annotated

import numpy as np
from pydantic import Field

from uavctl.config import Strict

HEALTHY, SUSPECT, ISOLATED = 0, 1, 2
_MIN_SAMPLES = 3  # a source's smoothed residual is tested once its window holds this many samples
BLAMED = "departs from inertial and the other sources"  # the suspect reason that precedes an isolation
STATE_NAMES = ("healthy", "suspect", "isolated")


class FdiConfig(Strict):
    """Thresholds and timings of the detectors (defaults tuned on seeds listed in tests/test_fdi_cases.py)."""

    stuck_s: Annotated[float, Field(gt=0.0, le=60.0)] = 0.5
    """s, readings that stay within the quantization this long are stuck; (0, 60]."""
    stuck_min_samples: Annotated[int, Field(ge=2, le=1000)] = 5
    """fewest identical readings needed for a stuck verdict (RTK at 10 Hz: 5 in 0.5 s); [2, 1000]."""
    quantum_m: Annotated[float, Field(gt=0.0, le=1.0)] = 1e-4
    """m, the readings' quantization: a change this small is no change; (0, 1]."""
    smooth_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.5
    """s, window of the residual smoothing (a running median); (0, 10]."""
    horizon_s: Annotated[float, Field(gt=0.0, le=30.0)] = 3.0
    """s, age of the consensus snapshot the residuals are compared with; (0, 30]."""
    snapshot_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.5
    """s, interval between consensus snapshots; (0, 10]."""
    gate_sigma: Annotated[float, Field(gt=0.0, le=100.0)] = 4.0
    """normalised change beyond which a source departs from the inertial prediction; (0, 100]."""
    suspect_sigma: Annotated[float, Field(gt=0.0, le=100.0)] = 3.0
    """normalised change beyond which a source is suspect (and no consensus snapshot is taken); (0, 100]."""
    isolate_after_s: Annotated[float, Field(ge=0.0, le=60.0)] = 0.3
    """s, a source departing this long (while another source agrees) is isolated; [0, 60]."""
    recover_after_s: Annotated[float, Field(gt=0.0, le=120.0)] = 4.0
    """s, an isolated source that is consistent this long is readmitted; (0, 120]."""
    nis_window: Annotated[int, Field(ge=2, le=1000)] = 20
    """samples in the windowed NIS test; [2, 1000]."""
    accel_floor_mps2: Annotated[float, Field(ge=0.0, le=10.0)] = 0.02
    """m/s^2, least accelerometer-bias uncertainty assumed in the IMU track's error (the filter's σb3 can
    be smaller than the unmodelled errors of the AHRS's vertical acceleration); [0, 10]."""
    vel_floor_mps: Annotated[float, Field(ge=0.0, le=10.0)] = 0.05
    """m/s, least vertical-speed uncertainty at a snapshot; [0, 10]."""


@dataclass(slots=True)
class SensorState:
    """One height source's verdict: code (HEALTHY, SUSPECT, ISOLATED) and why."""

    code: int = HEALTHY
    reason: str = ""


@dataclass(frozen=True, slots=True)
class FdiEvent:
    """A change of a sensor's state, for the log and result.json."""

    t_s: float
    sensor: str
    state: str
    reason: str


class StuckDetector:
    """Stuck (frozen) readings: no change beyond `quantum_m` for `stuck_s` and `min_samples` samples
    while a change was due: the sensor's noise σ is over 3 quanta, or the inertial prediction moved by
    more than 3 σ plus a quantum."""

    def __init__(self, stuck_s: float, min_samples: int, quantum_m: float) -> None:
        self._stuck_s, self._min, self._q = stuck_s, min_samples, quantum_m
        self._lo = self._hi = math.nan
        self._since = 0.0
        self._n = 0
        self._z_imu0 = 0.0

    def update(self, t_s: float, z_m: float, sigma_m: float, z_imu: float) -> bool:
        """Feed one reading (and the IMU-only height then); True while the readings are stuck."""
        lo, hi = min(self._lo, z_m), max(self._hi, z_m)
        if not hi - lo <= self._q:  # moved (or the first reading: NaN)
            self._lo = self._hi = z_m
            self._since, self._n, self._z_imu0 = t_s, 1, z_imu
            return False
        self._lo, self._hi = lo, hi
        self._n += 1
        if self._n < self._min or t_s - self._since < self._stuck_s:
            return False
        return sigma_m > 3.0 * self._q or abs(z_imu - self._z_imu0) > 3.0 * sigma_m + self._q


class WindowedNis:
    """Sum of y²/S over the last `n` samples of one source; a sum above χ²(n)'s 99.9 % quantile fails."""

    def __init__(self, n: int) -> None:
        self._q: deque[float] = deque(maxlen=n)
        self._sum = 0.0
        self._limit = chi2_quantile(n, Z_999)

    def update(self, nis: float) -> bool:
        """Add one normalised innovation squared; True when the full window fails."""
        if len(self._q) == self._q.maxlen:
            self._sum -= self._q[0]
        self._q.append(nis)
        self._sum += nis
        return len(self._q) == self._q.maxlen and self._sum > self._limit


Z_999 = 3.09  # the standard normal's 99.9 % quantile (one-sided)


def chi2_quantile(dof: int, z: float) -> float:
    """χ²(dof) quantile at the standard normal quantile z, Wilson–Hilferty: k·(1 − 2/(9k) + z·sqrt(2/(9k)))³."""
    c = 2.0 / (9.0 * dof)
    return dof * max(1.0 - c + z * math.sqrt(c), 0.0) ** 3


@dataclass(slots=True)
class _Track:
    """One source's smoothed residual (height − IMU-only height) and its noise variance."""

    r: float = math.nan
    var: float = 0.0
    t: float = -math.inf
    times: deque[float] = field(default_factory=deque)  # s, of the residuals in `window`
    window: deque[float] = field(default_factory=deque)  # m, the residuals over the last smooth_s
    d: float = 0.0  # m, latest change since the snapshot, less the IMU track's expected change
    var_noise: float = 0.0  # m^2, the part of its variance that is the source's own (not the IMU track's)
    departing_since: float | None = None
    consistent_since: float | None = None


@dataclass(frozen=True, slots=True)
class _Snapshot:
    t: float
    z_imu: float
    v_imu: float
    v_filter: float
    var_v: float
    var_b3: float
    r: dict[str, tuple[float, float]] = field(default_factory=dict)  # source -> (residual, its variance)


class InertialConsistency:
    """Each source's residual against the IMU-only height, tested against a consensus snapshot."""

    def __init__(self, cfg: FdiConfig, bias_rw: dict[str, float]) -> None:
        self._cfg = cfg
        # source -> the squared random walk (m^2/s) of a bias the residual may carry
        self._bias_rw2 = {source: rw**2 for source, rw in bias_rw.items()}
        self._smooth_s, self._horizon_s = cfg.smooth_s, cfg.horizon_s  # the config is frozen: read once
        self._accel_floor2 = cfg.accel_floor_mps2**2
        # [z, v, a, b3]: the IMU-only height and speed, the bias-corrected vertical acceleration that drives them
        # and the accelerometer bias it was corrected by; the altitude EKF's step kernel advances it in place
        # (`ekf_core.ekf_step`), `propagate` does the same from Python.
        self.imu = np.zeros(4)
        self.tracks: dict[str, _Track] = {}
        self._snaps: deque[_Snapshot] = deque(maxlen=max(2, round(cfg.horizon_s / cfg.snapshot_s) + 1))
        self._last_snap = -math.inf

    @property
    def z_imu(self) -> float:
        """m, the IMU-only height."""
        return self.imu.item(0)

    @property
    def v_imu(self) -> float:
        """m/s, the IMU-only vertical speed."""
        return self.imu.item(1)

    def reset(self, z0: float) -> None:
        self.imu[:] = (z0, 0.0, 0.0, 0.0)
        self.tracks.clear()
        self._snaps.clear()
        self._last_snap = -math.inf

    def propagate(self, dt: float, accel_mps2: float) -> None:
        """Dead-reckon the IMU-only height with the bias-corrected vertical acceleration over dt:
        z += v·Δt + ½·a·Δt², v += a·Δt."""
        imu = self.imu
        z, v = imu.item(0), imu.item(1)
        imu[0] = z + (v * dt + 0.5 * accel_mps2 * dt * dt)
        imu[1] = v + accel_mps2 * dt

    def add(self, source: str, t_s: float, z_m: float, sigma_m: float) -> _Track:
        """Smooth the new residual of `source`: the median of its residuals over the last `smooth_s`.

        A median follows a ramp (lagging by half the window) and ignores lone outliers, where an average
        would be pulled by each. Its variance for n white samples is about (π/2)·σ²/n.
        """
        tr = self.tracks.get(source)
        if tr is None:
            tr = self.tracks[source] = _Track()
        times, window = tr.times, tr.window
        times.append(t_s)
        window.append(z_m - self.imu.item(0))
        start = t_s - self._smooth_s
        while times[0] < start:
            times.popleft()
            window.popleft()
        v = sorted(window)
        n = len(v)
        tr.r = v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])  # the median
        tr.var = 0.5 * math.pi * sigma_m * sigma_m / n
        tr.t = t_s
        return tr

    def test(self, source: str, t_s: float) -> float | None:
        """The normalised change d²/var of the source's residual since the oldest snapshot (None: no basis)."""
        tr = self.tracks.get(source)
        if tr is None or len(tr.window) < _MIN_SAMPLES:
            return None
        return self._test(tr, source, t_s)

    def _test(self, tr: _Track, source: str, t_s: float) -> float | None:
        """`test` of the track `tr` of `source` (which holds enough samples); sets its d and var_noise."""
        # The newest snapshot at least horizon_s old that holds the source, else the oldest that does: while
        # the sources agree that is horizon_s back; when snapshots stop (a source suspect) it stays put.
        snap = None
        old = t_s - self._horizon_s
        for sn in self._snaps:
            if source in sn.r and (snap is None or sn.t <= old):
                snap = sn
        if snap is None:
            return None
        base_r, base_var = snap.r[source]
        tau = t_s - snap.t
        # The IMU track's error since the snapshot: its speed then (known to the filter's σvz) and the
        # acceleration error (σb3) integrated twice.
        d = (tr.r - base_r) - (snap.v_filter - snap.v_imu) * tau
        var_b3 = max(snap.var_b3, self._accel_floor2)
        tr.d = d
        tr.var_noise = var_noise = tr.var + base_var + self._bias_rw2.get(source, 0.0) * tau
        var = var_noise + snap.var_v * tau * tau + var_b3 * (0.5 * tau * tau) ** 2
        return d * d / var

    def sample_test(self, source: str, t_s: float, z_m: float, sigma_m: float) -> float | None:
        """`test` for one raw sample instead of the smoothed residual (None: no basis)."""
        tr = self.tracks.get(source)
        if tr is None:
            return None
        saved = tr.r, tr.var, tr.d, tr.var_noise
        tr.r, tr.var = z_m - self.imu.item(0), sigma_m * sigma_m
        q = self._test(tr, source, t_s) if len(tr.window) >= _MIN_SAMPLES else None
        tr.r, tr.var, tr.d, tr.var_noise = saved
        return q

    def differ(self, a: str, b: str, gate2: float) -> bool:
        """True if sources a and b changed differently since the snapshot: (d_a − d_b)² > gate²·(their own
        noise), in which the IMU track's error cancels."""
        ta, tb = self.tracks[a], self.tracks[b]
        return (ta.d - tb.d) ** 2 > gate2 * (ta.var_noise + tb.var_noise)

    def snapshot_due(self, t_s: float) -> bool:
        return t_s - self._last_snap >= self._cfg.snapshot_s

    def snapshot(self, t_s: float, v_filter: float, var_v: float, var_b3: float, fresh: list[str]) -> None:
        """Record the consensus (every fresh source agrees); called every `snapshot_s`."""
        self._last_snap = t_s
        cfg = self._cfg
        self._snaps.append(
            _Snapshot(
                t_s, self.z_imu, self.v_imu, v_filter, max(var_v, cfg.vel_floor_mps**2), var_b3,
                {s: (tr.r, tr.var) for s in fresh if len((tr := self.tracks[s]).window) >= _MIN_SAMPLES},
            )
        )


class HeightFdi:
    """The detectors for every height source, and each source's state (healthy, suspect, isolated)."""

    def __init__(self, cfg: FdiConfig, sources: tuple[str, ...], timeout_s: float, baro_bias_rw: float) -> None:
        self.cfg = cfg
        self._sources = sources
        self._timeout = timeout_s
        self._baro_rw = baro_bias_rw
        # the config is frozen: its squares and timings read once
        self._gate2, self._suspect2 = cfg.gate_sigma**2, cfg.suspect_sigma**2
        self._recover_after, self._isolate_after = cfg.recover_after_s, cfg.isolate_after_s
        self.consistency = InertialConsistency(cfg, {"baro": baro_bias_rw})
        self.reset(0.0)

    def reset(self, z0: float) -> None:
        cfg = self.cfg
        self.consistency.reset(z0)
        self.states = {s: SensorState() for s in self._sources}
        self._stuck = {s: StuckDetector(cfg.stuck_s, cfg.stuck_min_samples, cfg.quantum_m) for s in self._sources}
        self._nis = {s: WindowedNis(cfg.nis_window) for s in self._sources}
        self._q: dict[str, float | None] = {}
        self.readmitted: set[str] = set()  # sources readmitted since the EKF last looked
        self.changed = True

    def isolated(self, source: str) -> bool:
        return self.states[source].code == ISOLATED

    def tested(self, source: str) -> bool:
        """True if the inertial test has a basis (a snapshot holding this source) for it."""
        return self._q.get(source) is not None

    def blamed(self, source: str) -> bool:
        """True if isolated, or suspect of departing alone from the consensus."""
        st = self.states[source]
        return st.code == ISOLATED or st.reason == BLAMED

    def sample_agrees(self, source: str, t_s: float, z_m: float, sigma_m: float) -> bool:
        """True if this raw sample passes the inertial test (the source vouched for, and not an outlier)."""
        q = self.consistency.sample_test(source, t_s, z_m, sigma_m)
        return q is not None and q <= self._gate2

    def vouches(self, source: str) -> bool:
        """True if the source passes the inertial test now (it agrees with the consensus)."""
        q = self._q.get(source)
        return q is not None and q <= self._gate2

    def _set(self, source: str, code: int, reason: str) -> None:
        st = self.states[source]
        if st.code != code or st.reason != reason:
            st.code, st.reason = code, reason
            self.changed = True

    def observe(self, t_s: float, source: str, z_m: float, sigma_m: float, nis: float) -> None:
        """Run the detectors on one sample of `source` (nis: its y²/S against the filter)."""
        con = self.consistency
        stuck = self._stuck[source].update(t_s, z_m, sigma_m, con.imu.item(0))
        tr = con.add(source, t_s, z_m, sigma_m)
        q = self._q[source] = con._test(tr, source, t_s) if len(tr.window) >= _MIN_SAMPLES else None
        nis_bad = self._nis[source].update(nis) if math.isfinite(nis) else False
        departing = q is not None and q > self._gate2
        if stuck:
            tr.departing_since, tr.consistent_since = None, None
            self._set(source, ISOLATED, "stuck")
            return
        if departing:
            tr.consistent_since = None
            if tr.departing_since is None:
                tr.departing_since = t_s
        else:
            tr.departing_since = None
            if tr.consistent_since is None:
                tr.consistent_since = t_s
        st = self.states[source]
        if st.code == ISOLATED:
            if not departing and q is not None and t_s - tr.consistent_since >= self._recover_after:
                self._set(source, HEALTHY, "")
                self.readmitted.add(source)
            return
        if departing:
            # The consensus this source disagrees with: sources that pass the test now and changed
            # differently from it (if they changed alike, the IMU track is what is off).
            gate2 = self._gate2
            agree = [o for o in self._fresh(t_s) if o != source and self.vouches(o) and con.differ(source, o, gate2)]
            if agree:
                if t_s - tr.departing_since >= self._isolate_after:
                    self._set(source, ISOLATED, f"departs from inertial and {'+'.join(agree)}")
                else:
                    self._set(source, SUSPECT, BLAMED)
                return
            self._set(source, SUSPECT, "departs from inertial with the other sources")
            return
        if q is not None and q > self._suspect2:
            self._set(source, SUSPECT, "drifting from inertial")
        elif nis_bad:
            self._set(source, SUSPECT, "windowed NIS")
        elif st.code != HEALTHY or st.reason:
            self._set(source, HEALTHY, "")

    def _fresh(self, t_s: float) -> list[str]:
        tracks = self.consistency.tracks
        return [s for s, tr in tracks.items() if t_s - tr.t <= self._timeout and not self.isolated(s)]

    def after_step(self, t_s: float, v_filter: float, var_v: float, var_b3: float, accel_bad: bool) -> None:
        """Take a consensus snapshot (call when `consistency.snapshot_due`) if every fresh, non-isolated source
        is healthy (isolated sources' residuals are recorded too: their readmission is tested against it)."""
        fresh = self._fresh(t_s)
        if fresh and not accel_bad and all(self.states[s].code == HEALTHY for s in fresh):
            tracks = self.consistency.tracks
            every = [s for s, tr in tracks.items() if t_s - tr.t <= self._timeout]
            self.consistency.snapshot(t_s, v_filter, var_v, var_b3, every)
