"""The altitude EKF on synthetic vertical flights (seeded; no sensor layer): accuracy, consistency,
dead reckoning, gating, fault handling, reference switching, lag against the complementary filter."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter
from kernel_check import compiled_and_interpreted
from pydantic import ValidationError
from scipy.stats import chi2

from uavctl.estimation import (
    AltitudeEkf,
    ComplementaryConfig,
    ComplementaryFilter,
    EkfConfig,
    RangeToHeight,
    make_altitude_estimator,
    make_altitude_estimators,
)
from uavctl.estimation.ekf_core import AltitudeFilter, _matmul
from uavctl.estimation.heights import (
    ReferenceConfig,
    ReferenceSelector,
    from_baro,
    from_gnss,
)
from uavctl.jit import fma
from uavctl.messages import AltitudeEstimate, BaroSample, GnssSample, HeightSample, RangeSample

DT = 0.01  # s, estimator step (100 Hz)
CFG = EkfConfig()


def hover_climb(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hover at 1 m, climb 5 m over 5 s from t = 5 s (cosine speed profile), hover at 6 m."""
    z, vz, az = np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
    m = (t >= 5.0) & (t < 10.0)
    s = (t[m] - 5.0) / 5.0
    z[m] = 1.0 + 5.0 * (s - np.sin(2 * np.pi * s) / (2 * np.pi))
    vz[m] = 1.0 - np.cos(2 * np.pi * s)
    az[m] = 0.2 * 2 * np.pi * np.sin(2 * np.pi * s)
    z[t >= 10.0] = 6.0
    return z, vz, az


