"""Sensors: noise statistics, bias random walk, quantization, rates, latency, determinism, bad config."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from kernel_check import compiled_and_interpreted
from pydantic import ValidationError

from uavctl.config import RatesConfig
from uavctl.interference import RtkFixLoss
from uavctl.plant import Plant
from uavctl.sensors import (
    BaroConfig,
    ImuConfig,
    MagConfig,
    RtkConfig,
    SensorsConfig,
    SensorSuite,
    UltrasonicConfig,
    isa_altitude_m,
    isa_pressure_pa,
)

TRUTH = {
    "pos_w": (1.0, -2.0, 10.0),
    "specific_force_b": (0.1, -0.2, 9.81),
    "gyro_b": (0.01, -0.02, 0.03),
    "mag_b": (0.21, 0.0, -0.42),
    "range_m": 1.5,
}


class FakePlant:
    """A constant true state with the plant's sensor-facing attributes (fresh copies, like Plant)."""

    def __init__(self, physics_hz: int = 1000, **truth: object) -> None:
        self.physics_hz = physics_hz
        self.dt_s = 1.0 / physics_hz
        self.truth = {**TRUTH, **truth}

    @property
    def pos_w(self) -> np.ndarray:
        return np.array(self.truth["pos_w"], dtype=float)

    @property
    def specific_force_b(self) -> np.ndarray:
        return np.array(self.truth["specific_force_b"], dtype=float)

    @property
    def gyro_b(self) -> np.ndarray:
        return np.array(self.truth["gyro_b"], dtype=float)

    @property
    def mag_b(self) -> np.ndarray:
        return np.array(self.truth["mag_b"], dtype=float)

    @property
    def range_m(self) -> float:
        return float(self.truth["range_m"])


QUIET_IMU = ImuConfig(
    accel_turn_on_bias_sigma=0.0,
    accel_bias_random_walk=0.0,
    gyro_turn_on_bias_sigma=0.0,
    gyro_bias_random_walk=0.0,
)
QUIET = SensorsConfig(imu=QUIET_IMU, mag=MagConfig(bias_random_walk=0.0), baro=BaroConfig(drift_sigma_pa=0.0))


def collect(suite: SensorSuite, seconds: float, hz: int = 1000, every: int | None = None) -> dict[str, list]:
    """Poll for `seconds`, every `every` ticks (default: the suite's tick divisor); samples by kind."""
    out: dict[str, list] = {"imu": [], "mag": [], "baro": [], "gnss": [], "range": []}
    step = every or suite.tick_divisor
    for k in range(0, round(seconds * hz) + 1, step):
        m = suite.poll(k)
        for name in out:
            s = getattr(m, name)
            if s is not None:
                out[name].append(s)
    return out


def within(measured: float, expected: float, n: int, k_sigma: float = 4.0) -> bool:
    """|std estimate − expected| within k standard errors (the std of a sample std is σ/√(2n))."""
    return abs(measured - expected) <= k_sigma * expected / math.sqrt(2 * n)


# --- noise statistics --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def long_hover() -> dict[str, list]:
    """200 s of samples on a constant truth (bias and drift off, so the white noise is what remains)."""
    return collect(SensorSuite(FakePlant(), QUIET, RatesConfig(), [], seed=1), 200.0)


def test_imu_white_noise_matches_density_times_sqrt_rate(long_hover):
    cfg, rate = QUIET_IMU, RatesConfig().imu
    acc = np.array([s.accel_b for s in long_hover["imu"]])
    gyr = np.array([s.gyro_b for s in long_hover["imu"]])
    n = len(acc)
    assert n == 200 * rate + 1
    # σ² = (N·√f)² + LSB²/12 (quantization noise)
    sa = math.hypot(cfg.accel_noise_density * math.sqrt(rate), cfg.accel_lsb / math.sqrt(12))
    sg = math.hypot(cfg.gyro_noise_density * math.sqrt(rate), cfg.gyro_lsb / math.sqrt(12))
    for axis in range(3):
        assert within(acc[:, axis].std(), sa, n)
        assert within(gyr[:, axis].std(), sg, n)
        assert abs(acc[:, axis].mean() - TRUTH["specific_force_b"][axis]) < 4 * sa / math.sqrt(n)
        assert abs(gyr[:, axis].mean() - TRUTH["gyro_b"][axis]) < 4 * sg / math.sqrt(n)


