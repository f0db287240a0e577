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
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import Field

from uavctl.config import Strict
from uavctl.jit import kernel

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


Z_999 = 3.09  # the standard normal's 99.9 % quantile (one-sided)


def chi2_quantile(dof: int, z: float) -> float:
    """χ²(dof) quantile at the standard normal quantile z, Wilson–Hilferty: k·(1 − 2/(9k) + z·sqrt(2/(9k)))³."""
    c = 2.0 / (9.0 * dof)
    return dof * max(1.0 - c + z * math.sqrt(c), 0.0) ** 3


# --- The detectors' state: one row per source, so that a sample is one kernel call ------------------------
# `InertialConsistency.rows[i]` holds source i's state in this layout (floats; counts are small integers):
_R, _VAR, _T, _D, _VAR_NOISE, _N = range(6)  # the track: smoothed residual (m), its variance (m^2), time of its
# latest sample (s), change since the snapshot less the IMU track's expected change (m), the part of the
# variance that is the source's own, not the IMU track's (m^2), residuals in the window
_STUCK = 6  # StuckDetector's [lo, hi, since, count, z_imu0]
_NIS = 11  # WindowedNis's [count, head, sum], then its ring of `nis_window` values
_ROW = 14  # the size of the fields above (the ring follows)
# Snapshot rows (`InertialConsistency.snaps`): [t, z_imu, v_imu, v_filter, var_v, var_b3], then per source
# whether it is held, its residual and its residual's variance.
_SNAP = 6


@kernel
def _stuck_update(
    st: np.ndarray, t_s: float, z_m: float, sigma_m: float, z_imu: float, stuck_s: float, n_min: float, q: float
) -> bool:
    """`StuckDetector.update` on its state st = [lo, hi, since, count, z_imu0]."""
    lo, hi = st[0], st[1]
    if z_m < lo:  # min(lo, z_m), max(hi, z_m) as Python's: a NaN lo or hi stays
        lo = z_m
    if z_m > hi:
        hi = z_m
    if not hi - lo <= q:  # moved (or the first reading: NaN)
        st[0] = st[1] = z_m
        st[2], st[3], st[4] = t_s, 1.0, z_imu
        return False
    st[0], st[1] = lo, hi
    st[3] += 1.0
    if st[3] < n_min or t_s - st[2] < stuck_s:
        return False
    return sigma_m > 3.0 * q or abs(z_imu - st[4]) > 3.0 * sigma_m + q


@kernel
def _nis_update(st: np.ndarray, ring: np.ndarray, nis: float, limit: float) -> bool:
    """`WindowedNis.update` on its state st = [count, head, sum] and its ring of the last values."""
    n = ring.shape[0]
    count, head = int(st[0]), int(st[1])
    if count == n:
        st[2] -= ring[head]  # the oldest leaves
        ring[head] = nis
        st[1] = (head + 1) % n
    else:
        ring[(head + count) % n] = nis
        count += 1
        st[0] = count
    st[2] += nis
    return count == n and st[2] > limit


@kernel
def _add(row: np.ndarray, win: np.ndarray, t_s: float, res: float, sigma_m: float, smooth_s: float) -> bool:
    """Smooth the new residual `res` of one source (row: its state, win: its 2 x capacity window of times and
    residuals, in time order, with room for one more): its residual becomes the median of those of the last
    `smooth_s`, with the variance (π/2)·σ²/n. Returns False (the median not taken) if the window holds a NaN:
    Python's sort then orders it."""
    n = int(row[_N])
    times, window = win[0], win[1]
    times[n] = t_s
    window[n] = res
    n += 1
    start = t_s - smooth_s
    drop = 0
    while times[drop] < start:
        drop += 1
    if drop:
        n -= drop
        times[:n] = times[drop : drop + n].copy()
        window[:n] = window[drop : drop + n].copy()
    row[_N] = n
    row[_T] = t_s
    row[_VAR] = 0.5 * math.pi * sigma_m * sigma_m / n
    v = window[:n].copy()
    for j in range(n):  # a stable insertion sort: the order Python's sorted gives (no NaN)
        x = v[j]
        if x != x:
            return False
        k = j - 1
        while k >= 0 and x < v[k]:
            v[k + 1] = v[k]
            k -= 1
        v[k + 1] = x
    row[_R] = v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])
    return True


