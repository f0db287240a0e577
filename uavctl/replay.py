"""Replay a real PX4 ULog through our altitude EKF and complementary filter, beside PX4 EKF2.

The log's accelerometer (FRD specific force) is rotated to the world with the log's own attitude
(`vehicle_attitude`, NED) when it has one, else with our AHRS run on the log's gyro (FRD turned
into FLU); its barometer comes from `sensor_combined.baro_alt_meter` (older PX4) or
`vehicle_air_data.baro_alt_meter` / `sensor_baro` (newer). The estimators run at the 100 Hz estimator
rate. On a bench log the vehicle is still, so the spread (std, peak-to-peak) of the height and vertical
speed is the estimate's error; PX4 EKF2's `vehicle_local_position` from the same sensors is the reference.

Sensor noise: a fair comparison of two filters gives both the same sensor noise assumptions. The ULog
carries the parameters PX4 EKF2 ran with, so our EKF ("ekf") is given PX4's barometer, accelerometer and
accelerometer-bias noise (EKF2_BARO_NOISE, EKF2_ACC_NOISE, EKF2_ACC_B_NOISE, converted to our filter's
terms by `px4_noise`); everything else (the jerk model, gates, the 1 s at-rest alignment) is the EKF's
own default. The EKF as simulated flights run it ("ekf_defaults": EkfConfig defaults, barometer
sigma BARO_SIGMA_M) runs beside it. A log without those parameters is replayed with the defaults only.

The spread is compared only where PX4's own estimate has settled (its 2 s running mean stays within
SETTLED_M of its final value to the end of the log): before that PX4 is still converging, and a spread
taken over it measures PX4's transient, not its noise. The replay says so when PX4 never settles, names
the sensor whose topic holds no valid sample, and warns when a topic ends well before the log does.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from uavctl.atomic import atomic_path, write_text
from uavctl.estimation import Ahrs, AhrsConfig, ComplementaryConfig, EkfConfig, make_altitude_estimator
from uavctl.estimation.altitude_ekf import B3, AltitudeEkf
from uavctl.estimation.heights import BARO_SIGMA_M, from_baro
from uavctl.messages import BaroSample, ImuSample
from uavctl.sensors import isa_altitude_m

ESTIMATOR_RATE_HZ = 100
SKIP_S = 1.0  # s, the start left out of the statistics (filters settling)
SETTLED_M = 0.1  # m, PX4's height is settled once its 2 s running mean stays this close to its final value
SETTLE_WINDOW_S = 2.0  # s, the running mean's window
MIN_COMPARE_S = 5.0  # s, the shortest settled stretch worth comparing
EARLY_END_S = 1.0  # s, a topic that ends this long before the accelerometer's does ends early
PX4_PREDICT_S = 0.012  # s, PX4 EKF2's prediction period if the log has no EKF2_PREDICT_US (PX4 <= 1.11:
# ecl's FILTER_UPDATE_PERIOD_MS = 12, three 4 ms IMU samples per prediction on this log's board)
PX4_NOISE_PARAMS = ("EKF2_BARO_NOISE", "EKF2_ACC_NOISE", "EKF2_ACC_B_NOISE")
GRAVITY = 9.81  # m/s^2, as the simulation; the filters' accelerometer bias absorbs the local value
_ACC = [f"accelerometer_m_s2[{i}]" for i in range(3)]
_GYRO = [f"gyro_rad[{i}]" for i in range(3)]
_TOPICS = ["sensor_combined", "vehicle_air_data", "sensor_baro", "vehicle_attitude", "vehicle_local_position"]
# Bounds no working sensor reaches: a value beyond them is a damaged log, not a measurement. PX4's IMUs
# saturate at 16-32 g and 2000-4000 deg/s, its barometers read 300-1100 hPa (about -700 to 9,000 m).
MAX_ACCEL_MPS2 = 2000.0
MAX_GYRO_RADPS = 100.0
BARO_RANGE_M = (-1000.0, 15000.0)
MAX_PX4_HEIGHT_M = 1e5  # m, PX4 EKF2's local height
MAX_PX4_VZ_MPS = 1000.0
QUAT_NORM_TOL = 0.01  # |‖q‖ - 1| of the log's attitude quaternion (PX4 logs it normalised)
MAX_IMU_GAP_S = 10.0  # s, the longest hole in the 250 Hz accelerometer stream a replay coasts over


class ReplayError(ValueError):
    """The log cannot be replayed (unreadable, or the needed topics are missing)."""


@dataclass(frozen=True)
class ReplayNoise:
    """The sensor noise our EKF is given in the replay, and where it came from."""

    source: str  # "px4 parameters" (the log's EKF2_* noise) or "defaults" (the simulated flights')
    baro_sigma_m: float  # m, 1-sigma of a barometer sample
    ekf: EkfConfig
    px4_params: dict[str, float] = field(default_factory=dict)  # the EKF2_* values it was converted from


DEFAULT_NOISE = ReplayNoise("defaults", BARO_SIGMA_M, EkfConfig())


def px4_noise(params: Mapping[str, float]) -> ReplayNoise | None:
    """PX4 EKF2's sensor noise from a log's parameters, in our EKF's terms; None if the log lacks one of them.

    PX4 EKF2 predicts with the accelerometer as its input every dt = EKF2_PREDICT_US (PX4_PREDICT_S
    before that parameter existed) and, per prediction (ecl covariance.cpp):
    - adds (dt·EKF2_ACC_NOISE)² to the velocity variance: white acceleration noise of spectral density
      N = EKF2_ACC_NOISE²·dt. Our EKF fuses the mean acceleration over one 1/ESTIMATOR_RATE_HZ step as a
      measurement; the mean of that white noise over the step has σ² = N·ESTIMATOR_RATE_HZ, so
      accel_noise_mps2 = EKF2_ACC_NOISE·sqrt(dt·ESTIMATOR_RATE_HZ);
    - adds (dt²·EKF2_ACC_B_NOISE)² to its delta-velocity bias variance, i.e. (dt·EKF2_ACC_B_NOISE)² to the
      acceleration bias variance: a random walk of density EKF2_ACC_B_NOISE·sqrt(dt), our accel_bias_rw;
    and fuses each barometer height with R = EKF2_BARO_NOISE², our barometer sigma.
    """
    if any(k not in params for k in PX4_NOISE_PARAMS):
        return None
    dt = params["EKF2_PREDICT_US"] * 1e-6 if "EKF2_PREDICT_US" in params else PX4_PREDICT_S
    used = {k: float(params[k]) for k in (*PX4_NOISE_PARAMS, "EKF2_PREDICT_US") if k in params}
    ekf = EkfConfig(
        accel_noise_mps2=used["EKF2_ACC_NOISE"] * math.sqrt(dt * ESTIMATOR_RATE_HZ),
        accel_bias_rw=used["EKF2_ACC_B_NOISE"] * math.sqrt(dt),
    )
    return ReplayNoise("px4 parameters", used["EKF2_BARO_NOISE"], ekf, used)


@dataclass(frozen=True)
class SeriesStats:
    """Spread of a series after the first second: std and peak-to-peak (None where not available)."""

    height_std_m: float
    height_p2p_m: float
    vz_std_mps: float | None = None
    vz_p2p_mps: float | None = None


@dataclass(frozen=True)
class ReplayResult:
    """What a replay measured, and where it wrote its files."""

    log_path: str
    baro_topic: str  # where the barometer came from
    attitude_source: str  # "vehicle_attitude" (the log's) or "ahrs" (ours, on the log's gyro)
    duration_s: float
    log_start_s: float  # s, the flight controller's clock (since boot) at the log's first accelerometer sample
    stats: dict[str, SeriesStats]  # raw_baro, ekf, ekf_defaults (if PX4 noise in log), complementary, px4_ekf2
    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(repr=False)  # name -> (t_s, values)
    compare_from_s: float = SKIP_S  # s after the log's start from which the spreads are taken
    noise: ReplayNoise = DEFAULT_NOISE  # the sensor noise "ekf" was given
    px4_settled: bool | None = None  # None: the log has no PX4 estimate
    warnings: tuple[str, ...] = ()
    json_path: Path | None = None
    rrd_path: Path | None = None
    png_path: Path | None = None


@dataclass(frozen=True)
class _LogData:
    imu_t: np.ndarray  # s
    acc_frd: np.ndarray  # m/s^2, (N, 3)
    gyro_frd: np.ndarray | None  # rad/s, (N, 3)
    baro_t: np.ndarray  # s
    baro_m: np.ndarray  # m, altitude
    baro_topic: str
    att_t: np.ndarray | None  # s
    att_q: np.ndarray | None  # (M, 4) w, x, y, z, FRD -> NED
    px4_t: np.ndarray | None
    px4_height: np.ndarray | None  # m, up
    px4_vz: np.ndarray | None  # m/s, up
    params: dict[str, float]  # the log's initial parameters


def combined_baro(sc: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    """sensor_combined's barometer samples, each once: (time s since boot, altitude m); None if not logged.

    Older PX4 repeats the latest barometer altitude in every sensor_combined row, with its age in
    baro_timestamp_relative (RELATIVE_TIMESTAMP_INVALID, 0x7FFFFFFF, where there is none): a sample is new
    where timestamp + baro_timestamp_relative is.
    """
    if "baro_alt_meter" not in sc or "baro_timestamp_relative" not in sc:
        return None
    rel = sc["baro_timestamp_relative"].astype(np.int64)
    ok = (rel != 0x7FFFFFFF) & np.isfinite(sc["baro_alt_meter"])
    bt_us, first = np.unique(sc["timestamp"].astype(np.int64)[ok] + rel[ok], return_index=True)
    return bt_us * 1e-6, sc["baro_alt_meter"][ok][first].astype(float)


def _read(log_path: Path) -> _LogData:
    """The arrays the replay needs, or a ReplayError naming what is missing."""
    from pyulog import ULog  # imported here: `uavctl` commands that do not replay need not load it

    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints its warnings; we raise our own
            ulog = ULog(str(log_path), _TOPICS)
    except Exception as exc:  # pyulog raises bare Exceptions on bad files
        raise ReplayError(f"{log_path}: cannot read the ULog ({exc})") from exc
    if ulog.file_corruption:  # a cut-short log (power lost mid-write) is not flagged, only damaged data
        raise ReplayError(f"{log_path}: the file is damaged: pyulog found corrupt data in it (a message of "
                          "unknown type or size, skipped while reading), so its samples cannot be trusted")
    topics = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}

    sc = topics.get("sensor_combined")
    if sc is None or any(k not in sc for k in _ACC):
        raise ReplayError(f"{log_path}: no accelerometer: topic sensor_combined (accelerometer_m_s2) missing")
    imu_t = sc["timestamp"] * 1e-6
    acc = np.column_stack([sc[k] for k in _ACC]).astype(float)
    gyro = np.column_stack([sc[k] for k in _GYRO]).astype(float) if all(k in sc for k in _GYRO) else None

    combined = combined_baro(sc)
    if combined is not None and len(combined[0]):
        (baro_t, baro_m), baro_topic = combined, "sensor_combined.baro_alt_meter"
    elif "vehicle_air_data" in topics and "baro_alt_meter" in topics["vehicle_air_data"]:
        ad = topics["vehicle_air_data"]
        baro_t = ad.get("timestamp_sample", ad["timestamp"]) * 1e-6
        baro_m, baro_topic = ad["baro_alt_meter"], "vehicle_air_data.baro_alt_meter"
    elif "sensor_baro" in topics:
        sb = topics["sensor_baro"]
        baro_t = sb.get("timestamp_sample", sb["timestamp"]) * 1e-6
        if "altitude" in sb:  # PX4 <= 1.11 logged the altitude itself
            baro_m, baro_topic = sb["altitude"], "sensor_baro.altitude"
        else:
            p = sb["pressure"].astype(float)
            p = p * 100.0 if np.median(p) < 2000.0 else p  # older logs: millibar, newer: pascal
            baro_m, baro_topic = np.array([isa_altitude_m(x) for x in p.tolist()]), "sensor_baro.pressure"
    elif combined is not None:
        n = len(sc["timestamp"])
        raise ReplayError(f"{log_path}: barometer: {n:,} samples in sensor_combined.baro_alt_meter, all invalid")
    else:
        raise ReplayError(
            f"{log_path}: no barometer: none of the topics sensor_combined.baro_alt_meter, "
            "vehicle_air_data.baro_alt_meter, sensor_baro is in the log"
        )
    finite = np.isfinite(np.asarray(baro_m, float))
    if not finite.any():
        raise ReplayError(f"{log_path}: barometer: {len(finite):,} samples in {baro_topic}, all invalid")
    baro_t, baro_m = np.asarray(baro_t, float)[finite], np.asarray(baro_m, float)[finite]
    if not np.isfinite(acc).all(axis=1).any():
        raise ReplayError(f"{log_path}: accelerometer: {len(acc):,} samples in sensor_combined, all invalid")

    att = topics.get("vehicle_attitude")
    if att is not None:
        att_t = att["timestamp"] * 1e-6
        att_q = np.column_stack([att[f"q[{i}]"] for i in range(4)]).astype(float)
    elif gyro is None:
        raise ReplayError(
            f"{log_path}: no attitude: topic vehicle_attitude missing and sensor_combined has no gyro_rad"
        )
    else:
        att_t = att_q = None

    lp = topics.get("vehicle_local_position")
    px4 = (None, None, None)
    if lp is not None and "z" in lp and "vz" in lp:
        px4 = (lp["timestamp"] * 1e-6, -lp["z"].astype(float), -lp["vz"].astype(float))
    d = _LogData(imu_t, acc, gyro, np.asarray(baro_t, float), np.asarray(baro_m, float), baro_topic,
                 att_t, att_q, *px4, dict(ulog.initial_parameters))  # fmt: skip
    problems = _impossible_values(d)
    if problems:
        raise ReplayError(f"{log_path}: the log is damaged (values no sensor gives): " + "; ".join(problems))
    return d


def _impossible_values(d: _LogData) -> list[str]:
    """What in the log no working sensor or estimator gives: each topic/field, how many samples, an example."""

    def outside(name: str, values: np.ndarray | None, low: float, high: float, unit: str) -> str | None:
        if values is None:
            return None
        v = np.asarray(values, float).reshape(len(values), -1)
        bad = ~((v >= low) & (v <= high))  # NaN and infinity are outside too
        rows = bad.any(axis=1)
        if not rows.any():
            return None
        worst = v[bad][np.argmax(np.nan_to_num(np.abs(v[bad]), nan=np.inf))]
        return (f"{name}: {int(rows.sum()):,} of {len(v):,} samples outside [{low:g}, {high:g}] {unit} "
                f"(e.g. {worst:.3g})")

    checks = [
        outside("sensor_combined.accelerometer_m_s2", d.acc_frd, -MAX_ACCEL_MPS2, MAX_ACCEL_MPS2, "m/s^2"),
        outside("sensor_combined.gyro_rad", d.gyro_frd, -MAX_GYRO_RADPS, MAX_GYRO_RADPS, "rad/s"),
        outside(d.baro_topic, d.baro_m, *BARO_RANGE_M, "m"),
        outside("vehicle_local_position.z", d.px4_height, -MAX_PX4_HEIGHT_M, MAX_PX4_HEIGHT_M, "m"),
        outside("vehicle_local_position.vz", d.px4_vz, -MAX_PX4_VZ_MPS, MAX_PX4_VZ_MPS, "m/s"),
    ]
    if d.att_q is not None:
        checks.append(outside("vehicle_attitude.q (its norm)", np.linalg.norm(d.att_q, axis=1),
                              1.0 - QUAT_NORM_TOL, 1.0 + QUAT_NORM_TOL, ""))
    for name, t in (("sensor_combined", d.imu_t), (d.baro_topic, d.baro_t), ("vehicle_attitude", d.att_t),
                    ("vehicle_local_position", d.px4_t)):
        back = 0 if t is None else int(np.count_nonzero(np.diff(t) < 0))
        if back:
            checks.append(f"{name}.timestamp: goes back in time at {back:,} of {len(t):,} samples")
    gap = float(np.max(np.diff(d.imu_t), initial=0.0))
    if gap > MAX_IMU_GAP_S:
        checks.append(f"sensor_combined.timestamp: a hole of {gap:.3g} s between two samples "
                      f"(more than {MAX_IMU_GAP_S:g} s)")
    return [c for c in checks if c]


def _accel_up_from_log_attitude(d: _LogData) -> np.ndarray:
    """(R·f)_up − g with the log's FRD -> NED quaternion held from its latest sample."""
    assert d.att_t is not None and d.att_q is not None
    i = np.clip(np.searchsorted(d.att_t, d.imu_t, side="right") - 1, 0, len(d.att_t) - 1)
    w, x, y, z = d.att_q[i].T
    f = d.acc_frd
    # Third row of R(q) gives the NED down component; up = -down.
    r20, r21, r22 = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
    down = r20 * f[:, 0] + r21 * f[:, 1] + r22 * f[:, 2]
    return -down - GRAVITY