def test_mag_white_noise(long_hover):
    mag = np.array([s.field_b for s in long_hover["mag"]])
    n = len(mag)
    sigma = MagConfig().noise_density * math.sqrt(RatesConfig().mag)
    for axis in range(3):
        assert within(mag[:, axis].std(), sigma, n)
        assert abs(mag[:, axis].mean() - TRUTH["mag_b"][axis]) < 4 * sigma / math.sqrt(n)


def test_baro_noise_in_pressure_maps_to_height_through_the_isa_slope(long_hover):
    h = np.array([s.height_m for s in long_hover["baro"]])
    cfg = BaroConfig()
    z = TRUTH["pos_w"][2]
    slope = (isa_pressure_pa(z - 0.5) - isa_pressure_pa(z + 0.5)) / 1.0  # Pa per m
    sigma_h = math.hypot(cfg.noise_pa, cfg.lsb_pa / math.sqrt(12)) / slope
    assert within(h.std(), sigma_h, len(h))
    assert abs(h.mean() - z) < 4 * sigma_h / math.sqrt(len(h))


def test_rtk_fixed_noise_and_fix_status(long_hover):
    g = long_hover["gnss"]
    pos = np.array([s.pos_w for s in g])
    cfg = RtkConfig()
    assert {s.fix for s in g} == {"rtk_fixed"}
    assert {(s.sigma_h_m, s.sigma_v_m) for s in g} == {(cfg.sigma_h_m, cfg.sigma_v_m)}
    for axis, sigma in enumerate((cfg.sigma_h_m, cfg.sigma_h_m, cfg.sigma_v_m)):
        assert within(pos[:, axis].std(), sigma, len(pos))
        assert abs(pos[:, axis].mean() - TRUTH["pos_w"][axis]) < 4 * sigma / math.sqrt(len(pos))


def test_ultrasonic_noise_grows_with_range(long_hover):
    r = np.array([s.range_m for s in long_hover["range"]])
    cfg = UltrasonicConfig()
    sigma = cfg.sigma_m + cfg.sigma_rel * TRUTH["range_m"]
    assert within(r.std(), sigma, len(r))
    assert abs(r.mean() - TRUTH["range_m"]) < 4 * sigma / math.sqrt(len(r))


def test_imu_samples_are_quantized_to_the_lsb(long_hover):
    cfg = QUIET_IMU
    acc = np.array([s.accel_b for s in long_hover["imu"][:500]]) / cfg.accel_lsb
    gyr = np.array([s.gyro_b for s in long_hover["imu"][:500]]) / cfg.gyro_lsb
    assert np.abs(acc - np.round(acc)).max() < 1e-6
    assert np.abs(gyr - np.round(gyr)).max() < 1e-6


def test_baro_pressure_is_quantized_to_the_lsb(long_hover):
    p = np.array([isa_pressure_pa(s.height_m) for s in long_hover["baro"][:500]])
    assert np.abs(p - np.round(p)).max() < 1e-6  # lsb 1 Pa, site altitude 0


# --- biases and drift, across realisations -------------------------------------------------------------

SLOW = RatesConfig(
    physics=100,
    imu=50,
    mag=50,
    baro=50,
    gnss=10,
    ultrasonic=10,
    attitude=50,
    estimator=50,
    height=50,
    position=50,
    log=50,
)
NO_LATENCY = {"rtk": RtkConfig(latency_s=0.0), "ultrasonic": UltrasonicConfig(latency_s=0.0)}


def _ensemble(config: SensorsConfig, seeds: range, seconds: float, kind: str, value: Callable) -> np.ndarray:
    """value(sample) for every sample of every seed: array (seeds, samples).

    Only the sensor under test runs at its SLOW rate; the others sample at 1 Hz (keeps the test quick).
    """
    hz = {"imu": 1, "mag": 1, "baro": 1, "gnss": 1, "ultrasonic": 1, kind: getattr(SLOW, kind)}
    rates = RatesConfig(physics=100, **hz)
    rows = []
    for seed in seeds:
        got = collect(SensorSuite(FakePlant(100), config, rates, [], seed), seconds, hz=100)[kind]
        rows.append([value(s) for s in got])
    return np.array(rows)


def test_turn_on_bias_is_drawn_once_per_run_with_the_configured_sigma():
    imu = ImuConfig(
        accel_noise_density=0.0,
        accel_bias_random_walk=0.0,
        gyro_noise_density=0.0,
        gyro_bias_random_walk=0.0,
        accel_lsb=0.0,
        gyro_lsb=0.0,
    )
    acc = _ensemble(SensorsConfig(imu=imu, **NO_LATENCY), range(400), 1.0, "imu", lambda s: s.accel_b[0])
    bias = acc[:, 0] - TRUTH["specific_force_b"][0]
    assert np.ptp(acc, axis=1).max() == 0.0  # constant within a run
    assert within(bias.std(), imu.accel_turn_on_bias_sigma, len(bias))