@kernel
def _test(
    row: np.ndarray,
    snaps: np.ndarray,
    count: int,
    head: int,
    i: int,
    t_s: float,
    r: float,
    var: float,
    horizon_s: float,
    accel_floor2: float,
    bias_rw2: float,
    keep: bool,
) -> tuple[bool, float, float, float, float, float]:
    """The pieces of the inertial test of source i with residual r (variance var) against the snapshot ring
    (`count` snapshots from index `head`): whether a snapshot holds it, the change d, the noise variance, τ,
    σvz² and σb3² at the snapshot (`_ratio` completes the test in Python: its (τ²/2)² is Python's power, whose
    rounding compiled code does not reproduce). With `keep`, d and the noise variance are kept in the row."""
    # The newest snapshot at least horizon_s old that holds the source, else the oldest that does: while
    # the sources agree that is horizon_s back; when snapshots stop (a source suspect) it stays put.
    m, n_src = snaps.shape[0], (snaps.shape[1] - _SNAP) // 3
    found = -1
    old = t_s - horizon_s
    for k in range(count):
        j = (head + k) % m
        if snaps[j, _SNAP + i] != 0.0 and (found < 0 or snaps[j, 0] <= old):
            found = j
    if found < 0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    sn = snaps[found]
    tau = t_s - sn[0]
    # The IMU track's error since the snapshot: its speed then (known to the filter's σvz) and the
    # acceleration error (σb3) integrated twice.
    d = (r - sn[_SNAP + n_src + i]) - (sn[3] - sn[2]) * tau
    var_b3 = sn[5]
    if accel_floor2 > var_b3:  # max(σb3², floor²) as Python's
        var_b3 = accel_floor2
    var_noise = var + sn[_SNAP + 2 * n_src + i] + bias_rw2 * tau
    if keep:
        row[_D] = d
        row[_VAR_NOISE] = var_noise
    return True, d, var_noise, tau, sn[4], var_b3


@kernel
def _observe(
    row: np.ndarray,
    win: np.ndarray,
    snaps: np.ndarray,
    count: int,
    head: int,
    i: int,
    t_s: float,
    z_m: float,
    sigma_m: float,
    z_imu: float,
    nis: float,
    params: np.ndarray,
) -> tuple[bool, bool, bool, bool, float, float, float, float, float]:
    """The numeric part of `HeightFdi.observe` for a sample of source i: the stuck detector, the residual's
    median, the inertial test's pieces (`_test`) and the windowed NIS (on a finite nis). params: [stuck_s,
    stuck_min_samples, quantum, smooth_s, horizon_s, accel_floor², bias_rw² of the source, NIS limit].
    Returns (stuck, median taken, NIS window failed, `_test`'s values); without the median (a NaN residual in
    the window) the test and the NIS are left to the caller."""
    stuck = _stuck_update(row[_STUCK : _STUCK + 5], t_s, z_m, sigma_m, z_imu, params[0], params[1], params[2])
    if not _add(row, win, t_s, z_m - z_imu, sigma_m, params[3]):
        return stuck, False, False, False, 0.0, 0.0, 0.0, 0.0, 0.0
    has, d, var_noise, tau, var_v, var_b3 = False, 0.0, 0.0, 0.0, 0.0, 0.0
    if row[_N] >= _MIN_SAMPLES:
        has, d, var_noise, tau, var_v, var_b3 = _test(
            row, snaps, count, head, i, t_s, row[_R], row[_VAR], params[4], params[5], params[6], True
        )
    nis_bad = False
    if math.isfinite(nis):
        nis_bad = _nis_update(row[_NIS : _NIS + 3], row[_ROW:], nis, params[7])
    return stuck, True, nis_bad, has, d, var_noise, tau, var_v, var_b3