def smooth_profile(knots: list[tuple[float, float]], blend_s: float = 1.0) -> Callable:
    """Piecewise-linear height through (t, z) knots, corners rounded by a moving average of blend_s."""

    def profile(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        kt, kz = zip(*knots, strict=True)
        n = round(blend_s / DT)
        pad = np.arange(-n, len(t) + n) * DT + t[0]
        zz = np.convolve(np.interp(pad, kt, kz), np.ones(n) / n, mode="same")[n:-n]
        vz = np.gradient(zz, DT)
        return zz, vz, np.gradient(vz, DT)

    return profile


@dataclass
class Flight:
    """Truth and synthetic measurements at the 100 Hz step; NaN where a sensor gives no sample."""

    t: np.ndarray
    z: np.ndarray
    vz: np.ndarray
    acc: np.ndarray
    baro: np.ndarray
    rtk: np.ndarray
    ultra: np.ndarray
    gnss: np.ndarray = field(default_factory=lambda: np.array([]))


def make_flight(
    seed: int,
    duration_s: float = 20.0,
    profile: Callable = hover_climb,
    rtk: bool = True,
    baro: bool = True,
    ultrasonic: bool = False,
    b1_0: float = 0.0,
) -> Flight:
    """Measurements drawn from the filter's own noise model (docs/design.md section 5 defaults)."""
    rng = np.random.default_rng(seed)
    n = round(duration_s / DT) + 1
    t = np.arange(n) * DT
    z, vz, az = profile(t)
    walk = rng.normal(0.0, math.sqrt(DT), (2, n)).cumsum(axis=1)
    b3 = rng.normal(0.0, CFG.init_accel_bias_std_mps2) + CFG.accel_bias_rw * walk[0]
    b1 = b1_0 + CFG.baro_bias_rw * walk[1]
    acc = az + b3 + rng.normal(0.0, CFG.accel_noise_mps2, n)
    k = np.arange(n)
    nan = np.full(n, np.nan)
    baro_z = np.where(k % 2 == 0, z + b1 + rng.normal(0.0, 0.3, n), np.nan) if baro else nan
    rtk_z = np.where(k % 10 == 0, z + rng.normal(0.0, 0.02, n), np.nan) if rtk else nan.copy()
    sig_u = 0.01 + 0.01 * z
    ultra = np.where((k % 5 == 0) & (z < 4.0), z + sig_u * rng.normal(0.0, 1.0, n), np.nan)
    return Flight(t, z, vz, acc, baro_z, rtk_z, ultra if ultrasonic else nan.copy(), nan.copy())


def heights_at(f: Flight, k: int) -> list[HeightSample]:
    t = float(f.t[k])
    out = []
    if not math.isnan(f.ultra[k]):
        out.append(HeightSample(t, "ultrasonic", float(f.ultra[k]), 0.01 + 0.01 * float(f.ultra[k])))
    if not math.isnan(f.rtk[k]):
        out.append(HeightSample(t, "rtk", float(f.rtk[k]), 0.02))
    if f.gnss.size and not math.isnan(f.gnss[k]):
        out.append(HeightSample(t, "gnss", float(f.gnss[k]), 1.5))
    if not math.isnan(f.baro[k]):
        out.append(HeightSample(t, "baro", float(f.baro[k]), 0.3))
    return out


def fly(est, f: Flight, z0: float | None = None) -> list[AltitudeEstimate]:
    est.reset(float(f.z[0]) if z0 is None else z0)
    return [est.step(float(f.t[k]), float(f.acc[k]), heights_at(f, k)) for k in range(len(f.t))]


def arrays(out: list[AltitudeEstimate]) -> tuple[np.ndarray, np.ndarray]:
    return np.array([o.z_m for o in out]), np.array([o.z_std_m for o in out])


def assert_in_band(err: np.ndarray, std: np.ndarray) -> None:
    """The error lies inside the 3-sigma band nearly always and never beyond 4 sigma.

    A consistent filter's error is time-correlated over about a second, so a 20 s run may touch
    3 sigma by chance; a failure of the filter (a fused outlier, a missed fault) goes far beyond.
    """
    r = np.abs(err) / std
    assert np.mean(r <= 3.0) >= 0.95
    assert np.all(r <= 4.0)


# --- accuracy and consistency ----------------------------------------------------------------------


def test_hover_and_climb_height_error_well_below_raw_baro() -> None:
    # GIVEN barometer and accelerometer only (the paper's Fig. 5 case), five seeds
    ekf_rms, baro_rms = [], []
    for seed in range(5):
        f = make_flight(seed, rtk=False)
        z, _ = arrays(fly(AltitudeEkf(), f))
        m = f.t >= 2.0
        ekf_rms.append(np.sqrt(np.mean((z - f.z)[m] ** 2)))
        have = m & ~np.isnan(f.baro)
        baro_rms.append(np.sqrt(np.mean((f.baro - f.z)[have] ** 2)))
    # THEN the EKF's height error is a fraction of the raw barometer's
    assert np.mean(baro_rms) == pytest.approx(0.3, rel=0.1)
    assert np.mean(ekf_rms) < np.mean(baro_rms) / 4


def test_rtk_aided_height_error_is_centimetric() -> None:
    f = make_flight(7)
    z, std = arrays(fly(AltitudeEkf(), f))
    m = f.t >= 2.0
    assert np.sqrt(np.mean((z - f.z)[m] ** 2)) < 0.02
    assert np.all(np.abs(z - f.z)[m] <= 4 * std[m])


def test_nees_within_chi_square_bounds() -> None:
    # GIVEN M Monte-Carlo flights with RTK, barometer and accelerometer drawn from the filter's model
    runs = 20
    nees = []
    for seed in range(runs):
        f = make_flight(100 + seed, duration_s=15.0)
        ekf = AltitudeEkf()
        ekf.reset(float(f.z[0]))
        ne = []
        for k in range(len(f.t)):
            ekf.step(float(f.t[k]), float(f.acc[k]), heights_at(f, k))
            if k % 5 == 0:
                d = ekf.state[:2] - (f.z[k], f.vz[k])
                ne.append(d @ np.linalg.solve(ekf.covariance[:2, :2], d))
        nees.append(ne)
    anees = np.mean(nees, axis=0)[f.t[::5] >= 2.0]
    # THEN the average NEES of (z, vz) lies in the 95 % chi-square interval for M runs of 2 dof
    lo, hi = chi2.ppf([0.025, 0.975], df=2 * runs) / runs
    assert lo < anees.mean() < hi
    assert np.mean((anees > lo) & (anees < hi)) > 0.8


# --- dead reckoning, gating and faults -------------------------------------------------------------


def test_jamming_dead_reckons_with_growing_std_and_recovers() -> None:
    # GIVEN RTK and barometer both lost for 5 s in hover
    f = make_flight(3, duration_s=20.0, profile=lambda t: (np.full_like(t, 2.0), 0 * t, 0 * t))
    jam = (f.t >= 8.0) & (f.t < 13.0)
    f.rtk[jam] = np.nan
    f.baro[jam] = np.nan
    out = fly(AltitudeEkf(), f)
    z, std = arrays(out)
    i_before, i_end, i_after = np.searchsorted(f.t, [7.99, 12.99, 16.0])
    # THEN it dead-reckons: no source, std grows, the error stays inside its band
    assert out[i_end].source == "none"
    assert std[i_end] > 3 * std[i_before]
    assert np.all(np.diff(std[i_before + 1 : i_end]) >= 0)
    m = f.t >= 2.0
    assert_in_band((z - f.z)[m], std[m])
    # AND recovers: RTK is the reference again and the std is back
    assert out[i_after].source == "rtk"
    assert std[i_after] < 1.5 * std[i_before]
    assert all(out[i_after].health.values())


def test_outliers_are_rejected_by_the_gate() -> None:
    inside = []
    for seed in range(5):
        # GIVEN 5 % of barometer samples and 3 % of RTK samples replaced by spikes
        f = make_flight(seed)
        rng = np.random.default_rng(1000 + seed)
        spikes_b = ~np.isnan(f.baro) & (rng.random(len(f.t)) < 0.05)
        spikes_r = ~np.isnan(f.rtk) & (rng.random(len(f.t)) < 0.03)
        dropped = Flight(**{**f.__dict__, "baro": f.baro.copy(), "rtk": f.rtk.copy()})
        dropped.baro[spikes_b] = np.nan
        dropped.rtk[spikes_r] = np.nan
        f.baro[spikes_b] += rng.choice([-1, 1], spikes_b.sum()) * rng.uniform(3, 10, spikes_b.sum())
        f.rtk[spikes_r] += rng.choice([-1, 1], spikes_r.sum()) * rng.uniform(0.5, 2, spikes_r.sum())
        gated = fly(AltitudeEkf(), f)
        z, std = arrays(gated)
        # THEN every spike is rejected: the estimate is the one without those samples at all
        np.testing.assert_allclose(z, arrays(fly(AltitudeEkf(), dropped))[0], rtol=0, atol=1e-12)
        assert all(all(o.health.values()) for o in gated)
        m = f.t >= 2.0
        assert np.all(np.abs(z - f.z)[m] <= 4 * std[m])
        inside.append(np.mean(np.abs(z - f.z)[m] <= 3 * std[m]))
        # AND without the gate the spikes pull the estimate several times farther
        zu, _ = arrays(fly(AltitudeEkf(EkfConfig(gate_sigma=100.0)), f))
        assert np.max(np.abs(zu - f.z)[m]) > 4 * np.max(np.abs(z - f.z)[m])
    assert np.mean(inside) >= 0.95


def test_spoofed_baro_drift_is_declared_faulty_and_readmitted() -> None:
    # GIVEN the barometer walking away at 1 m/s between 8 and 14 s while RTK is healthy
    f = make_flight(5, duration_s=25.0)
    spoof = (f.t >= 8.0) & (f.t < 14.0)
    f.baro[spoof] += (f.t[spoof] - 8.0) * 1.0
    out = fly(AltitudeEkf(), f)
    z, std = arrays(out)
    baro_ok = np.array([o.health["baro"] for o in out])
    m = f.t >= 2.0
    # THEN the estimate stays with the truth, the barometer is declared faulty, then healthy again
    assert_in_band((z - f.z)[m], std[m])
    assert not baro_ok[np.searchsorted(f.t, 13.0)]
    assert baro_ok[np.searchsorted(f.t, 7.9)] and baro_ok[-1]
    assert all(o.source == "rtk" for o in out[np.searchsorted(f.t, 1.0) :])


def test_only_source_left_resets_the_height_to_it() -> None:
    # GIVEN only the barometer, which jumps 5 m at 8 s and stays there
    f = make_flight(6, rtk=False, profile=lambda t: (np.full_like(t, 3.0), 0 * t, 0 * t))
    f.baro[f.t >= 8.0] += 5.0
    cfg = EkfConfig()
    out = fly(AltitudeEkf(cfg), f)
    z, _ = arrays(out)
    i_fault = np.searchsorted(f.t, 8.0 + cfg.fault_after_s + 0.1)
    i_end = len(f.t) - 1
    # THEN it is first rejected (held near the truth, declared faulty) ...
    assert not out[i_fault].health["baro"]
    assert abs(z[i_fault] - 3.0) < 0.3
    # ... and after reset_after_s the estimate follows it, healthy again (PX4's behaviour)
    assert out[i_end].health["baro"]
    assert abs(z[i_end] - 8.0) < 0.3


# --- reference switching ---------------------------------------------------------------------------


def test_reference_switches_ultrasonic_rtk_baro_and_back() -> None:
    # GIVEN a flight from 0.5 m up to 6 m and back, RTK lost (jammed) from 14 to 18 s
    prof = smooth_profile([(0, 0.5), (4, 0.5), (9, 6.0), (20, 6.0), (25, 0.5), (30, 0.5)])
    f = make_flight(8, duration_s=30.0, profile=prof, ultrasonic=True)
    f.rtk[(f.t >= 14.0) & (f.t < 18.0)] = np.nan
    out = fly(AltitudeEkf(), f)
    z, std = arrays(out)

    def source(t: float) -> str:
        return out[np.searchsorted(f.t, t)].source

    # THEN the reference is ultrasonic near the ground, RTK up high, the barometer without RTK
    sources = [source(t) for t in (3.0, 12.0, 16.0, 19.5, 28.0)]
    assert sources == ["ultrasonic", "rtk", "baro", "rtk", "ultrasonic"]
    m = f.t >= 2.0
    assert_in_band((z - f.z)[m], std[m])


def test_gnss_fallback_is_below_baro_in_priority() -> None:
    f = make_flight(9, duration_s=6.0)
    # m-level GNSS heights with a small white error: a real receiver's height is never bit-identical from one
    # epoch to the next, and readings that are get isolated as stuck (uavctl/estimation/fdi.py)
    noise = 0.01 * np.random.default_rng(9).standard_normal(len(f.t))
    f.gnss = np.where(~np.isnan(f.rtk), f.z + noise, np.nan)
    f.rtk[:] = np.nan
    out = fly(AltitudeEkf(), f)
    assert out[-1].source == "baro"
    f.baro[:] = np.nan
    assert fly(AltitudeEkf(), f)[-1].source == "gnss"


# --- the paper's Fig. 7 claim: lag of the EKF against the complementary filter ---------------------


def _hover_noise(est, seeds: range) -> float:
    """Std of the height error in hover (after 3 s), mean over seeds: the output noise level."""
    vals = []
    for seed in seeds:
        f = make_flight(seed, duration_s=15.0, rtk=False, profile=lambda t: (np.ones_like(t), 0 * t, 0 * t))
        z, _ = arrays(fly(est, f))
        e = (z - f.z)[f.t >= 3.0]
        vals.append(np.std(e))
    return float(np.mean(vals))


def _ramp_lag(est, seeds: range) -> float:
    """The lag: the shift τ minimising the RMS of z_est(t) − z_true(t − τ) over a 1 m/s climb."""
    prof = smooth_profile([(0, 1.0), (5, 1.0), (10, 6.0), (15, 6.0)], blend_s=0.5)
    lags = np.arange(-0.3, 1.5, DT)
    cost = np.zeros_like(lags)
    for seed in seeds:
        f = make_flight(seed, duration_s=15.0, rtk=False, profile=prof)
        z, _ = arrays(fly(est, f))
        w = (f.t >= 4.0) & (f.t <= 12.0)
        for i, lag in enumerate(lags):
            cost[i] += np.mean((z[w] - np.interp(f.t[w] - lag, f.t, f.z)) ** 2)
    return float(lags[np.argmin(cost)])


def test_lag_of_ekf_and_complementary_filter_at_equal_noise() -> None:
    seeds = range(4)
    ekf_noise = _hover_noise(AltitudeEkf(), seeds)
    # GIVEN the complementary filter's τ chosen so its hover height noise matches the EKF's
    lo, hi = 0.3, 20.0
    for _ in range(12):
        tau = math.sqrt(lo * hi)
        if _hover_noise(ComplementaryFilter(ComplementaryConfig(tau_s=tau)), seeds) > ekf_noise:
            lo = tau
        else:
            hi = tau
    cf = ComplementaryFilter(ComplementaryConfig(tau_s=tau))
    assert _hover_noise(cf, seeds) == pytest.approx(ekf_noise, rel=0.1)
    # WHEN both follow a 1 m/s climb on barometer + accelerometer
    lag_ekf = _ramp_lag(AltitudeEkf(), seeds)
    lag_cf = _ramp_lag(cf, seeds)
    lag_cf_default = _ramp_lag(ComplementaryFilter(), seeds)
    # THEN (measured) both are accelerometer-aided and lag by no more than a few steps; the EKF
    # does not lag more than the complementary filter. The paper's large CF phase delay is not
    # reproduced by the third-order (accelerometer-aided) filter.
    assert abs(lag_ekf) <= 0.05
    assert abs(lag_cf) <= 0.05 and abs(lag_cf_default) <= 0.05
    assert lag_ekf <= lag_cf + 2 * DT


# --- mechanics -------------------------------------------------------------------------------------


def test_scalar_update_equals_filterpy_update() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal(size=(6, 6))
    p = a @ a.T + np.eye(6)
    x = rng.normal(size=(6, 1))
    h = np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    ours = AltitudeFilter()
    ref = ExtendedKalmanFilter(dim_x=6, dim_z=1)
    for f in (ours, ref):
        f.x, f.P = x.copy(), p.copy()
    ours.update_scalar(0.7, h, 0.09)
    ref.update(np.array([[0.7]]), lambda _x: h, lambda s: h @ s, R=0.09)
    np.testing.assert_allclose(ours.x, ref.x, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ours.P, ref.P, rtol=1e-10, atol=1e-14)


def test_fma_rounds_once() -> None:
    # (1 + u)(1 − u) − 1 = −u² exactly, which a separate multiply would round to 0
    u = 2.0**-30
    assert fma(1.0 + u, 1.0 - u, -1.0) == -(u * u)
    assert fma(0.0, -1.0, 0.0) == 0.0 and math.copysign(1.0, fma(-0.0, 1.0, -0.0)) == -1.0


def test_kernels_reproduce_numpy_products() -> None:
    # GIVEN a random covariance: the kernels' products equal numpy's (OpenBLAS's) bit for bit
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(6, 6)), rng.normal(size=(6, 6))
    out = np.empty((6, 6))
    _matmul(a, b, out)
    assert out.tobytes() == (a @ b).tobytes()
    kf = AltitudeFilter()
    kf.x, kf.P = rng.normal(size=(6, 1)), a @ a.T + np.eye(6)
    kf.set_dt(0.01, b @ b.T)
    x, p = kf.x.copy(), kf.P.copy()
    kf.predict()
    assert kf.P.tobytes() == (np.dot(kf.F, p).dot(kf.F.T) + kf.Q).tobytes()
    assert kf.x.item(0) == x.item(0) + x.item(1) * 0.01 + x.item(2) * (0.5 * 0.01 * 0.01)