def test_bias_random_walk_std_grows_as_sqrt_t():
    """Var[b(t) − b(0)] = N_b²·t: at t = 1, 4 and 9 s the spread is N_b·√t (200 realisations)."""
    imu = ImuConfig(
        accel_noise_density=0.0,
        accel_turn_on_bias_sigma=0.0,
        gyro_noise_density=0.0,
        gyro_turn_on_bias_sigma=0.0,
        accel_lsb=0.0,
        gyro_lsb=0.0,
    )
    gyro = _ensemble(SensorsConfig(imu=imu, **NO_LATENCY), range(200), 9.0, "imu", lambda s: s.gyro_b[2])
    walk = gyro - gyro[:, :1]
    rate = SLOW.imu
    for t in (1.0, 4.0, 9.0):
        spread = walk[:, round(t * rate)].std()
        assert within(spread, imu.gyro_bias_random_walk * math.sqrt(t), walk.shape[0])
    assert walk[:, 9 * rate].std() / walk[:, 1 * rate].std() == pytest.approx(3.0, rel=0.25)


def test_baro_drift_starts_at_zero_and_grows_as_gauss_markov():
    baro = BaroConfig(noise_pa=0.0, lsb_pa=0.0, drift_sigma_pa=6.0, drift_tau_s=20.0)
    z = TRUTH["pos_w"][2]
    h = _ensemble(SensorsConfig(baro=baro, **NO_LATENCY), range(300), 10.0, "baro", lambda s: s.height_m)
    assert np.abs(h[:, 0] - z).max() < 1e-9  # reads the start height at t = 0
    slope = isa_pressure_pa(z - 0.5) - isa_pressure_pa(z + 0.5)  # Pa per m
    for t in (2.0, 10.0):
        expected = baro.drift_sigma_pa * math.sqrt(1.0 - math.exp(-2.0 * t / baro.drift_tau_s)) / slope
        assert within(h[:, round(t * SLOW.baro)].std(), expected, h.shape[0])


def test_baro_ramp_drift_lowers_the_height_as_pressure_rises():
    baro = BaroConfig(noise_pa=0.0, lsb_pa=0.0, drift_sigma_pa=0.0, drift_ramp_pa_s=1.0)
    got = collect(SensorSuite(FakePlant(100), SensorsConfig(baro=baro), SLOW, [], 0), 10.0, hz=100)["baro"]
    z = TRUTH["pos_w"][2]
    expected = isa_altitude_m(isa_pressure_pa(z) + 10.0)
    assert got[-1].t_s == pytest.approx(10.0)
    assert got[-1].height_m == pytest.approx(expected, abs=1e-9)
    assert got[-1].height_m < z - 0.8


def test_gnss_error_is_time_correlated_with_the_configured_sigma():
    """In m-level GNSS mode the error is Gauss–Markov: std σ at any time, correlation exp(−Δt/τ)."""
    rtk = RtkConfig(gnss_tau_s=2.0, latency_s=0.0)
    loss = [RtkFixLoss(kind="rtk_fix_loss", start_s=0.0, duration_s=100.0)]
    rates = RatesConfig(physics=100, imu=1, mag=1, baro=1, gnss=10, ultrasonic=1)
    cfg = SensorsConfig(rtk=rtk, ultrasonic=UltrasonicConfig(latency_s=0.0))
    rows = []
    for seed in range(300):
        suite = SensorSuite(FakePlant(100), cfg, rates, loss, seed)
        rows.append([s.pos_w[2] for s in collect(suite, 2.0, hz=100)["gnss"]])
    err = np.array(rows) - TRUTH["pos_w"][2]
    assert within(err[:, 0].std(), rtk.gnss_sigma_v_m, err.shape[0])
    corr = np.corrcoef(err[:, 0], err[:, 20])[0, 1]  # 2 s apart at 10 Hz
    assert corr == pytest.approx(math.exp(-1.0), abs=0.15)  # 3 standard errors of r at n = 300


# --- timing ---------------------------------------------------------------------------------------


