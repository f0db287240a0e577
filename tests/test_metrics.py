"""Metrics on synthetic FlightLogs whose answers are known (second-order step responses, delays, noise)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from kernel_check import compiled_and_interpreted

from uavctl.flightlog import FlightLog, Step, Window
from uavctl.metrics import (
    REST_HEIGHT_M,
    _lag_correlations,
    crossing_time,
    flight_metrics,
    lag_by_xcorr,
    nees_mean,
    step_response,
)

HZ = 100
ZETA, WN = 0.5, 8.0  # second-order test plant: 16.3% overshoot
OVERSHOOT_PCT = 100.0 * math.exp(-ZETA * math.pi / math.sqrt(1.0 - ZETA**2))


def unit_step(tau: np.ndarray) -> np.ndarray:
    """Unit step response of ω²/(s² + 2ζωs + ω²), zero before the step (tau < 0)."""
    wd = WN * math.sqrt(1.0 - ZETA**2)
    phi = math.acos(ZETA)
    y = 1.0 - np.exp(-ZETA * WN * tau) * np.sin(wd * tau + phi) / math.sqrt(1.0 - ZETA**2)
    return np.where(tau >= 0.0, y, 0.0)


def dense_reference() -> tuple[float, float]:
    """10-90% rise time and 2% settling time of `unit_step`, by brute force on a 10 µs grid."""
    tau = np.arange(0.0, 5.0, 1e-5)
    y = unit_step(tau)
    rise = tau[np.argmax(y >= 0.9)] - tau[np.argmax(y >= 0.1)]
    settle = tau[np.flatnonzero(np.abs(y - 1.0) > 0.02)[-1] + 1]
    return float(rise), float(settle)


def make_log(duration_s: float = 20.0, rows: int | None = None) -> FlightLog:
    """A level hover at 1 m with every column filled, `duration_s` long (buffer of `rows` rows)."""
    n = round(duration_s * HZ)
    meta = {"scenario": "synthetic", "controller": "adrc", "estimator": "ekf", "seed": 0, "log_hz": HZ}
    log = FlightLog.allocate(rows or n, ("baro", "rtk"), **meta)
    s = log.series
    t = np.arange(n) / HZ
    s["t_s"][:n] = t
    s["true_pos_w"][:n] = [0.0, 0.0, 1.0]
    s["true_vel_w"][:n] = 0.0
    s["true_euler"][:n] = 0.0
    s["true_quat"][:n] = [1.0, 0.0, 0.0, 0.0]
    s["sp_pos_w"][:n] = [0.0, 0.0, 1.0]
    s["sp_euler"][:n] = 0.0
    s["est_z"][:n] = 1.0
    s["est_z_std"][:n] = 0.05
    s["est_vz"][:n] = 0.0
    s["cmd_torque_b"][:n] = 0.0
    log.n = n
    return log


def attitude_step(log: FlightLog, axis: int, t_step: float, before_deg: float, after_deg: float) -> None:
    channel = ("roll", "pitch", "yaw")[axis]
    t = log.t_s
    b, a = math.radians(before_deg), math.radians(after_deg)
    log.series["true_euler"][: log.n, axis] = b + (a - b) * unit_step(t - t_step)
    log.series["sp_euler"][: log.n, axis] = np.where(t >= t_step, a, b)
    log.steps.append(Step(channel, t_step, b, a))


def test_second_order_step_matches_theory() -> None:
    # GIVEN a roll step 0 -> 10 deg at 1 s answered by a ζ = 0.5, ω = 8 rad/s second-order response
    log = make_log()
    attitude_step(log, 0, 1.0, 0.0, 10.0)
    rise, settle = dense_reference()
    # WHEN the metrics are computed
    roll = flight_metrics(log)["roll"]
    # THEN they match the analytic overshoot and the finely sampled rise and settling times
    assert roll["unit"] == "deg"
    assert roll["step"] == {"t_s": 1.0, "from": 0.0, "to": pytest.approx(10.0)}
    assert roll["overshoot_pct"] == pytest.approx(OVERSHOOT_PCT, abs=0.2)
    assert roll["rise_time_s"] == pytest.approx(rise, abs=2e-3)  # interpolated, better than the 10 ms rows
    assert roll["settling_time_s"] == pytest.approx(settle, abs=0.011)
    assert abs(roll["steady_state_error"]) < 1e-3
    assert roll["peak_error"] == pytest.approx(10.0)  # at the step instant
    # rms against the setpoint after the step: the integral of the error, sampled at 100 Hz
    t = log.t_s[log.t_s >= 1.0]
    expected_rms = 10.0 * math.sqrt(np.mean((1.0 - unit_step(t - 1.0)) ** 2))
    assert roll["rms_error"] == pytest.approx(expected_rms, rel=1e-9)
    # the other attitude channels have a setpoint but no step: no step response, zero error
    assert flight_metrics(log)["pitch"]["overshoot_pct"] is None
    assert flight_metrics(log)["pitch"]["rms_error"] == 0.0


def test_step_down_is_measured_in_its_direction() -> None:
    # GIVEN an altitude step down 2 m -> 1 m at 5 s
    log = make_log()
    t = log.t_s
    log.series["true_pos_w"][: log.n, 2] = 2.0 - unit_step(t - 5.0)
    log.series["sp_pos_w"][: log.n, 2] = np.where(t >= 5.0, 1.0, 2.0)
    log.steps.append(Step("altitude", 5.0, 2.0, 1.0))
    # WHEN / THEN the overshoot is the undershoot below 1 m, and that undershoot is altitude lost
    alt = flight_metrics(log)["altitude"]
    assert alt["overshoot_pct"] == pytest.approx(OVERSHOOT_PCT, abs=0.2)
    assert alt["rise_time_s"] == pytest.approx(dense_reference()[0], abs=2e-3)
    assert alt["max_altitude_loss_m"] == pytest.approx(OVERSHOOT_PCT / 100.0, abs=2e-3)


def test_each_step_is_evaluated_up_to_the_next_one() -> None:
    # GIVEN two pitch steps, 0 -> 5 deg at 1 s and 5 -> -5 deg at 6 s
    log = make_log()
    t = log.t_s
    pitch = np.radians(5.0) * unit_step(t - 1.0) - np.radians(10.0) * unit_step(t - 6.0)
    log.series["true_euler"][: log.n, 1] = pitch
    log.series["sp_euler"][: log.n, 1] = np.radians(np.where(t >= 6.0, -5.0, np.where(t >= 1.0, 5.0, 0.0)))
    log.steps += [Step("pitch", 1.0, 0.0, math.radians(5.0)), Step("pitch", 6.0, math.radians(5.0), -0.0873)]
    m = flight_metrics(log)["pitch"]
    # THEN the top level is the first step, and both steps show the same normalised response
    assert [s["t_s"] for s in m["steps"]] == [1.0, 6.0]
    assert m["overshoot_pct"] == m["steps"][0]["overshoot_pct"]
    for s in m["steps"]:
        assert s["overshoot_pct"] == pytest.approx(OVERSHOOT_PCT, abs=0.5)
        assert s["settling_time_s"] == pytest.approx(dense_reference()[1], abs=0.011)


def test_yaw_step_across_180_deg_takes_the_short_way() -> None:
    # GIVEN a yaw step 170 deg -> -170 deg (20 deg through ±180), logged wrapped as the plant reports it
    log = make_log()
    attitude_step(log, 2, 2.0, 170.0, 190.0)
    yaw = log.series["true_euler"][: log.n, 2]
    log.series["true_euler"][: log.n, 2] = np.arctan2(np.sin(yaw), np.cos(yaw))
    log.series["sp_euler"][: log.n, 2] = np.where(log.t_s >= 2.0, math.radians(-170.0), math.radians(170.0))
    log.steps[0] = Step("yaw", 2.0, math.radians(170.0), math.radians(-170.0))
    m = flight_metrics(log)["yaw"]
    assert m["overshoot_pct"] == pytest.approx(OVERSHOOT_PCT, abs=0.2)
    assert m["peak_error"] == pytest.approx(20.0)  # not 340
    # y_final is the mean over the post-settle window (from 1 s after the step), which holds the last of
    # this response's ringing (envelope 20°·e^(−ζω·t)/√(1 − ζ²), e^(−4) at 1 s): about 1e-3°
    assert abs(m["steady_state_error"]) < 3e-3


def test_unsettled_step_and_step_after_the_crash_are_none() -> None:
    # a response still creeping at the end has no settling time; a step with no rows has no metrics
    t = np.arange(0.0, 3.0, 0.01)
    r = step_response(t, 0.5 * t, 0.0, 0.0, 1.0)  # reaches 1 at 2 s and keeps going
    assert r["settling_time_s"] is None
    # measured against where it ends up (stepinfo), y_final the mean after the 1 s transient window;
    # passing y_final later is wander, not overshoot (the overshoot looks at the transient window only)
    post = t >= 1.0
    y_final = np.mean(0.5 * t[post])
    assert r["overshoot_pct"] == 0.0
    assert r["wander_peak"] == pytest.approx(0.5 * t[-1] - y_final)
    assert r["wander_rms"] == pytest.approx(np.sqrt(np.mean((0.5 * t[post] - y_final) ** 2)))
    assert step_response(t[:0], t[:0], 0.0, 0.0, 1.0) == dict.fromkeys(r)
    assert step_response(t, t, 0.0, 1.0, 1.0)["rise_time_s"] is None  # zero-size step


def test_bias_is_steady_state_error_not_overshoot() -> None:
    # a response that settles 20% beside the setpoint without passing its own final value
    t = np.arange(0.0, 5.0, 0.01)
    y = 1.2 * (1.0 - np.exp(-t / 0.2))
    r = step_response(t, y, 0.0, 0.0, 1.0)
    assert r["overshoot_pct"] == pytest.approx(0.0, abs=1e-6)  # the exponential is not quite flat at 5 s
    # y_final: the mean over the post-settle window (t >= 1 s), where the exponential's tail is left
    tail = 1.2 * np.mean(np.exp(-t[t >= 1.0] / 0.2))
    assert r["steady_state_error"] == pytest.approx(-0.2 + tail, abs=1e-9)
    # rise time of a first-order lag: tau·ln 9
    assert r["rise_time_s"] == pytest.approx(0.2 * np.log(9.0), abs=0.01)
    # a response that goes the wrong way gets no overshoot or rise time, only its error
    wrong = step_response(t, -y, 0.0, 0.0, 1.0)
    assert wrong["overshoot_pct"] is None and wrong["steady_state_error"] == pytest.approx(2.2 - tail, abs=1e-9)


def test_crossing_time_interpolates() -> None:
    t = np.array([0.0, 1.0, 2.0])
    assert crossing_time(t, np.array([0.0, 0.5, 1.0]), 0.75) == pytest.approx(1.5)
    assert crossing_time(t, np.array([0.0, 0.5, 1.0]), 1.5) is None


def test_window_errors_and_altitude_loss_ignore_the_take_off() -> None:
    # GIVEN a take-off from the ground to 1 m, then a 0.3 m sag during a barometer jamming window
    log = make_log(30.0)
    t = log.t_s
    z = REST_HEIGHT_M + (1.0 - REST_HEIGHT_M) * unit_step(t - 0.5)
    z -= 0.3 * np.exp(-(((t - 15.0) / 0.5) ** 2))
    log.series["true_pos_w"][: log.n, 2] = z
    log.windows.append(Window("dropout", "baro", 14.0, 16.0))
    log.windows.append(Window("noise", "rtk", 40.0, 45.0))  # after the end of the log
    m = flight_metrics(log)
    alt = m["altitude"]
    # THEN the loss is the sag, not the climb (which starts 0.89 m below the setpoint)
    assert alt["max_altitude_loss_m"] == pytest.approx(0.3, abs=1e-3)
    assert alt["peak_error"] == pytest.approx(1.0 - REST_HEIGHT_M)  # no step: error counts from t = 0
    w, late = alt["windows"]
    assert (w["kind"], w["target"], w["start_s"], w["end_s"]) == ("dropout", "baro", 14.0, 16.0)
    assert w["peak_error"] == pytest.approx(0.3, abs=1e-3)
    assert w["max_altitude_loss_m"] == pytest.approx(0.3, abs=1e-3)
    inside = (t >= 14.0) & (t < 16.0)
    assert w["rms_error"] == pytest.approx(float(np.sqrt(np.mean((1.0 - z[inside]) ** 2))))
    assert late["rms_error"] is None and late["max_altitude_loss_m"] is None
    # the time in the air excludes the first 0.5 s on the ground and the start of the climb
    assert 29.4 < m["flight"]["time_in_air_s"] < 29.5
    json.dumps(m, allow_nan=False)


def test_estimate_error_lag_nees_and_measurements_skip_nan_rows() -> None:
    # GIVEN true z oscillating, an estimate delayed by 0.15 s with 2 cm noise and a stated σ of 2 cm
    rng = np.random.default_rng(1)
    log = make_log(30.0)
    t = log.t_s
    z = 1.0 + 0.3 * np.sin(2 * np.pi * 0.2 * t) + 0.1 * np.sin(2 * np.pi * 0.53 * t)
    log.series["true_pos_w"][: log.n, 2] = z
    delayed = np.interp(t - 0.15, t, z)
    noise = rng.normal(0.0, 0.02, log.n)
    log.series["est_z"][: log.n] = delayed + noise
    log.series["est_z_std"][: log.n] = 0.02
    log.series["height_complementary"][: log.n] = np.interp(t - 0.4, t, z)
    # barometer every 2nd row with 0.3 m noise, NaN elsewhere
    baro = np.full(log.n, np.nan)
    baro[::2] = z[::2] + rng.normal(0.0, 0.3, baro[::2].size)
    log.series["meas_baro_z"][: log.n] = baro
    est = flight_metrics(log)["estimate"]
    # THEN the lag is found, NEES ~ 1 is spoiled only by the lag, the baro error is its noise
    assert est["height_lag_s"] == pytest.approx(0.15, abs=0.01)
    assert est["estimators"]["complementary"]["lag_s"] == pytest.approx(0.4, abs=0.01)
    assert set(est["estimators"]) == {"complementary"}  # ekf and raw columns are empty
    assert set(est["measurements"]) == {"baro"}
    assert est["measurements"]["baro"]["samples"] == (log.n + 1) // 2
    assert est["measurements"]["baro"]["rms_error_m"] == pytest.approx(0.3, rel=0.05)
    err = delayed + noise - z
    assert est["height_rms_error_m"] == pytest.approx(float(np.sqrt(np.mean(err**2))))
    assert est["height_peak_error_m"] == pytest.approx(float(np.max(np.abs(err))))
    assert est["nees_mean"] == pytest.approx(float(np.mean((err / 0.02) ** 2)))


def test_lag_is_none_without_common_motion() -> None:
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 20.0, 0.01)
    still = np.ones_like(t)
    assert lag_by_xcorr(t, still, still + rng.normal(0.0, 0.01, t.size)) is None
    assert lag_by_xcorr(t[:5], t[:5], t[:5]) is None


def test_the_lag_kernel_is_the_pearson_correlation_at_each_lag() -> None:
    """The compiled lag search gives each lag's correlation over the overlap, as numpy computes it."""
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=300).cumsum(), rng.normal(size=300).cumsum()
    max_lag = 40
    corr = np.empty(2 * max_lag + 1)
    _lag_correlations(a, b, max_lag, corr)
    for i, lag in enumerate(range(-max_lag, max_lag + 1)):
        x = a[max(0, -lag) : a.size - max(0, lag)]
        y = b[max(0, lag) : b.size - max(0, -lag)]
        assert corr[i] == pytest.approx(np.corrcoef(x, y)[0, 1], rel=1e-12, abs=1e-14)
    flat = np.ones(50)
    _lag_correlations(flat, a[:50], 3, corr[:7])
    assert np.isnan(corr[:7]).all()  # no variance: no correlation


