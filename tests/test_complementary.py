"""The baselines: the third-order complementary filter (AP_InertialNav) and the raw-data "estimator"."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from uavctl.estimation import ComplementaryConfig, ComplementaryFilter, RawHeight
from uavctl.messages import HeightSample

DT = 0.01


def baro(t: float, z: float) -> list[HeightSample]:
    return [HeightSample(t, "baro", z, 0.3)]


def test_gains_place_a_triple_pole_at_one_over_tau() -> None:
    # GIVEN a vehicle at rest whose reference height steps by 1 m at t = 0 (no alignment)
    tau = 2.0
    cf = ComplementaryFilter(ComplementaryConfig(tau_s=tau, align_s=0.0))
    cf.reset(0.0)
    t = np.arange(0, 12, DT)
    z = np.array([cf.step(float(tk), 0.0, baro(float(tk), 1.0)).z_m for tk in t])
    # THEN the error follows (s + 1/τ)³: e(t) = (1 − 2t/τ + t²/2τ²)·exp(−t/τ)
    # (k1 = 3/τ, k2 = 3/τ², k3 = 1/τ³; e(0) = 1, ė(0) = −k1, ë(0) = k1² − k2)
    e = (1 - 2 * t / tau + t**2 / (2 * tau**2)) * np.exp(-t / tau)
    np.testing.assert_allclose(1.0 - z, e, atol=0.01)


def test_tracks_a_climb_exactly_with_perfect_sensors() -> None:
    # GIVEN the true vertical acceleration (the mean over each step, as the flight loop averages the
    # IMU) and a noiseless barometer on a 5 m climb
    cf = ComplementaryFilter(ComplementaryConfig(align_s=0.0))
    cf.reset(1.0)
    t = np.arange(0, 15, DT)
    s = np.clip((t - 3.0) / 5.0, 0.0, 1.0)
    z = 1.0 + 5.0 * (s - np.sin(2 * np.pi * s) / (2 * np.pi))
    vz = 1.0 - np.cos(2 * np.pi * s)
    az = np.concatenate(([0.0], np.diff(vz) / DT))
    est = [
        cf.step(float(tk), float(a), baro(float(tk), float(zk))) for tk, a, zk in zip(t, az, z, strict=True)
    ]
    # THEN it follows with sub-millimetre error (low-pass baro + high-pass inertial = 1)
    assert np.max(np.abs(np.array([e.z_m for e in est]) - z)) < 0.001


def test_accelerometer_bias_is_integrated_out() -> None:
    # GIVEN a still vehicle whose accelerometer reads a 0.2 m/s² bias
    tau = 2.0
    cf = ComplementaryFilter(ComplementaryConfig(tau_s=tau, align_s=0.0))
    cf.reset(3.0)
    t = np.arange(0, 15 * tau, DT)
    est = [cf.step(float(tk), 0.2, baro(float(tk), 3.0)) for tk in t]
    # THEN the accelerometer correction converges to −bias and the height error vanishes
    assert est[-1].az_mps2 == pytest.approx(0.0, abs=1e-3)
    assert est[-1].z_m == pytest.approx(3.0, abs=1e-3)
    assert max(abs(e.z_m - 3.0) for e in est) > 0.05  # the bias did disturb it on the way


def test_at_rest_alignment_takes_out_the_accelerometer_bias_at_once() -> None:
    rng = np.random.default_rng(0)
    cf = ComplementaryFilter()  # align_s = 1 s
    cf.reset(0.0)
    t = np.arange(0, 6, DT)
    est = [
        cf.step(float(tk), 0.15 + rng.normal(0, 0.04), baro(float(tk), 2.0 + rng.normal(0, 0.3))) for tk in t
    ]
    z = np.array([e.z_m for e in est])
    # THEN from the end of the alignment on, the height stays near the truth (no bias transient)
    assert np.max(np.abs(z[t > 1.0] - 2.0)) < 0.2
    assert abs(est[-1].az_mps2) < 0.02


def test_follows_the_priority_source_and_reports_it() -> None:
    cf = ComplementaryFilter(ComplementaryConfig(align_s=0.0))
    cf.reset(1.0)
    both = [HeightSample(0.0, "rtk", 1.0, 0.02), HeightSample(0.0, "baro", 5.0, 0.3)]
    assert cf.step(0.0, 0.0, both).source == "rtk"
    for k in range(1, 300):  # RTK gone: after the timeout the barometer (biased +4 m) takes over
        est = cf.step(k * DT, 0.0, baro(k * DT, 5.0))
    assert est.source == "baro"
    assert est.z_m > 2.0
    assert math.isnan(est.z_std_m)


def test_config_errors_name_the_field() -> None:
    with pytest.raises(ValidationError, match="tau_s"):
        ComplementaryConfig(tau_s=0.0)


# --- raw data ---------------------------------------------------------------------------------------


def test_raw_takes_the_latest_priority_sample_and_differentiates_it() -> None:
    raw = RawHeight()
    raw.reset(0.0)
    e = raw.step(0.0, 0.3, [HeightSample(0.0, "baro", 5.0, 0.3), HeightSample(0.0, "rtk", 1.0, 0.02)])
    assert (e.z_m, e.source, e.az_mps2) == (1.0, "rtk", 0.3)
    e = raw.step(0.1, 0.0, [HeightSample(0.1, "rtk", 1.2, 0.02)])
    assert e.vz_mps == pytest.approx(2.0)
    assert e.vz_std_mps == pytest.approx(math.sqrt(2) * 0.02 / 0.1)
    e = raw.step(0.15, 0.0, [])  # nothing new: held
    assert e.z_m == 1.2
    e = raw.step(0.2, 0.0, [HeightSample(0.2, "ultrasonic", 1.25, 0.02), HeightSample(0.2, "rtk", 1.4, 0.02)])
    assert (e.z_m, e.source) == (1.25, "ultrasonic")
    e = raw.step(2.0, 0.0, [])  # every source timed out
    assert e.source == "none" and e.z_m == 1.25
