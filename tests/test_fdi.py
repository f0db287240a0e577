"""The FDI detectors (uavctl/estimation/fdi.py) on their own, and inside the altitude EKF on synthetic data."""

import math

import numpy as np
from kernel_check import compiled_and_interpreted

from uavctl.estimation.altitude_ekf import AltitudeEkf
from uavctl.estimation.fdi import (
    HEALTHY,
    ISOLATED,
    FdiConfig,
    HeightFdi,
    InertialConsistency,
    StuckDetector,
    WindowedNis,
    chi2_quantile,
)
from uavctl.messages import HeightSample
from uavctl.rng import stream


def test_chi2_quantile_matches_tables() -> None:
    # chi2(20) 99.9 % = 45.31, chi2(1) 97.5 % = 5.02 (tables); Wilson-Hilferty is within 2 % there
    assert math.isclose(chi2_quantile(20, 3.09), 45.31, rel_tol=0.02)
    assert math.isclose(chi2_quantile(1, 1.96), 5.02, rel_tol=0.05)


def test_stuck_detector_needs_time_samples_and_a_due_change() -> None:
    d = StuckDetector(stuck_s=0.5, min_samples=5, quantum_m=1e-4)
    verdicts = [d.update(0.1 * i, 3.0, 0.3, 0.0) for i in range(10)]
    assert verdicts[:5] == [False] * 5  # fewer than 0.5 s of identical readings
    assert all(verdicts[6:])
    assert not d.update(1.1, 3.01, 0.3, 0.0)  # a change beyond the quantum ends it
    # a noiseless sensor (sigma within the quantum) is stuck only if the inertial height moved meanwhile
    q = StuckDetector(stuck_s=0.5, min_samples=5, quantum_m=1e-4)
    assert not any(q.update(0.1 * i, 3.0, 1e-5, 0.0) for i in range(10))
    q = StuckDetector(stuck_s=0.5, min_samples=5, quantum_m=1e-4)
    assert any(q.update(0.1 * i, 3.0, 1e-5, 0.1 * i) for i in range(10))


def test_windowed_nis_flags_only_a_full_failing_window() -> None:
    w = WindowedNis(10)
    assert not any(w.update(1.0) for _ in range(10))
    assert not w.update(15.0)  # one outlier in a window of 10: sum 24 < chi2(10) 99.9 % = 29.6
    w = WindowedNis(10)
    for _ in range(10):
        w.update(1.0)
    assert [w.update(5.0) for _ in range(10)][-1]


def _fdi_run(spoof_rate: float, n_s: float = 12.0) -> HeightFdi:
    """Two sources at a hover, IMU exact: rtk (10 Hz, sigma 2 cm) walking at spoof_rate from 4 s, baro
    (50 Hz, sigma 0.3 m, bias 0.5 m) honest."""
    fdi = HeightFdi(FdiConfig(), ("ultrasonic", "rtk", "baro", "gnss"), timeout_s=0.5, baro_bias_rw=0.01)
    fdi.reset(5.0)
    rng = stream(7, "test_fdi")
    dt = 0.01
    for k in range(1, round(n_s / dt) + 1):
        t = k * dt
        fdi.consistency.propagate(dt, 0.0)
        if k % 2 == 0:
            fdi.observe(t, "baro", 5.5 + 0.3 * rng.standard_normal(), 0.3, 1.0)
        if k % 10 == 0:
            z = 5.0 + 0.02 * rng.standard_normal() + spoof_rate * max(t - 4.0, 0.0)
            fdi.observe(t, "rtk", z, 0.02, 1.0)
        fdi.after_step(t, 0.0, 0.02**2, 1e-4, False)
    return fdi


def test_the_source_that_departs_from_the_consensus_is_isolated_not_the_one_that_agrees() -> None:
    fdi = _fdi_run(spoof_rate=0.5)
    assert fdi.states["rtk"].code == ISOLATED
    assert "baro" in fdi.states["rtk"].reason
    assert fdi.states["baro"].code == HEALTHY


def test_no_isolation_without_a_fault() -> None:
    fdi = _fdi_run(spoof_rate=0.0)
    assert fdi.states["rtk"].code == HEALTHY and fdi.states["baro"].code == HEALTHY