_JIT_SCRIPT = """
import numpy as np
from uavctl.estimation import AltitudeEkf
from uavctl.messages import HeightSample
rng = np.random.default_rng(4)
ekf = AltitudeEkf()
ekf.reset(1.0)
for k in range(150):
    t = k * 0.01
    hs = [HeightSample(t, "baro", 1.0 + 0.3 * rng.normal(), 0.3)]
    if k % 10 == 0:
        hs.append(HeightSample(t - 0.11, "rtk", 1.0 + 0.02 * rng.normal(), 0.02))
    ekf.step(t, 0.05 * rng.normal(), hs)
print(ekf.state.tobytes().hex(), ekf.covariance.tobytes().hex())
"""


def test_compiled_kernels_equal_interpreted() -> None:
    # GIVEN alignment, baro and delayed RTK updates: numba's kernels and NUMBA_DISABLE_JIT=1 agree exactly
    compiled, interpreted = compiled_and_interpreted(_JIT_SCRIPT)
    assert compiled == interpreted


def test_prediction_is_constant_acceleration_kinematics() -> None:
    kf = AltitudeFilter()
    kf.x = np.array([[2.0], [1.0], [0.5], [0.1], [0.0], [0.2]])
    kf.set_dt(0.1, np.zeros((6, 6)))
    kf.predict()
    np.testing.assert_allclose(kf.x[:, 0], [2.0 + 0.1 + 0.5 * 0.5 * 0.01, 1.05, 0.5, 0.1, 0.0, 0.2])