def test_each_sensor_delivers_at_its_rate_after_its_latency():
    cfg = SensorsConfig(rtk=RtkConfig(latency_s=0.11), ultrasonic=UltrasonicConfig(latency_s=0.01))
    suite = SensorSuite(FakePlant(), cfg, RatesConfig(), [], 0)
    arrivals: dict[str, list[tuple[int, float]]] = {"imu": [], "baro": [], "gnss": [], "range": []}
    for k in range(0, 1001):
        m = suite.poll(k)
        for name, got in arrivals.items():
            s = getattr(m, name)
            if s is not None:
                got.append((k, s.t_s))
    assert [k for k, _ in arrivals["imu"]] == list(range(0, 1001, 2))
    assert [k for k, _ in arrivals["baro"]] == list(range(0, 1001, 20))
    assert [k for k, _ in arrivals["gnss"]] == list(range(110, 1001, 100))
    assert [k for k, _ in arrivals["range"]] == list(range(10, 1001, 50))
    for k, t in arrivals["gnss"]:
        assert t == pytest.approx((k - 110) / 1000)  # t_s is when the sample was taken


def test_polling_every_tick_or_every_divisor_gives_the_same_samples():
    cfg = SensorsConfig()
    a = collect(SensorSuite(FakePlant(), cfg, RatesConfig(), [], 3), 2.0, every=1)
    suite = SensorSuite(FakePlant(), cfg, RatesConfig(), [], 3)
    assert suite.tick_divisor == 2  # imu 2, mag 20, baro 20, gnss 100, range 50; latencies 0, 110, 10
    b = collect(suite, 2.0)
    for name in a:
        assert len(a[name]) == len(b[name]) > 0
        assert [key(x) for x in a[name]] == [key(y) for y in b[name]]


def test_polling_a_tick_twice_does_not_advance_the_noise():
    suite = SensorSuite(FakePlant(), SensorsConfig(), RatesConfig(), [], 0)
    first = suite.poll(0)
    again = suite.poll(0)
    assert first.imu is not None and again.imu is None
    ref = SensorSuite(FakePlant(), SensorsConfig(), RatesConfig(), [], 0)
    ref.poll(0)
    assert np.array_equal(suite.poll(2).imu.accel_b, ref.poll(2).imu.accel_b)


@pytest.mark.parametrize(("true_range", "delivered"), [(-1.0, False), (0.1, False), (1.0, True), (4.5, False)])
def test_ultrasonic_only_inside_its_valid_window(true_range, delivered):
    cfg = SensorsConfig(ultrasonic=UltrasonicConfig(sigma_m=0.0, sigma_rel=0.0, latency_s=0.0))
    got = collect(SensorSuite(FakePlant(range_m=true_range), cfg, RatesConfig(), [], 0), 1.0)["range"]
    assert (len(got) == 21) if delivered else (got == [])


# --- determinism ------------------------------------------------------------------------------------


def key(sample: object) -> tuple:
    """A sample's fields as exact Python values (arrays as tuples of floats), for bit-exact comparison."""
    return tuple(
        tuple(v.tolist()) if isinstance(v, np.ndarray) else v
        for v in (getattr(sample, f) for f in sample._fields)
    )


def _fingerprint(samples: dict[str, list]) -> list[tuple]:
    return [key(s) for name in samples for s in samples[name]]


def test_same_seed_same_samples_different_seed_different():
    def run(seed: int) -> list[tuple]:
        return _fingerprint(collect(SensorSuite(FakePlant(), SensorsConfig(), RatesConfig(), [], seed), 1.0))

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_changing_one_sensor_leaves_the_others_noise_unchanged():
    base = collect(SensorSuite(FakePlant(), SensorsConfig(), RatesConfig(), [], 5), 1.0)
    cfg = SensorsConfig(baro=BaroConfig(noise_pa=50.0), rtk=RtkConfig(sigma_v_m=1.0))
    other = collect(SensorSuite(FakePlant(), cfg, RatesConfig(), [], 5), 1.0)
    for name in ("imu", "mag", "range"):
        assert _fingerprint({name: base[name]}) == _fingerprint({name: other[name]})
    assert _fingerprint({"baro": base["baro"]}) != _fingerprint({"baro": other["baro"]})


# --- bad configuration ----------------------------------------------------------------------------------


def test_latency_must_be_whole_physics_ticks():
    cfg = SensorsConfig(baro=BaroConfig(latency_s=0.0125))
    with pytest.raises(ValueError, match=r"sensors\.baro\.latency_s"):
        SensorSuite(FakePlant(), cfg, RatesConfig(physics=1000), [], 0)
    with pytest.raises(ValueError, match=r"sensors\.rtk\.latency_s"):  # 0.11 s is 27.5 ticks at 250 Hz
        SensorSuite(FakePlant(250), SensorsConfig(), RatesConfig(physics=250, imu=250, mag=50, baro=50), [], 0)