class StuckDetector:
    """Stuck (frozen) readings: no change beyond `quantum_m` for `stuck_s` and `min_samples` samples
    while a change was due: the sensor's noise σ is over 3 quanta, or the inertial prediction moved by
    more than 3 σ plus a quantum. (`HeightFdi` runs the same kernel on its rows.)"""

    def __init__(self, stuck_s: float, min_samples: int, quantum_m: float) -> None:
        self._stuck_s, self._min, self._q = stuck_s, float(min_samples), quantum_m
        self._st = np.array([math.nan, math.nan, 0.0, 0.0, 0.0])  # lo, hi, since, count, z_imu0

    def update(self, t_s: float, z_m: float, sigma_m: float, z_imu: float) -> bool:
        """Feed one reading (and the IMU-only height then); True while the readings are stuck."""
        return _stuck_update(self._st, t_s, z_m, sigma_m, z_imu, self._stuck_s, self._min, self._q)


class WindowedNis:
    """Sum of y²/S over the last `n` samples of one source; a sum above χ²(n)'s 99.9 % quantile fails.
    (`HeightFdi` runs the same kernel on its rows.)"""

    def __init__(self, n: int) -> None:
        self._st = np.zeros(3)  # count, head, sum
        self._ring = np.zeros(n)
        self._limit = chi2_quantile(n, Z_999)

    def update(self, nis: float) -> bool:
        """Add one normalised innovation squared; True when the full window fails."""
        return _nis_update(self._st, self._ring, nis, self._limit)


