"""Check the sensor noise defaults: configured vs simulated, and simulated vs a real PX4 bench log.

    python tools/noise_check.py [--log tests/data/px4_bench_fmuv4pro.ulg] [--seeds 10]

Table 1: each sensor's configured white-noise σ against the σ measured on 200 s of simulated
samples at rest. Table 2: the log (vehicle disarmed on a bench, so the truth is constant) against
the simulation at rest over the log's length, for the accelerometer z axis and the barometer.

How the log is read (honestly):
- The barometer field of `sensor_combined` repeats the last value between baro updates (the topic
  runs at 250 Hz, the MS5611 at ~90 Hz). Only fresh samples count: those whose baro timestamp
  (`timestamp + baro_timestamp_relative`) is new. Its quantization step, converted to pressure
  through the ISA slope at the log's altitude, is the barometer's LSB.
- `accelerometer_m_s2` is PX4's 250 Hz average of the raw MPU samples. Its variance is mostly a
  ~20 Hz narrow-band vibration of the bench, not white noise, so the table also gives the log's
  broadband noise floor (median one-sided √PSD, 30-100 Hz) and the σ the simulation would have if
  sampled at the log's 250 Hz instead of the configured rate.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavctl.config import RatesConfig
from uavctl.replay import combined_baro
from uavctl.sensor_config import SensorsConfig
from uavctl.sensors import SensorSuite, isa_pressure_pa

DEFAULT_LOG = Path(__file__).resolve().parent.parent / "tests" / "data" / "px4_bench_fmuv4pro.ulg"
G = 9.80665


class RestPlant:
    """A vehicle at rest: constant truth with the attributes the sensors read."""

    physics_hz = 1000

    def __init__(self, z_m: float = 1.0, range_m: float = 0.94) -> None:
        self._z = z_m
        self._range = range_m

    @property
    def pos_w(self) -> np.ndarray:
        return np.array([0.0, 0.0, self._z])

    @property
    def specific_force_b(self) -> np.ndarray:
        return np.array([0.0, 0.0, G])

    @property
    def gyro_b(self) -> np.ndarray:
        return np.zeros(3)

    @property
    def mag_b(self) -> np.ndarray:
        return np.array([0.21, 0.0, -0.42])

    @property
    def range_m(self) -> float:
        return self._range


@dataclass(frozen=True)
class LogNoise:
    """Noise figures of the bench log (the truth is constant, so every spread is sensor error)."""

    duration_s: float
    accel_rate_hz: float
    accel_z_std: float  # m/s², whole log
    accel_z_std_2s: tuple[float, float]  # min, max over 2 s windows
    accel_floor: float  # m/s²/√Hz, median one-sided √PSD over 30-100 Hz
    accel_peak_hz: float  # frequency of the PSD peak
    baro_rate_hz: float  # fresh samples per second
    baro_std: float  # m, fresh samples, whole log
    baro_std_raw: float  # m, the 250 Hz column with its repeats
    baro_std_2s: tuple[float, float]
    baro_alt_m: float  # mean altitude (AMSL)
    baro_lsb_pa: float  # pressure quantization step


def read_log(path: Path) -> LogNoise:
    """The noise figures of a PX4 ULog taken at rest (needs pyulog)."""
    from pyulog import ULog
    from scipy.signal import welch

    sc = ULog(str(path)).get_dataset("sensor_combined").data
    t = sc["timestamp"].astype(np.int64)
    acc = sc["accelerometer_m_s2[2]"].astype(float)
    ts = (t - t[0]) * 1e-6
    accel_rate = (len(t) - 1) / ts[-1]
    baro_samples = combined_baro(sc)
    if baro_samples is None:
        raise SystemExit(f"{path}: sensor_combined logs no barometer (baro_alt_meter, baro_timestamp_relative)")
    bt, baro = baro_samples[0] - t[0] * 1e-6, baro_samples[1]
    alt = float(baro.mean())
    steps = np.diff(np.unique(baro))
    step_m = float(np.median(steps))
    slope = isa_pressure_pa(alt - 0.5) - isa_pressure_pa(alt + 0.5)  # Pa per m at the log's altitude
    f, psd = welch(acc - acc.mean(), fs=accel_rate, nperseg=256)
    band = (f >= 30) & (f <= 100)

    def windows(x: np.ndarray, tx: np.ndarray) -> tuple[float, float]:
        stds = [x[(tx >= a) & (tx < a + 2.0)].std() for a in np.arange(0.0, tx[-1] - 2.0 + 1e-9, 2.0)]
        return (float(min(stds)), float(max(stds)))

    return LogNoise(
        duration_s=float(ts[-1]),
        accel_rate_hz=float(accel_rate),
        accel_z_std=float(acc.std()),
        accel_z_std_2s=windows(acc, ts),
        accel_floor=float(np.sqrt(np.median(psd[band]))),
        accel_peak_hz=float(f[np.argmax(psd)]),
        baro_rate_hz=float((len(bt) - 1) / (bt[-1] - bt[0])),
        baro_std=float(baro.std()),
        baro_std_raw=float(sc["baro_alt_meter"].astype(float).std()),
        baro_std_2s=windows(baro, bt),
        baro_alt_m=alt,
        baro_lsb_pa=step_m * slope,
    )


def simulate_rest(
    config: SensorsConfig, seconds: float, seed: int, rates: RatesConfig | None = None
) -> dict[str, np.ndarray]:
    """Samples of every sensor at rest for `seconds`, keyed imu_accel, imu_gyro, mag, baro, gnss, range."""
    plant = RestPlant()
    suite = SensorSuite(plant, config, rates or RatesConfig(), [], seed)
    out: dict[str, list] = {k: [] for k in ("imu_accel", "imu_gyro", "mag", "baro", "gnss", "range")}
    for k in range(0, round(seconds * plant.physics_hz) + 1, suite.tick_divisor):
        m = suite.poll(k)
        if m.imu is not None:
            out["imu_accel"].append(m.imu.accel_b)
            out["imu_gyro"].append(m.imu.gyro_b)
        if m.mag is not None:
            out["mag"].append(m.mag.field_b)
        if m.baro is not None:
            out["baro"].append(m.baro.height_m)
        if m.gnss is not None:
            out["gnss"].append(m.gnss.pos_w)
        if m.range is not None:
            out["range"].append(m.range.range_m)
    return {k: np.array(v) for k, v in out.items()}


def at_site(config: SensorsConfig, alt_m: float) -> SensorsConfig:
    """The same sensors with the barometer placed at altitude alt_m (AMSL)."""
    return config.model_copy(update={"baro": config.baro.model_copy(update={"site_altitude_m": alt_m - 1.0})})


def rest_std(
    config: SensorsConfig, seconds: float, seeds: int, rates: RatesConfig | None = None
) -> dict[str, float]:
    """Mean over `seeds` runs of the per-run std at rest (accelerometer z, barometer)."""
    acc, baro = [], []
    for seed in range(seeds):
        s = simulate_rest(config, seconds, seed, rates)
        acc.append(s["imu_accel"][:, 2].std())
        baro.append(s["baro"].std())
    return {"accel_z": float(np.mean(acc)), "baro": float(np.mean(baro))}


def configured_vs_measured(config: SensorsConfig, rates: RatesConfig, seconds: float = 200.0) -> list[tuple]:
    """(sensor, unit, configured σ, measured σ) on a long run at rest (white noise only, no bias or drift)."""
    quiet = config.model_copy(
        update={
            "imu": config.imu.model_copy(
                update={
                    "accel_turn_on_bias_sigma": 0.0,
                    "accel_bias_random_walk": 0.0,
                    "gyro_turn_on_bias_sigma": 0.0,
                    "gyro_bias_random_walk": 0.0,
                }
            ),
            "mag": config.mag.model_copy(update={"turn_on_bias_sigma": 0.0, "bias_random_walk": 0.0}),
            "baro": config.baro.model_copy(update={"drift_sigma_pa": 0.0}),
        }
    )
    s = simulate_rest(quiet, seconds, seed=0, rates=rates)
    c = quiet
    slope = isa_pressure_pa(c.baro.site_altitude_m + 0.5) - isa_pressure_pa(c.baro.site_altitude_m + 1.5)
    return [
        (
            "accel (x, z)",
            "m/s²",
            c.imu.accel_noise_density * math.sqrt(rates.imu),
            f"{s['imu_accel'][:, 0].std():.4f}, {s['imu_accel'][:, 2].std():.4f}",
        ),
        (
            "gyro (x, z)",
            "rad/s",
            c.imu.gyro_noise_density * math.sqrt(rates.imu),
            f"{s['imu_gyro'][:, 0].std():.5f}, {s['imu_gyro'][:, 2].std():.5f}",
        ),
        ("mag (x)", "gauss", c.mag.noise_density * math.sqrt(rates.mag), f"{s['mag'][:, 0].std():.5f}"),
        ("baro", "m", c.baro.noise_pa / slope, f"{s['baro'].std():.4f}"),
        (
            "rtk fixed (x, z)",
            "m",
            f"{c.rtk.sigma_h_m}, {c.rtk.sigma_v_m}",
            f"{s['gnss'][:, 0].std():.4f}, {s['gnss'][:, 2].std():.4f}",
        ),
        (
            "ultrasonic @0.94 m",
            "m",
            c.ultrasonic.sigma_m + c.ultrasonic.sigma_rel * 0.94,
            f"{s['range'].std():.4f}",
        ),
    ]


def _fmt(v: object) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _row(name: str, log: str, sim: str = "", ratio: str = "") -> str:
    return f"| {name:46s} | {log:>14s} | {sim:>8s} | {ratio:>7s} |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=DEFAULT_LOG)
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()

    cfg, rates = SensorsConfig(), RatesConfig()
    print("Table 1: configured vs measured white noise, 200 s at rest (no bias or drift; with quantization)")
    print(f"| {'sensor':20s} | {'unit':6s} | {'configured σ':>14s} | {'measured σ':>16s} |")
    print(f"|{'-' * 22}|{'-' * 8}|{'-' * 16}|{'-' * 18}|")
    for name, unit, conf, meas in configured_vs_measured(cfg, rates):
        print(f"| {name:20s} | {unit:6s} | {_fmt(conf):>14s} | {meas:>16s} |")

    log = read_log(args.log)
    site = at_site(cfg, log.baro_alt_m)
    sim = rest_std(site, log.duration_s, args.seeds)
    sim_log_rate = rest_std(site, log.duration_s, args.seeds, RatesConfig(imu=250))
    print(
        f"\nTable 2: {args.log.name}, {log.duration_s:.1f} s at rest at {log.baro_alt_m:.0f} m AMSL, vs the"
    )
    print(f"simulation at rest (default SensorsConfig, baro at the log altitude; mean of {args.seeds} runs)")
    print(_row("quantity", "log", "sim", "sim/log"))
    print(f"|{'-' * 48}|{'-' * 16}|{'-' * 10}|{'-' * 9}|")
    rows = [
        (f"accel z std, sim at {rates.imu} Hz (configured), m/s²", log.accel_z_std, sim["accel_z"]),
        (
            f"accel z std, sim at 250 Hz (log ~{log.accel_rate_hz:.0f} Hz), m/s²",
            log.accel_z_std,
            sim_log_rate["accel_z"],
        ),
        (f"baro std, fresh samples ({log.baro_rate_hz:.0f} Hz), m", log.baro_std, sim["baro"]),
    ]
    for name, lv, sv in rows:
        print(_row(name, f"{lv:.4f}", f"{sv:.4f}", f"{sv / lv:.2f}"))
    print(
        _row("accel z std over 2 s windows, m/s²", f"{log.accel_z_std_2s[0]:.3f}-{log.accel_z_std_2s[1]:.3f}")
    )
    print(_row("baro std over 2 s windows, m", f"{log.baro_std_2s[0]:.3f}-{log.baro_std_2s[1]:.3f}"))
    print(_row("baro std of the 250 Hz column (repeats), m", f"{log.baro_std_raw:.4f}"))
    lsb = cfg.baro.lsb_pa
    print(
        _row("baro quantization, Pa", f"{log.baro_lsb_pa:.3f}", f"{lsb:.3f}", f"{lsb / log.baro_lsb_pa:.2f}")
    )
    floor = cfg.imu.accel_noise_density * math.sqrt(2.0)  # σ = N·√f  ⇔  one-sided density √2·N
    print(
        _row(
            "accel z broadband floor (one-sided), m/s²/√Hz",
            f"{log.accel_floor:.4f}",
            f"{floor:.4f}",
            f"{floor / log.accel_floor:.2f}",
        )
    )
    print(_row("accel z PSD peak (bench vibration), Hz", f"{log.accel_peak_hz:.1f}", "-"))


if __name__ == "__main__":
    main()