_LAG_RUN = """
import numpy as np
from uavctl.metrics import _lag_correlations
rng = np.random.default_rng(9)
a, b = rng.normal(size=500).cumsum(), rng.normal(size=500).cumsum()
corr = np.empty(121)
_lag_correlations(a, b, 60, corr)
print(corr.tobytes().hex())
"""


def test_the_lag_kernel_compiled_and_interpreted_agree() -> None:
    compiled, interpreted = compiled_and_interpreted(_LAG_RUN)
    assert compiled == interpreted


def test_nees_of_a_consistent_and_an_overconfident_estimate() -> None:
    rng = np.random.default_rng(3)
    e = rng.normal(0.0, 0.1, 4000)
    assert nees_mean(e, np.full(e.size, 0.1)) == pytest.approx(1.0, abs=0.1)
    assert nees_mean(e, np.full(e.size, 0.05)) == pytest.approx(4.0, abs=0.4)
    assert nees_mean(e, np.zeros(e.size)) is None


def test_control_effort_and_jitter() -> None:
    # GIVEN τx = 0.1 sin(2πt), τy = 0, τz = 0.02 constant over 10 s
    log = make_log(10.0)
    t = log.t_s
    log.series["cmd_torque_b"][: log.n, 0] = 0.1 * np.sin(2 * np.pi * t)
    log.series["cmd_torque_b"][: log.n, 2] = 0.02
    m = flight_metrics(log)
    # THEN effort = mean square (A²/2 for the sine), jitter = total variation per second (4·A·f for the sine)
    assert m["control_effort"]["x"] == pytest.approx(0.005, rel=1e-3)
    assert m["control_effort"]["z"] == pytest.approx(4e-4)
    assert m["control_effort"]["sum"] == pytest.approx(0.005 + 4e-4, rel=1e-3)
    assert m["jitter"]["x"] == pytest.approx(0.4, rel=1e-2)
    assert m["jitter"]["y"] == 0.0 and m["jitter"]["z"] == 0.0