def _accel_up_from_ahrs(d: _LogData) -> np.ndarray:
    """(R·f)_z − g with our AHRS on the log's gyro and accelerometer, FRD turned into FLU (y, z negated)."""
    assert d.gyro_frd is not None
    flip = np.array([1.0, -1.0, -1.0])
    # No magnetometer is fused (yaw does not matter here). The AHRS aligns on the first 0.1 s, so that
    # the EKF's 1 s at-rest alignment sees an aligned tilt for most of its window.
    rate_hz = (len(d.imu_t) - 1) / (d.imu_t[-1] - d.imu_t[0])
    ahrs = Ahrs(magnetic_field_w=(1.0, 0.0, 0.0), config=AhrsConfig(align_samples=max(1, round(0.1 * rate_hz))))
    out = np.empty(len(d.imu_t))
    for k, (t, f, g) in enumerate(zip(d.imu_t, d.acc_frd * flip, d.gyro_frd * flip, strict=True)):
        out[k] = ahrs.update(ImuSample(float(t), f, g)).accel_up_mps2
    return out


def _stats(t: np.ndarray, h: np.ndarray, vz: np.ndarray | None, t_from: float) -> SeriesStats:
    m = t >= t_from
    if vz is None:
        return SeriesStats(float(np.std(h[m])), float(np.ptp(h[m])))
    return SeriesStats(float(np.std(h[m])), float(np.ptp(h[m])), float(np.std(vz[m])), float(np.ptp(vz[m])))