def test_unobservable_biases_keep_their_variance_bounded() -> None:
    # GIVEN the barometer alone for a minute: b1 cannot be told from z, b2 is never measured
    f = make_flight(10, duration_s=60.0, rtk=False, profile=lambda t: (np.ones_like(t), 0 * t, 0 * t))
    ekf = AltitudeEkf()
    fly(ekf, f)
    p = ekf.covariance
    # THEN neither variance grows past its prior (no random walk while unobservable)
    assert p[3, 3] <= CFG.init_baro_bias_std_m**2
    assert p[4, 4] == pytest.approx(CFG.init_vel_bias_std_mps**2)
    # AND the accelerometer bias is learnt (its std well below its prior)
    assert math.sqrt(p[5, 5]) < CFG.init_accel_bias_std_mps2 / 5


def test_config_errors_name_the_field() -> None:
    with pytest.raises(ValidationError, match="gate_sigma"):
        EkfConfig(gate_sigma=-1.0)
    with pytest.raises(ValidationError, match=r"reference\.source_timeout_s"):
        EkfConfig.model_validate({"reference": {"source_timeout_s": 0}})
    with pytest.raises(ValidationError, match="jerk_psd"):
        EkfConfig.model_validate({"jerk_psd": "1"})


def test_factory_builds_each_kind_and_rejects_others() -> None:
    for kind in ("ekf", "complementary", "raw"):
        est = make_altitude_estimator(kind)
        assert est.kind == kind
        assert est.estimate().z_m == 0.0
    with pytest.raises(ValueError, match="allowed: ekf, complementary, raw"):
        make_altitude_estimator("kalman")
    with pytest.raises(TypeError, match="EkfConfig"):
        make_altitude_estimator("ekf", ComplementaryConfig())
    cfg = SimpleNamespace(ekf=EkfConfig(gate_sigma=3.0), complementary=ComplementaryConfig(tau_s=2.0))
    all3 = make_altitude_estimators(cfg, 4.0)
    assert sorted(all3) == ["complementary", "ekf", "raw"]
    assert all(e.estimate().z_m == 4.0 for e in all3.values())
    assert all3["ekf"].config.gate_sigma == 3.0 and all3["complementary"].config.tau_s == 2.0