def test_crashed_flight_with_a_short_log() -> None:
    # GIVEN a 30 s buffer of which only 4 s were written (the flight crashed), with a step after the crash
    log = make_log(4.0, rows=30 * HZ)
    attitude_step(log, 0, 1.0, 0.0, 10.0)
    log.steps.append(Step("altitude", 10.0, 1.0, 2.0))
    log.outcome, log.outcome_time_s, log.outcome_cause = "crashed", 4.0, "tilt past the limit"
    m = flight_metrics(log)
    assert m["flight"]["duration_s"] == 4.0
    assert m["roll"]["overshoot_pct"] == pytest.approx(OVERSHOOT_PCT, abs=0.2)
    assert m["altitude"]["overshoot_pct"] is None and m["altitude"]["rms_error"] is None
    json.dumps(m, allow_nan=False)
    log.trim()
    assert flight_metrics(log) == m


def test_metrics_are_deterministic_and_survive_npz(tmp_path: Path) -> None:
    log = make_log()
    attitude_step(log, 1, 2.0, 0.0, -8.0)
    log.windows.append(Window("bias", "baro", 5.0, 8.0))
    path = tmp_path / "log.npz"
    log.save_npz(path)
    first = json.dumps(flight_metrics(log), allow_nan=False)
    assert json.dumps(flight_metrics(log), allow_nan=False) == first
    assert json.dumps(flight_metrics(FlightLog.load_npz(path)), allow_nan=False) == first


def test_time_in_the_air_counts_from_the_vehicles_own_rest_height() -> None:
    # GIVEN a vehicle that stands 0.3 m tall and hovers 0.1 m above that for the second half of the log
    log = make_log(10.0)
    t = log.t_s
    log.series["true_pos_w"][: log.n, 2] = np.where(t >= 5.0, 0.4, 0.3)
    # THEN with its own rest height it is in the air for 5 s; with quad_plus.xml's (0.112 m), the whole log
    log.rest_height_m = 0.3
    assert flight_metrics(log)["flight"]["time_in_air_s"] == pytest.approx(5.0, abs=0.02)
    log.rest_height_m = None  # a log written before the rest height was recorded
    assert flight_metrics(log)["flight"]["time_in_air_s"] == pytest.approx(log.n / log.log_hz)