def run_replay(log_path: Path | str, out_dir: Path | None = None) -> ReplayResult:
    """Replay `log_path`; with `out_dir`, write replay.json, replay.rrd and replay.png there."""
    log_path = Path(log_path)
    if not log_path.is_file():
        raise ReplayError(f"{log_path}: no such file")
    d = _read(log_path)
    if d.att_t is not None:
        accel_up, attitude_source = _accel_up_from_log_attitude(d), "vehicle_attitude"
    else:
        accel_up, attitude_source = _accel_up_from_ahrs(d), "ahrs"
    if len(d.baro_t) == 0 or len(d.imu_t) == 0:
        raise ReplayError(f"{log_path}: the accelerometer or barometer topic has no samples")
    warnings = _early_ends(d)

    t0 = float(d.imu_t[0])
    n_steps = int((d.imu_t[-1] - t0) * ESTIMATOR_RATE_HZ)
    step_t = t0 + np.arange(1, n_steps + 1) / ESTIMATOR_RATE_HZ
    # Samples in (t_{k-1}, t_k] belong to step k.
    acc_idx = np.searchsorted(d.imu_t, step_t, side="right")
    baro_idx = np.searchsorted(d.baro_t, step_t, side="right")
    acc_cum = np.concatenate(([0.0], np.cumsum(accel_up)))
    baro_t, baro_m = d.baro_t.tolist(), d.baro_m.tolist()

    # fed the same way as in flight (uavctl/stages/navigation.py); name -> (estimator, barometer sigma)
    noise = px4_noise(d.params) or DEFAULT_NOISE
    filters = {"ekf": (make_altitude_estimator("ekf", noise.ekf), noise.baro_sigma_m)}
    if noise is not DEFAULT_NOISE:
        filters["ekf_defaults"] = (make_altitude_estimator("ekf"), BARO_SIGMA_M)
    filters["complementary"] = (make_altitude_estimator("complementary"), BARO_SIGMA_M)
    z0 = float(d.baro_m[0])
    for est, _ in filters.values():
        est.reset(z0)
    out = {name: np.empty((n_steps, 4)) for name in filters}  # z, vz, z_std, vz_std per step
    ekf = filters["ekf"][0]
    sigmas = {sigma for _, sigma in filters.values()}  # each step's barometer heights, built once per sigma
    b3_std = np.full(n_steps, np.nan)  # m/s^2, 1-sigma of our EKF's accelerometer bias (state b3)
    a_lo = int(np.searchsorted(d.imu_t, t0, side="right"))
    b_lo = int(np.searchsorted(d.baro_t, t0, side="right"))
    for k in range(n_steps):
        a_hi, b_hi = int(acc_idx[k]), int(baro_idx[k])
        acc = (acc_cum[a_hi] - acc_cum[a_lo]) / (a_hi - a_lo) if a_hi > a_lo else None
        t = float(step_t[k])
        heights = {sigma: [from_baro(BaroSample(baro_t[j], baro_m[j]), sigma) for j in range(b_lo, b_hi)]
                   for sigma in sigmas}
        for name, (est, sigma) in filters.items():
            e = est.step(t, acc, heights[sigma])
            out[name][k] = (e.z_m, e.vz_mps, e.z_std_m, e.vz_std_mps)
        if isinstance(ekf, AltitudeEkf):  # (a plug-in registered as "ekf" may not have its covariance)
            b3_std[k] = math.sqrt(ekf.covariance[B3, B3])
        a_lo, b_lo = a_hi, b_hi

    t_from = t0 + SKIP_S
    settled = None
    if d.px4_t is not None and d.px4_height is not None:
        t_settle = px4_settled_from(d.px4_t, d.px4_height)
        settled = bool(t_settle is not None and d.px4_t[-1] - max(t_settle, t_from) >= MIN_COMPARE_S)
        # (px4_settled_from already wants MIN_COMPARE_S settled; the skipped first second may shorten it)
        if settled:
            t_from = max(t_from, t_settle)
        else:
            warnings.append(
                f"PX4 EKF2's height has not settled (its {SETTLE_WINDOW_S:g} s mean moves by more than "
                f"{SETTLED_M:g} m until less than {MIN_COMPARE_S:g} s before the end): the spreads below include "
                "its convergence and are not a comparison"
            )
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {"raw_baro/height": (d.baro_t, d.baro_m)}
    stats = {"raw_baro": _stats(d.baro_t, d.baro_m, None, t_from)}
    for name, o in out.items():
        series[f"{name}/height"], series[f"{name}/vz"] = (step_t, o[:, 0]), (step_t, o[:, 1])
        stats[name] = _stats(step_t, o[:, 0], o[:, 1], t_from)
    series["ekf/height_std"], series["ekf/vz_std"] = (step_t, out["ekf"][:, 2]), (step_t, out["ekf"][:, 3])
    series["ekf/accel_bias_std"] = (step_t, b3_std)
    if d.px4_t is not None and d.px4_height is not None and d.px4_vz is not None:
        series["px4_ekf2/height"] = (d.px4_t, d.px4_height)
        series["px4_ekf2/vz"] = (d.px4_t, d.px4_vz)
        stats["px4_ekf2"] = _stats(d.px4_t, d.px4_height, d.px4_vz, t_from)

    result = ReplayResult(
        log_path=str(log_path),
        baro_topic=d.baro_topic,
        attitude_source=attitude_source,
        duration_s=float(d.imu_t[-1] - t0),
        log_start_s=t0,
        stats=stats,
        series=series,
        compare_from_s=t_from - t0,
        noise=noise,
        px4_settled=settled,
        warnings=tuple(warnings),
    )
    if out_dir is None:
        return result
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path, rrd_path, png_path = out_dir / "replay.json", out_dir / "replay.rrd", out_dir / "replay.png"
    _write_json(result, json_path)
    _write_rrd(result, rrd_path, t0, t_from)
    _write_png(result, png_path, t0, t_from)
    return replace(result, json_path=json_path, rrd_path=rrd_path, png_path=png_path)