# --- height observations ---------------------------------------------------------------------------


def test_range_to_height_over_flat_ground() -> None:
    # GIVEN the model's sonar 6 cm below the body origin, the body 1.5 m up, tilted
    site_z, z_true = -0.06, 1.5
    for roll, pitch in [(0.0, 0.0), (0.2, -0.1), (-0.3, 0.25)]:
        cc = math.cos(roll) * math.cos(pitch)
        rng_m = (z_true + site_z * cc) / cc  # the site is at z + site_z·cosφcosθ; the ray slants by 1/cc
        h = RangeToHeight(site_z)(RangeSample(0.0, rng_m), np.array([roll, pitch, 0.7]))
        assert h.source == "ultrasonic"
        assert h.z_m == pytest.approx(z_true, abs=1e-12)
        assert h.sigma_m == pytest.approx((0.01 + 0.01 * rng_m) * cc)


def test_gnss_and_baro_observations() -> None:
    pos = np.array([1.0, 2.0, 3.5])
    assert from_gnss(GnssSample(1.0, pos, "rtk_fixed", 0.01, 0.02)) == HeightSample(1.0, "rtk", 3.5, 0.02)
    assert from_gnss(GnssSample(1.0, pos, "gnss", 1.0, 1.5)) == HeightSample(1.0, "gnss", 3.5, 1.5)
    assert from_gnss(GnssSample(1.0, pos, "none", 9.0, 9.0)) is None
    assert from_baro(BaroSample(2.0, 4.2)) == HeightSample(2.0, "baro", 4.2, 0.3)