def test_rate_must_divide_the_physics_rate():
    with pytest.raises(ValueError, match=r"rates_hz\.baro"):
        SensorSuite(FakePlant(), SensorsConfig(), RatesConfig(baro=30), [], 0)
    with pytest.raises(ValueError, match=r"rates_hz\.physics"):
        SensorSuite(FakePlant(500), SensorsConfig(), RatesConfig(), [], 0)


@pytest.mark.parametrize(
    ("block", "field", "value"),
    [
        ("imu", "accel_noise_density", -1.0),
        ("baro", "noise_pa", 1e6),
        ("rtk", "sigma_v_m", -0.1),
        ("ultrasonic", "min_m", 0.0),
        ("imu", "latency_s", 2.0),
        ("mag", "unknown_key", 1.0),
    ],
)
def test_out_of_range_sensor_config_names_the_field(block, field, value):
    with pytest.raises(ValidationError, match=rf"{block}\.{field}"):
        SensorsConfig.model_validate({block: {field: value}})


def test_ultrasonic_window_must_be_ordered():
    with pytest.raises(ValidationError, match="max_m"):
        UltrasonicConfig(min_m=3.0, max_m=2.0)


# --- on the real plant --------------------------------------------------------------------------------


def test_on_the_real_plant_at_hover_the_samples_read_the_true_state():
    plant = Plant()
    suite = SensorSuite(plant, SensorsConfig(), RatesConfig(physics=plant.physics_hz), [], 0)
    got: dict[str, list] = {"imu": [], "baro": [], "gnss": [], "range": [], "mag": []}
    for k in range(0, 1001):
        if k:
            plant.step()
        m = suite.poll(k)
        for name in got:
            if getattr(m, name) is not None:
                got[name].append(getattr(m, name))
    acc = np.array([s.accel_b for s in got["imu"]]).mean(axis=0)
    assert acc[2] == pytest.approx(plant.gravity, abs=0.8)  # + turn-on bias (σ 0.2) and noise
    z = float(plant.pos_w[2])
    assert np.mean([s.height_m for s in got["baro"]]) == pytest.approx(z, abs=0.3)
    assert np.mean([s.pos_w[2] for s in got["gnss"]]) == pytest.approx(z, abs=0.05)
    assert np.mean([s.range_m for s in got["range"]]) == pytest.approx(plant.range_m, abs=0.02)
    assert np.linalg.norm(np.mean([s.field_b for s in got["mag"]], axis=0)) == pytest.approx(
        np.linalg.norm(plant.mag_b), rel=0.05
    )


# --- the fast paths ---------------------------------------------------------------------------------


def test_delivered_imu_samples_never_change_over_several_output_blocks():
    suite = SensorSuite(FakePlant(), SensorsConfig(), RatesConfig(), [], 2)
    first = [suite.poll(k).imu for k in range(0, 20, 2)]
    kept = [key(s) for s in first]
    collect(suite, 3.0)  # 1500 more samples: past several 512-row output blocks
    assert [key(s) for s in first] == kept


_JIT_CHECK = """
import hashlib
from pydantic import TypeAdapter
from test_sensors import FakePlant, collect, _fingerprint
from uavctl.config import RatesConfig
from uavctl.interference import InterferenceEvent
from uavctl.sensors import SensorSuite, SensorsConfig
events = TypeAdapter(list[InterferenceEvent]).validate_python([
    {"kind": "noise", "target": "gyro", "factor": 4.0, "start_s": 0.3, "duration_s": 0.5},
    {"kind": "outliers", "target": "accel", "probability": 0.2, "size": 1.0, "start_s": 0.2, "duration_s": 0.6},
    {"kind": "stuck", "target": "gyro", "start_s": 0.5, "duration_s": 0.2},
    {"kind": "bias", "target": "accel", "step": 0.3, "ramp": 0.1, "start_s": 0.4, "duration_s": 0.3},
    {"kind": "noise", "target": "baro", "factor": 4.0, "start_s": 0.3, "duration_s": 0.5},
    {"kind": "outliers", "target": "baro", "probability": 0.2, "size": 6.0, "start_s": 0.2, "duration_s": 0.6},
])
suite = SensorSuite(FakePlant(), SensorsConfig(), RatesConfig(), events, 7)
print(hashlib.sha256(repr(_fingerprint(collect(suite, 1.5))).encode()).hexdigest())
"""


def test_compiled_and_interpreted_kernels_give_the_same_samples():
    """The IMU and baro kernels (clean and under interference, across output blocks) match NUMBA_DISABLE_JIT=1."""
    compiled, interpreted = compiled_and_interpreted(_JIT_CHECK)
    assert compiled == interpreted