def px4_settled_from(t: np.ndarray, h: np.ndarray) -> float | None:
    """The time from which PX4's height has settled: its running mean over SETTLE_WINDOW_S stays within
    SETTLED_M of the final running mean to the end; None if it never does for MIN_COMPARE_S or more."""
    if len(t) < 3 or t[-1] - t[0] < 2.0 * SETTLE_WINDOW_S:
        return None
    c = np.concatenate(([0.0], np.cumsum(h)))
    lo = np.searchsorted(t, t - SETTLE_WINDOW_S, side="left")
    mean = (c[1:] - c[lo]) / (np.arange(1, len(t) + 1) - lo)
    ok = np.abs(mean - mean[-1]) <= SETTLED_M
    bad = np.nonzero(~ok)[0]
    start = float(t[0]) if bad.size == 0 else float(t[min(bad[-1] + 1, len(t) - 1)])
    return start if t[-1] - start >= MIN_COMPARE_S else None


def _early_ends(d: _LogData) -> list[str]:
    """A warning for each topic that ends EARLY_END_S or more before the accelerometer's does."""
    end = float(d.imu_t[-1])
    ends = {"barometer": d.baro_t[-1]}
    if d.att_t is not None:
        ends["attitude"] = d.att_t[-1]
    if d.px4_t is not None:
        ends["PX4 EKF2 estimate"] = d.px4_t[-1]
    return [
        f"the log ends early for the {name}: its last sample is {end - float(t):.1f} s before the accelerometer's"
        for name, t in ends.items()
        if end - float(t) >= EARLY_END_S
    ]