def test_reference_priority_timeout_and_ultrasonic_ceiling() -> None:
    sel = ReferenceSelector(ReferenceConfig())
    for s in (HeightSample(0.0, "baro", 2.0, 0.3), HeightSample(0.0, "rtk", 2.0, 0.02)):
        sel.note(s)
    assert sel.active(0.1) == "rtk"
    assert sel.active(0.1, {"ultrasonic": True, "rtk": False, "baro": True, "gnss": True}) == "baro"
    sel.note(HeightSample(0.2, "ultrasonic", 2.0, 0.03))
    assert sel.active(0.2) == "ultrasonic"
    sel.note(HeightSample(0.3, "ultrasonic", 3.6, 0.05))  # above the 3.5 m ceiling
    assert sel.active(0.3) == "rtk"
    assert sel.active(0.55) == "none"  # every source older than the 0.5 s timeout


# --- bad vertical accelerometer (PX4's bad_acc_vertical) -------------------------------------------


def _hover(seed: int, baro: bool) -> Flight:
    return make_flight(seed, duration_s=16.0, profile=lambda t: (np.full_like(t, 2.0), 0 * t, 0 * t), baro=baro)


def test_accel_bias_step_flags_accel_and_keeps_rtk() -> None:
    # GIVEN hover on RTK (10 Hz, 2 cm) and the accelerometer only; its bias steps by 0.4 m/s^2 at 6 s
    for seed in range(3):
        f = _hover(seed, baro=False)
        t0 = 6.0
        f.acc[f.t >= t0] += 0.4
        ekf = AltitudeEkf()
        ekf.reset(2.0)
        out, b3 = [], []
        for k in range(len(f.t)):
            out.append(ekf.step(float(f.t[k]), float(f.acc[k]), heights_at(f, k)))
            b3.append(ekf.state[5])
        z, std = arrays(out)
        err = np.abs(z - f.z)
        accel_ok = np.array([o.health["accel"] for o in out])
        after = f.t >= t0 + 2.5
        # THEN the accelerometer is flagged bad within 2 s, the RTK is never declared faulty
        assert accel_ok[f.t < t0].all()
        assert not accel_ok[(f.t >= t0) & (f.t < t0 + 2.0)].all()
        assert all(o.health["rtk"] for o in out)
        # AND the height error stays bounded (without the check it grows past 10 m: the RTK is
        # declared faulty and the biased accelerometer is integrated) and is back inside its band
        assert err.max() < 0.5
        assert err[after].max() < 0.1
        assert np.all(err[after] <= 4 * std[after])
        # AND b3 has taken the step (the truth's bias is acc − az; here az = 0)
        b3_true = np.mean(f.acc[(f.t >= t0) & (f.t < t0 + 1.0)])
        assert abs(np.mean(np.array(b3)[f.t >= t0 + 5.0]) - b3_true) < 0.05
        assert accel_ok[-1]