class InertialConsistency:
    """Each source's residual against the IMU-only height, tested against a consensus snapshot.

    The state is in arrays: `rows` (one per source, the layout above), `windows` (each source's times and
    residuals of the last `smooth_s`, in time order) and `snaps` (a ring of the last snapshots)."""

    def __init__(self, cfg: FdiConfig, sources: tuple[str, ...], bias_rw: dict[str, float]) -> None:
        self._cfg = cfg
        self._index = {s: i for i, s in enumerate(sources)}
        self._sources = sources
        # source -> the squared random walk (m^2/s) of a bias the residual may carry
        self._bias_rw2 = [bias_rw.get(s, 0.0) ** 2 for s in sources]
        self._smooth_s, self._horizon_s = cfg.smooth_s, cfg.horizon_s  # the config is frozen: read once
        self._accel_floor2 = cfg.accel_floor_mps2**2
        # the observe kernel's settings per source (`_observe`)
        limit = chi2_quantile(cfg.nis_window, Z_999)
        self._params = [
            np.array([cfg.stuck_s, float(cfg.stuck_min_samples), cfg.quantum_m, cfg.smooth_s, cfg.horizon_s,
                      self._accel_floor2, rw2, limit])
            for rw2 in self._bias_rw2
        ]
        # [z, v, a, b3]: the IMU-only height and speed, the bias-corrected vertical acceleration that drives them
        # and the accelerometer bias it was corrected by; the altitude EKF's step kernel advances it in place
        # (`ekf_core.ekf_step`), `propagate` does the same from Python.
        self.imu = np.zeros(4)
        self.rows = np.zeros((len(sources), _ROW + cfg.nis_window))
        self.windows = np.zeros((len(sources), 2, 32))  # grown when full
        self._views = self._source_views()
        self.snaps = np.zeros((max(2, round(cfg.horizon_s / cfg.snapshot_s) + 1), _SNAP + 3 * len(sources)))
        self.reset(0.0)

    @property
    def z_imu(self) -> float:
        """m, the IMU-only height."""
        return self.imu.item(0)

    def reset(self, z0: float) -> None:
        self.imu[:] = (z0, 0.0, 0.0, 0.0)
        rows = self.rows
        rows[:] = 0.0
        rows[:, _R], rows[:, _T] = math.nan, -math.inf
        rows[:, _STUCK : _STUCK + 2] = math.nan
        self.seen: list[str] = []  # the sources that delivered, in the order they first did
        self._n_snaps = self._head = 0
        self._last_snap = -math.inf

    def propagate(self, dt: float, accel_mps2: float) -> None:
        """Dead-reckon the IMU-only height with the bias-corrected vertical acceleration over dt:
        z += v·Δt + ½·a·Δt², v += a·Δt."""
        imu = self.imu
        z, v = imu.item(0), imu.item(1)
        imu[0] = z + (v * dt + 0.5 * accel_mps2 * dt * dt)
        imu[1] = v + accel_mps2 * dt

    def observe(
        self, source: str, t_s: float, z_m: float, sigma_m: float, nis: float
    ) -> tuple[bool, float | None, bool]:
        """One sample of `source` (nis: its y²/S against the filter, NaN: none): the stuck detector, the smoothed
        residual, the inertial test and the windowed NIS. Returns (stuck, the test's d²/var or None without a
        basis, whether the NIS window fails).

        The residual is smoothed by the median of the source's residuals over the last `smooth_s`. A median
        follows a ramp (lagging by half the window) and ignores lone outliers, where an average would be pulled
        by each. Its variance for n white samples is about (π/2)·σ²/n.
        """
        i = self._index[source]
        row, win, params = self._views[i]
        if source not in self.seen:
            self.seen.append(source)
        if row.item(_N) == win.shape[1]:
            self._grow()
            row, win, params = self._views[i]
        stuck, taken, nis_bad, has, d, var_noise, tau, var_v, var_b3 = _observe(
            row, win, self.snaps, self._n_snaps, self._head, i, t_s, z_m, sigma_m, self.imu.item(0), nis, params
        )
        if not taken:  # a NaN residual in the window: Python's sort orders it
            n = int(row.item(_N))
            v = sorted(self.windows[i, 1, :n].tolist())
            row[_R] = v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])
            if n >= _MIN_SAMPLES:
                has, d, var_noise, tau, var_v, var_b3 = self._pieces(i, t_s, row.item(_R), row.item(_VAR), True)
            if math.isfinite(nis):
                nis_bad = _nis_update(row[_NIS : _NIS + 3], row[_ROW:], nis, params.item(7))
        return stuck, _ratio(has, d, var_noise, tau, var_v, var_b3), nis_bad

    def _pieces(self, i: int, t_s: float, r: float, var: float, keep: bool) -> tuple:
        return _test(
            self.rows[i], self.snaps, self._n_snaps, self._head, i, t_s, r, var, self._horizon_s,
            self._accel_floor2, self._bias_rw2[i], keep,
        )

    def _source_views(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per source: its row, its window and the kernel's settings (made once: a view costs a call)."""
        return [(self.rows[i], self.windows[i], self._params[i]) for i in range(len(self._sources))]

    def _grow(self) -> None:
        """Double the windows' capacity."""
        w = self.windows
        self.windows = np.zeros((w.shape[0], 2, 2 * w.shape[2]))
        self.windows[:, :, : w.shape[2]] = w
        self._views = self._source_views()

    def fresh(self, t_s: float, timeout_s: float) -> list[str]:
        """The sources that delivered within `timeout_s` of t_s, in the order they first delivered."""
        rows, index = self.rows, self._index
        return [s for s in self.seen if t_s - rows.item(index[s], _T) <= timeout_s]

    def t(self, source: str) -> float:
        """s, when `source` last delivered (-inf: never)."""
        return self.rows.item(self._index[source], _T)

    def track(self, source: str) -> tuple[float, float]:
        """The source's smoothed residual (m) and its variance (m^2)."""
        i = self._index[source]
        return self.rows.item(i, _R), self.rows.item(i, _VAR)

    def sample_test(self, source: str, t_s: float, z_m: float, sigma_m: float) -> float | None:
        """The inertial test for one raw sample instead of the smoothed residual (None: no basis)."""
        i = self._index[source]
        if self.rows.item(i, _N) < _MIN_SAMPLES:  # (none: never seen)
            return None
        return _ratio(*self._pieces(i, t_s, z_m - self.imu.item(0), sigma_m * sigma_m, False))

    def differ(self, a: str, b: str, gate2: float) -> bool:
        """True if sources a and b changed differently since the snapshot: (d_a − d_b)² > gate²·(their own
        noise), in which the IMU track's error cancels."""
        ra, rb = self.rows[self._index[a]], self.rows[self._index[b]]
        return (ra.item(_D) - rb.item(_D)) ** 2 > gate2 * (ra.item(_VAR_NOISE) + rb.item(_VAR_NOISE))

    def snapshot_due(self, t_s: float) -> bool:
        return t_s - self._last_snap >= self._cfg.snapshot_s

    def snapshot(self, t_s: float, v_filter: float, var_v: float, var_b3: float, fresh: list[str]) -> None:
        """Record the consensus (every fresh source agrees); called every `snapshot_s`. The ring keeps the last
        ones (the oldest is overwritten)."""
        self._last_snap = t_s
        m, n_src = self.snaps.shape[0], len(self._sources)
        if self._n_snaps == m:
            j = self._head
            self._head = (j + 1) % m
        else:
            j = (self._head + self._n_snaps) % m
            self._n_snaps += 1
        sn = self.snaps[j]
        sn[:] = 0.0
        z, v = self.imu.item(0), self.imu.item(1)
        sn[:_SNAP] = (t_s, z, v, v_filter, max(var_v, self._cfg.vel_floor_mps**2), var_b3)
        rows = self.rows
        for s in fresh:
            i = self._index[s]
            if rows.item(i, _N) >= _MIN_SAMPLES:
                sn[_SNAP + i] = 1.0
                sn[_SNAP + n_src + i] = rows.item(i, _R)
                sn[_SNAP + 2 * n_src + i] = rows.item(i, _VAR)


def _ratio(has: bool, d: float, var_noise: float, tau: float, var_v: float, var_b3: float) -> float | None:
    """The normalised change d²/var from `_test`'s pieces (None without a snapshot):
    var = var(noise) + σvz²·τ² + σb3²·(τ²/2)²."""
    if not has:
        return None
    return d * d / (var_noise + var_v * tau * tau + var_b3 * (0.5 * tau * tau) ** 2)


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
        self.consistency = InertialConsistency(cfg, sources, {"baro": baro_bias_rw})
        self.reset(0.0)

    def reset(self, z0: float) -> None:
        self.consistency.reset(z0)
        self.states = {s: SensorState() for s in self._sources}
        self._q: dict[str, float | None] = {}
        self._departing_since: dict[str, float | None] = dict.fromkeys(self._sources)
        self._consistent_since: dict[str, float | None] = dict.fromkeys(self._sources)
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
        stuck, q, nis_bad = con.observe(source, t_s, z_m, sigma_m, nis)
        self._q[source] = q
        departing = q is not None and q > self._gate2
        if stuck:
            self._departing_since[source] = self._consistent_since[source] = None
            self._set(source, ISOLATED, "stuck")
            return
        if departing:
            self._consistent_since[source] = None
            if self._departing_since[source] is None:
                self._departing_since[source] = t_s
        else:
            self._departing_since[source] = None
            if self._consistent_since[source] is None:
                self._consistent_since[source] = t_s
        st = self.states[source]
        if st.code == ISOLATED:
            if not departing and q is not None and t_s - self._consistent_since[source] >= self._recover_after:
                self._set(source, HEALTHY, "")
                self.readmitted.add(source)
            return
        if departing:
            # The consensus this source disagrees with: sources that pass the test now and changed
            # differently from it (if they changed alike, the IMU track is what is off).
            gate2 = self._gate2
            agree = [o for o in self._fresh(t_s) if o != source and self.vouches(o) and con.differ(source, o, gate2)]
            if agree:
                if t_s - self._departing_since[source] >= self._isolate_after:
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
        """The sources that delivered within the timeout and are not isolated, in the order they first did."""
        states = self.states
        return [s for s in self.consistency.fresh(t_s, self._timeout) if states[s].code != ISOLATED]

    def after_step(self, t_s: float, v_filter: float, var_v: float, var_b3: float, accel_bad: bool) -> None:
        """Take a consensus snapshot (call when `consistency.snapshot_due`) if every fresh, non-isolated source
        is healthy (isolated sources' residuals are recorded too: their readmission is tested against it)."""
        fresh = self._fresh(t_s)
        if fresh and not accel_bad and all(self.states[s].code == HEALTHY for s in fresh):
            con = self.consistency
            con.snapshot(t_s, v_filter, var_v, var_b3, con.fresh(t_s, self._timeout))