def _write_png(result: ReplayResult, path: Path, t0: float, t_from: float) -> None:
    """Height and vertical speed against time: raw barometer, our EKF ± 2σ (and with the flights' defaults),
    PX4 EKF2; the compared part shaded.

    Heights are drawn as deviations from their own mean over the compared part: PX4's local position is
    relative to its origin, the barometer's altitude absolute, and on a bench the truth is constant.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result.series
    fig, (ah, av) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    def centred(t: np.ndarray, v: np.ndarray, q: str) -> np.ndarray:
        return v - np.mean(v[t >= t_from]) if q == "height" else v

    t_b, b = s["raw_baro/height"]
    ah.plot(t_b - t0, centred(t_b, b, "height"), ".", ms=1.5, color="0.6", label="raw barometer")
    for ax, q in ((ah, "height"), (av, "vz")):
        t, v = s[f"ekf/{q}"]
        v = centred(t, v, q)
        sd = s[f"ekf/{q}_std"][1]
        ax.fill_between(t - t0, v - 2 * sd, v + 2 * sd, color="tab:red", alpha=0.2, lw=0, label="our EKF ± 2σ")
        ours = "PX4 EKF2's sensor noise" if result.noise.source == "px4 parameters" else "the flights' defaults"
        ax.plot(t - t0, v, color="tab:red", lw=1, label=f"our EKF ({ours})")
        if f"ekf_defaults/{q}" in s:
            td, vd = s[f"ekf_defaults/{q}"]
            label = "our EKF (the flights' defaults)"
            ax.plot(td - t0, centred(td, vd, q), "--", color="tab:orange", lw=1, label=label)
        if f"px4_ekf2/{q}" in s:
            tp, vp = s[f"px4_ekf2/{q}"]
            ax.plot(tp - t0, centred(tp, vp, q), color="tab:green", lw=1, label="PX4 EKF2")
        ax.axvspan(t_from - t0, float(t[-1] - t0), color="0.9", zorder=-1)
        ax.grid(alpha=0.3)
    ah.set_ylabel("height − its mean (m)")
    ah.set_ylim(-1.0, 1.0)
    av.set_ylabel("vertical speed (m/s)")
    av.set_xlabel("log time (s); shaded: the part compared")
    ah.legend(fontsize=8, loc="best")
    ah.set_title(Path(result.log_path).name, fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def _write_json(result: ReplayResult, path: Path) -> None:
    """result.json-style summary, written to a temporary name and renamed."""
    doc = {
        "log": result.log_path,
        "baro_topic": result.baro_topic,
        "attitude_source": result.attitude_source,
        "duration_s": result.duration_s,
        "stats_after_s": result.compare_from_s,
        "px4_settled": result.px4_settled,
        "warnings": list(result.warnings),
        "estimator_rate_hz": ESTIMATOR_RATE_HZ,
        "stats": {k: asdict(v) for k, v in result.stats.items()},
        "ekf_over_px4_std": spread_ratios(result),
        "noise_source": result.noise.source,
        "px4_noise_params": result.noise.px4_params,
        "ekf_config": result.noise.ekf.model_dump(),
        "baro_sigma_m": result.noise.baro_sigma_m,
        "ekf_defaults_config": EkfConfig().model_dump(),
        "ekf_defaults_baro_sigma_m": BARO_SIGMA_M,
        "complementary_config": ComplementaryConfig().model_dump(),
    }
    write_text(path, json.dumps(doc, indent=2))


_COLORS = {
    "raw_baro": [160, 160, 160],
    "ekf": [220, 40, 40],
    "ekf_defaults": [240, 150, 40],
    "complementary": [40, 120, 220],
    "px4_ekf2": [40, 170, 70],
}


def _write_rrd(result: ReplayResult, path: Path, t0: float, t_from: float) -> None:
    """A Rerun recording: each height as its deviation from its own mean after the first second
    (the truth is constant, so this is the error), and each vertical speed."""
    import rerun as rr

    from uavctl.recording import rrd_file

    with rrd_file(path, recording_id=f"replay-{Path(result.log_path).stem}") as rec:
        for name, (t, v) in result.series.items():
            source, quantity = name.split("/")
            if quantity.endswith("_std"):
                continue
            entity = f"plots/{'height_deviation' if quantity == 'height' else 'vz'}/{source}"
            values = v - np.mean(v[t >= t_from]) if quantity == "height" else v
            rec.log(entity, rr.SeriesLines(colors=_COLORS[source], names=source, widths=2), static=True)
            rec.send_columns(
                entity,
                indexes=[rr.TimeColumn("log_time", duration=np.asarray(t - t0, float))],
                columns=rr.Scalars.columns(scalars=np.asarray(values, float)),
            )


def spread_ratios(result: ReplayResult, name: str = "ekf") -> dict[str, float] | None:
    """Our EKF's (`name`'s) std over PX4 EKF2's, for height and vertical speed (None without PX4's estimate)."""
    ours, px4 = result.stats.get(name), result.stats.get("px4_ekf2")
    if ours is None or px4 is None or px4.vz_std_mps is None or ours.vz_std_mps is None:
        return None
    return {"height": ours.height_std_m / px4.height_std_m, "vz": ours.vz_std_mps / px4.vz_std_mps}


def describe_noise(noise: ReplayNoise) -> str:
    """One line: the sensor noise our EKF was given and where it came from."""
    e = noise.ekf
    ours = (f"barometer sigma {noise.baro_sigma_m:g} m, accelerometer {e.accel_noise_mps2:.3g} m/s^2 per "
            f"{1000 // ESTIMATOR_RATE_HZ} ms step, its bias random walk {e.accel_bias_rw:.2g} m/s^3/sqrt(Hz)")
    if noise.source == "defaults":
        return f"ekf: the simulated flights' defaults ({ours})"
    given = ", ".join(f"{k} {v:g}" for k, v in noise.px4_params.items())
    return f"ekf: PX4 EKF2's sensor noise from the log ({given}) -> {ours}; ekf_defaults: the flights' defaults"


def format_table(result: ReplayResult) -> str:
    """A plain-text table of the spread of each height and vertical-speed series."""

    def cell(v: float | None, unit: str) -> str:
        return "—".rjust(12) if v is None or math.isnan(v) else f"{v:9.3f} {unit}".rjust(12)

    lines = [
        f"replay of {result.log_path} ({result.duration_s:.1f} s; baro: {result.baro_topic}; "
        f"attitude: {result.attitude_source}); spread from {result.compare_from_s:.1f} s"
        + (" (where PX4 EKF2 has settled)" if result.px4_settled else ""),
        f"{'series':<15}{'height std':>12}{'height p-p':>12}{'vz std':>14}{'vz p-p':>14}",
    ]
    for name, s in result.stats.items():
        if name not in _COLORS:
            continue
        lines.append(
            f"{name:<15}{cell(s.height_std_m, 'm')}{cell(s.height_p2p_m, 'm')}"
            f"{cell(s.vz_std_mps, 'm/s'):>14}{cell(s.vz_p2p_mps, 'm/s'):>14}"
        )
    lines.append(describe_noise(result.noise))
    lines += [f"warning: {w}" for w in result.warnings]
    for name in ("ekf", "ekf_defaults"):
        ratios = spread_ratios(result, name) if result.px4_settled is not False else None
        if ratios is not None:
            lines.append(f"{name} std / PX4 EKF2 std: height {ratios['height']:.2f}, vz {ratios['vz']:.2f}")
    return "\n".join(lines)