@pytest.mark.parametrize("fault", ["jump", "ramp"])
def test_faulty_rtk_is_not_blamed_on_a_good_accelerometer(fault: str) -> None:
    # GIVEN hover with RTK, barometer and a fault-free accelerometer; the RTK jumps 0.5 m or walks
    # away at 0.3 m/s from 6 s
    f = _hover(4, baro=True)
    bad = ~np.isnan(f.rtk) & (f.t >= 6.0)
    f.rtk[bad] += 0.5 if fault == "jump" else 0.3 * (f.t[bad] - 6.0)
    out = fly(AltitudeEkf(), f)
    z, std = arrays(out)
    # THEN the accelerometer is never flagged, the RTK is declared faulty, the estimate stays true
    assert all(o.health["accel"] for o in out)
    assert not out[-1].health["rtk"]
    m = f.t >= 2.0
    assert np.abs(z - f.z)[m].max() < 0.3
    assert_in_band((z - f.z)[m], std[m])


def test_late_rtk_samples_are_compared_with_the_height_when_they_were_taken() -> None:
    """RTK arrives 0.11 s late: on a 2 m/s climb a sample taken as current would read 0.22 m low."""
    rng = np.random.default_rng(3)
    ekf = AltitudeEkf()
    ekf.reset(1.0)
    dt, latency = 0.01, 0.11
    errors, healthy = [], []
    for k in range(1000):
        t = k * dt
        acc = 2.0 if 2.0 <= t < 3.0 else (-2.0 if 6.0 <= t < 7.0 else 0.0)  # up to 2 m/s and back

        def z_at(time: float) -> float:
            up = min(max(time - 2.0, 0.0), 1.0)
            down = min(max(time - 6.0, 0.0), 1.0)
            cruise = min(max(time - 3.0, 0.0), 3.0)
            return 1.0 + up * up + 2.0 * cruise + (2.0 * down - down * down if time > 6.0 else 0.0)

        heights = []
        if k % 10 == 0 and t >= latency:
            taken = t - latency
            heights.append(HeightSample(taken, "rtk", z_at(taken) + rng.normal(0.0, 0.02), 0.02))
        est = ekf.step(t, acc + rng.normal(0.0, 0.04), heights)
        errors.append(abs(est.z_m - z_at(t)))
        healthy.append(est.health["rtk"])
    assert all(healthy)
    assert max(errors[100:]) < 0.1