def test_ekf_isolates_a_frozen_barometer_and_believes_the_ultrasonic() -> None:
    """Descent from 5 m (-0.5 m/s^2 for 1 s, then 0.5 m/s); the barometer freezes at 2 s; the ultrasonic comes
    into range at 4 m."""
    ekf = AltitudeEkf()
    ekf.reset(5.0)
    rng = stream(3, "test_fdi_ekf")
    dt = 0.01
    baro_frozen = None
    for k in range(0, 801):
        t = k * dt
        if t < 1.0:
            z_true, acc = 5.0, 0.0
        elif t < 2.0:
            z_true, acc = 5.0 - 0.25 * (t - 1.0) ** 2, -0.5
        else:
            z_true, acc = 4.75 - 0.5 * (t - 2.0), 0.0
        heights = []
        if k % 2 == 0:
            b = z_true + 0.3 * rng.standard_normal()
            if t >= 2.0:
                baro_frozen = b if baro_frozen is None else baro_frozen
                b = baro_frozen
            heights.append(HeightSample(t, "baro", b, 0.3))
        if k % 5 == 0 and z_true < 4.0:
            heights.append(HeightSample(t, "ultrasonic", z_true + 0.03 * rng.standard_normal(), 0.05))
        ekf.step(t, acc, heights)
    states = dict(zip(ekf.sensor_names, ekf.sensor_states, strict=True))
    assert states["baro"] == ISOLATED and states["ultrasonic"] == HEALTHY
    assert abs(ekf.estimate().z_m - (4.75 - 0.5 * 6.0)) < 0.2
    assert any(e.sensor == "baro" and e.reason == "stuck" for e in ekf.events)
    assert np.isfinite(ekf.estimate().z_std_m)


def _reference_median(window: list[float]) -> float:
    v = sorted(window)
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def test_the_smoothed_residual_is_the_median_pythons_sort_gives() -> None:
    # GIVEN residuals with many ties (and both zeros), a window that grows past its first capacity, then NaNs
    cfg = FdiConfig(smooth_s=0.5)
    con = InertialConsistency(cfg, ("rtk", "baro"), {})
    rng = np.random.default_rng(5)
    values = [-1.0, -0.0, 0.0, 0.5, 1.0]
    window: list[tuple[float, float]] = []
    for k in range(400):
        t = k * 0.01  # 100 Hz: 51 samples in the window, past the initial capacity of 32
        z = math.nan if k in (300, 301) else values[rng.integers(len(values))]
        con.observe("baro", t, z, 0.3, 1.0)
        window = [(ti, zi) for ti, zi in [*window, (t, z)] if not ti < t - cfg.smooth_s]
        expected = _reference_median([zi for _, zi in window])  # the IMU-only height stays 0
        got = con.track("baro")[0]
        # THEN it is Python's median bit for bit (the sign of a zero included; NaN where Python's sort gives it)
        assert np.float64(got).tobytes() == np.float64(expected).tobytes(), k
    assert con.seen == ["baro"] and con.t("baro") == 3.99


_FDI_SCRIPT = """
import math
from uavctl.estimation.fdi import FdiConfig, HeightFdi
from uavctl.rng import stream
fdi = HeightFdi(FdiConfig(), ("ultrasonic", "rtk", "baro", "gnss"), timeout_s=0.5, baro_bias_rw=0.01)
fdi.reset(5.0)
rng = stream(8, "test_fdi_kernels")
out = []
for k in range(1, 801):
    t = k * 0.01
    fdi.consistency.propagate(0.01, 0.01 * rng.standard_normal())
    if k % 2 == 0:
        z = math.nan if k == 500 else 5.5 + 0.3 * rng.standard_normal()
        fdi.observe(t, "baro", z, 0.3, float(rng.chisquare(1)))
    if k % 10 == 0:
        z = 5.0 + 0.02 * rng.standard_normal() + 0.5 * max(t - 4.0, 0.0)
        fdi.observe(t, "rtk", 7.0 if 6.0 < t < 7.0 else z, 0.02, math.nan if k == 100 else 1.0)
    if fdi.consistency.snapshot_due(t):
        fdi.after_step(t, 0.0, 0.02**2, 1e-4, False)
    out.append((fdi.states["rtk"].code, fdi.states["baro"].code, fdi.states["rtk"].reason))
con = fdi.consistency
print(out, con.rows.tobytes().hex(), con.snaps.tobytes().hex(), con.windows.tobytes().hex())
"""


def test_fdi_kernels_compiled_and_interpreted_agree() -> None:
    # a spoofed RTK that freezes for a second, a barometer with a NaN reading, and NaN and finite NIS values
    compiled, interpreted = compiled_and_interpreted(_FDI_SCRIPT)
    assert compiled == interpreted