def test_a_late_rtk_taking_over_as_reference_in_a_climb_keeps_the_variance() -> None:
    """At a 2 m/s climb the ultrasonic hands the reference to RTK (above 3.5 m). RTK arrives 0.11 s late;
    measured against the height when it was taken, it agrees with the filter, so its takeover must not
    grow the height variance (compared with the height now, it would read 0.22 m low)."""
    rng = np.random.default_rng(4)
    ekf = AltitudeEkf()
    ekf.reset(1.0)
    latency = 0.11

    def z_at(time: float) -> float:  # hover at 1 m to 2 s, 2 m/s² for 1 s, then climb at 2 m/s
        up = min(max(time - 2.0, 0.0), 1.0)
        return 1.0 + up * up + 2.0 * max(time - 3.0, 0.0)

    sources, std = [], []
    for k in range(500):
        t = k * DT
        heights = []
        if k % 5 == 0 and z_at(t) < 4.0:
            z = z_at(t)
            heights.append(HeightSample(t, "ultrasonic", z + rng.normal(0.0, 0.01 + 0.01 * z), 0.01 + 0.01 * z))
        if k % 10 == 0 and t >= latency:
            heights.append(HeightSample(t - latency, "rtk", z_at(t - latency) + rng.normal(0.0, 0.02), 0.02))
        est = ekf.step(t, (2.0 if 2.0 <= t < 3.0 else 0.0) + rng.normal(0.0, 0.04), heights)
        sources.append(est.source)
        std.append(est.z_std_m)
    switch = sources.index("rtk")
    assert sources[switch - 1] == "ultrasonic" and z_at(switch * DT) > 3.4
    assert max(std[switch : switch + 20]) <= 1.1 * std[switch - 1]
