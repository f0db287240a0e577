"""Interference events: each kind inside its window only, clean ends, composition, own streams, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import TypeAdapter, ValidationError
from test_sensors import TRUTH, FakePlant, collect, key

from uavctl.config import RatesConfig, Strict
from uavctl.interference import InterferenceEvent
from uavctl.scenario import format_validation_error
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

EVENTS = TypeAdapter(list[InterferenceEvent])


class InterferenceList(Strict):
    """The scenario's `interference:` key alone."""

    interference: list[InterferenceEvent]


START, END = 1.0, 1.5  # s, the window used below
# every sensor exact (no noise, bias, drift, quantization or latency): an event's effect is all there is
EXACT = SensorsConfig(
    imu=ImuConfig(
        accel_noise_density=0.0,
        accel_turn_on_bias_sigma=0.0,
        accel_bias_random_walk=0.0,
        accel_lsb=0.0,
        gyro_noise_density=0.0,
        gyro_turn_on_bias_sigma=0.0,
        gyro_bias_random_walk=0.0,
        gyro_lsb=0.0,
    ),
    mag=MagConfig(noise_density=0.0, bias_random_walk=0.0),
    baro=BaroConfig(noise_pa=0.0, lsb_pa=0.0, drift_sigma_pa=0.0),
    rtk=RtkConfig(sigma_h_m=0.0, sigma_v_m=0.0, latency_s=0.0),
    ultrasonic=UltrasonicConfig(sigma_m=0.0, sigma_rel=0.0, latency_s=0.0),
)


def run(events: list[dict], config: SensorsConfig = EXACT, seconds: float = 2.0, seed: int = 0) -> dict:
    suite = SensorSuite(FakePlant(), config, RatesConfig(), EVENTS.validate_python(events), seed)
    return collect(suite, seconds, every=1)


def inside(t: float) -> bool:
    return START <= t + 1e-9 < END


def sample_times(rate_hz: int, seconds: float = 2.0) -> list[float]:
    return [i / rate_hz for i in range(round(seconds * rate_hz) + 1)]


Z = TRUTH["pos_w"][2]


# --- each kind --------------------------------------------------------------------------------------


def test_dropout_loses_exactly_the_samples_taken_in_the_window():
    got = run([{"kind": "dropout", "target": "baro", "start_s": START, "duration_s": END - START}])
    times = [s.t_s for s in got["baro"]]
    assert times == pytest.approx([t for t in sample_times(50) if not inside(t)])
    assert len(got["imu"]) == len(sample_times(500))  # other sensors untouched


def test_noise_scales_the_white_noise_inside_the_window_only():
    ev = [{"kind": "noise", "target": "accel", "factor": 5.0, "start_s": 0.0, "duration_s": 4.0}]
    got = run(ev, SensorsConfig(), seconds=8.0)
    imu = got["imu"]
    acc_in = np.array([s.accel_b[2] for s in imu if s.t_s < 4.0 - 1e-9])
    acc_out = np.array([s.accel_b[2] for s in imu if s.t_s >= 4.0 - 1e-9])
    gyr_in = np.array([s.gyro_b[2] for s in imu if s.t_s < 4.0 - 1e-9])
    cfg = ImuConfig()
    sigma = cfg.accel_noise_density * math.sqrt(500)
    tol = 4 / math.sqrt(2 * len(acc_in))  # relative standard error of a sample std, 4 times
    assert acc_in.std() == pytest.approx(5 * sigma, rel=tol + 0.02)  # + the bias walk over 4 s
    assert acc_out.std() == pytest.approx(sigma, rel=tol + 0.02)
    assert gyr_in.std() == pytest.approx(cfg.gyro_noise_density * math.sqrt(500), rel=tol + 0.05)


def test_bias_step_and_ramp_on_the_barometer():
    got = run([{"kind": "bias", "target": "baro", "step": 2.0, "ramp": -1.0, "start_s": START, "duration_s": 0.5}])
    for s in got["baro"]:
        expected = 2.0 - 1.0 * (s.t_s - START) if inside(s.t_s) else 0.0
        assert s.height_m - Z == pytest.approx(expected, abs=1e-6), s.t_s


def test_bias_vector_on_the_accelerometer_per_axis():
    got = run([{"kind": "bias", "target": "accel", "step": [0.5, -0.5, 1.0], "start_s": START, "duration_s": 0.5}])
    for s in got["imu"]:
        off = np.array([0.5, -0.5, 1.0]) if inside(s.t_s) else np.zeros(3)
        assert s.accel_b - np.array(TRUTH["specific_force_b"]) == pytest.approx(off, abs=1e-12)
        assert s.gyro_b == pytest.approx(np.array(TRUTH["gyro_b"]), abs=1e-12)


def test_stuck_gyro_repeats_its_last_value_while_the_accelerometer_goes_on():
    got = run([{"kind": "stuck", "target": "gyro", "start_s": START, "duration_s": 0.5}], SensorsConfig())
    imu = got["imu"]
    before = [s for s in imu if s.t_s < START - 1e-9][-1]
    during = [s for s in imu if inside(s.t_s)]
    after = [s for s in imu if s.t_s >= END - 1e-9]
    assert len(during) == 250
    assert all(np.array_equal(s.gyro_b, before.gyro_b) for s in during)
    sigma_a = ImuConfig().accel_noise_density * math.sqrt(500)
    assert np.std([s.accel_b[2] for s in during]) > 0.5 * sigma_a  # still noisy
    assert np.std([s.gyro_b[2] for s in after]) > 0.0  # released at the window's end
    assert not np.array_equal(after[0].gyro_b, before.gyro_b)


def test_outliers_are_spikes_of_the_given_size_with_the_given_probability():
    ev = [
        {
            "kind": "outliers",
            "target": "rtk",
            "probability": 0.3,
            "size": 2.0,
            "start_s": 0.0,
            "duration_s": 60.0,
        }
    ]
    got = run(ev, seconds=80.0)
    dev = np.array([s.pos_w for s in got["gnss"]]) - np.array(TRUTH["pos_w"])
    t = np.array([s.t_s for s in got["gnss"]])
    win = t < 60.0 - 1e-9
    assert set(np.round(np.abs(dev[win]), 9).ravel()) == {0.0, 2.0}
    hit = np.abs(dev[win]) > 1.0
    n = hit.size
    assert abs(hit.mean() - 0.3) < 4 * math.sqrt(0.3 * 0.7 / n)
    assert (dev[win] > 1.0).sum() == pytest.approx((dev[win] < -1.0).sum(), rel=0.25)  # both signs
    assert np.abs(dev[~win]).max() == 0.0


def test_spoof_walks_the_rtk_position_away_at_the_given_rate():
    rate = [1.0, -0.5, 0.2]
    got = run([{"kind": "spoof", "target": "rtk", "rate": rate, "start_s": START, "duration_s": 0.5}])
    for s in got["gnss"]:
        off = np.array(rate) * (s.t_s - START) if inside(s.t_s) else np.zeros(3)
        assert s.pos_w - np.array(TRUTH["pos_w"]) == pytest.approx(off, abs=1e-12)
        assert s.fix == "rtk_fixed"  # a spoofed receiver still claims its fix


def test_rtk_fix_loss_falls_back_to_meter_level_gnss_then_recovers():
    got = run([{"kind": "rtk_fix_loss", "start_s": START, "duration_s": 0.5}])
    cfg = EXACT.rtk
    for s in got["gnss"]:
        if inside(s.t_s):
            assert (s.fix, s.sigma_h_m, s.sigma_v_m) == ("gnss", cfg.gnss_sigma_h_m, cfg.gnss_sigma_v_m)
        else:
            assert (s.fix, s.sigma_v_m) == ("rtk_fixed", cfg.sigma_v_m)
            assert np.array_equal(s.pos_w, np.array(TRUTH["pos_w"]))
    err = np.array([s.pos_w for s in got["gnss"] if inside(s.t_s)]) - np.array(TRUTH["pos_w"])
    assert len(err) == 5 and np.abs(err).max() > 0.05  # m-level, not cm-level


def test_rtk_fix_loss_mode_none_gives_nothing():
    got = run([{"kind": "rtk_fix_loss", "mode": "none", "start_s": START, "duration_s": 0.5}])
    assert [s.t_s for s in got["gnss"]] == pytest.approx([t for t in sample_times(10) if not inside(t)])


def test_rtk_fix_loss_mode_none_gives_nothing_even_while_stuck():
    # a stuck rtk holds its last value; a lost fix still loses the sample (it must not re-send the hold)
    got = run(
        [
            {"kind": "stuck", "target": "rtk", "start_s": START - 0.2, "duration_s": 0.7},
            {"kind": "rtk_fix_loss", "mode": "none", "start_s": START, "duration_s": 0.5},
        ]
    )
    assert [s.t_s for s in got["gnss"]] == pytest.approx([t for t in sample_times(10) if not inside(t)])


def test_delay_adds_latency_and_never_delivers_out_of_order():
    extra = 0.1
    suite = SensorSuite(
        FakePlant(),
        EXACT,
        RatesConfig(),
        EVENTS.validate_python(
            [{"kind": "delay", "target": "baro", "extra_s": extra, "start_s": START, "duration_s": 0.5}]
        ),
        0,
    )
    arrivals = []
    for k in range(0, 2001):
        m = suite.poll(k)
        if m.baro is not None:
            arrivals.append((k / 1000, m.baro.t_s))
    times = [t for _, t in arrivals]
    assert times == sorted(times)
    for arrived, taken in arrivals:
        expected = extra if inside(taken) else 0.0
        assert arrived - taken == pytest.approx(expected, abs=1e-9)
    # samples taken in the last `extra` seconds of the window are overtaken by fresh ones: dropped as stale
    lost = [t for t in sample_times(50) if t not in set(np.round(times, 9))]
    assert lost == pytest.approx([t for t in sample_times(50) if END - extra - 1e-9 <= t < END - 1e-9])


# --- composition ----------------------------------------------------------------------------------------


def test_bias_and_noise_on_one_sensor_compose():
    ev = [
        {"kind": "bias", "target": "baro", "step": 3.0, "start_s": 0.0, "duration_s": 30.0},
        {"kind": "noise", "target": "baro", "factor": 4.0, "start_s": 0.0, "duration_s": 30.0},
    ]
    cfg = SensorsConfig(baro=BaroConfig(drift_sigma_pa=0.0))
    h = np.array([s.height_m for s in run(ev, cfg, seconds=30.0 - 0.02)["baro"]])
    slope = isa_pressure_pa(Z - 0.5) - isa_pressure_pa(Z + 0.5)
    sigma = 4.0 * cfg.baro.noise_pa / slope
    assert h.mean() - Z == pytest.approx(3.0, abs=4 * sigma / math.sqrt(len(h)))
    assert h.std() == pytest.approx(sigma, rel=4 / math.sqrt(2 * len(h)))


def test_two_biases_add_and_dropout_wins_over_stuck():
    got = run(
        [
            {"kind": "bias", "target": "ultrasonic", "step": 0.1, "start_s": 0.0, "duration_s": 2.0},
            {"kind": "bias", "target": "ultrasonic", "step": 0.2, "start_s": START, "duration_s": 0.5},
            {"kind": "stuck", "target": "mag", "start_s": START, "duration_s": 0.5},
            {"kind": "dropout", "target": "mag", "start_s": START, "duration_s": 0.25},
        ]
    )
    for s in got["range"]:
        expected = (0.1 if s.t_s < 2.0 - 1e-9 else 0.0) + (0.2 if inside(s.t_s) else 0.0)
        assert s.range_m - TRUTH["range_m"] == pytest.approx(expected, abs=1e-12)
    mag_times = [s.t_s for s in got["mag"]]
    assert not any(START - 1e-9 <= t < START + 0.25 - 1e-9 for t in mag_times)
    assert any(START + 0.25 - 1e-9 <= t < END for t in mag_times)  # stuck (repeating) after the dropout


def test_windows_lists_every_event_for_the_log():
    events = [
        {"kind": "dropout", "target": "rtk", "start_s": 12.5, "duration_s": 5.0},
        {"kind": "noise", "target": "imu", "factor": 3.0, "start_s": 1.0, "duration_s": 2.0},
    ]
    suite = SensorSuite(FakePlant(), EXACT, RatesConfig(), EVENTS.validate_python(events), 0)
    assert suite.windows() == [("dropout", "rtk", 12.5, 17.5), ("noise", "imu", 1.0, 3.0)]


# --- determinism and independence ---------------------------------------------------------------------


def test_each_event_has_its_own_stream():
    rtk_outliers = {
        "kind": "outliers",
        "target": "rtk",
        "probability": 0.5,
        "size": 1.0,
        "start_s": 0.0,
        "duration_s": 2.0,
    }
    baro_outliers = {
        "kind": "outliers",
        "target": "baro",
        "probability": 0.5,
        "size": 1.0,
        "start_s": 0.0,
        "duration_s": 2.0,
    }
    alone = run([rtk_outliers])
    with_other = run([baro_outliers, rtk_outliers])
    assert [key(s) for s in alone["gnss"]] == [key(s) for s in with_other["gnss"]]
    assert [key(s) for s in alone["baro"]] != [key(s) for s in with_other["baro"]]


def test_an_event_leaves_the_sensor_noise_outside_its_window_unchanged():
    cfg = SensorsConfig()
    plain = run([], cfg)
    jammed = run([{"kind": "noise", "target": "baro", "factor": 10.0, "start_s": START, "duration_s": 0.5}], cfg)
    out_plain = [key(s) for s in plain["baro"] if not inside(s.t_s)]
    out_jammed = [key(s) for s in jammed["baro"] if not inside(s.t_s)]
    assert out_plain == out_jammed
    assert [key(s) for s in plain["imu"]] == [key(s) for s in jammed["imu"]]


def test_same_seed_same_interference():
    ev = [
        {
            "kind": "outliers",
            "target": "accel",
            "probability": 0.2,
            "size": 3.0,
            "start_s": 0.0,
            "duration_s": 2.0,
        }
    ]
    assert [key(s) for s in run(ev, seed=4)["imu"]] == [key(s) for s in run(ev, seed=4)["imu"]]
    assert [key(s) for s in run(ev, seed=4)["imu"]] != [key(s) for s in run(ev, seed=5)["imu"]]


# --- bad input -----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("event", "match"),
    [
        (
            {"kind": "jam", "target": "baro", "start_s": 0, "duration_s": 1},
            r"'kind'.*'dropout', 'noise', 'bias'",
        ),
        (
            {"kind": "dropout", "target": "baro", "start_s": 0, "duration_s": -1},
            r"duration_s\n.*greater than 0",
        ),
        (
            {"kind": "dropout", "target": "baro", "start_s": -1, "duration_s": 1},
            r"start_s\n.*greater than or equal",
        ),
        (
            {"kind": "bias", "target": "lidar", "start_s": 0, "duration_s": 1},
            r"target\n.*'accel', 'gyro', 'mag'",
        ),
        ({"kind": "rtk_fix_loss", "target": "baro", "start_s": 0, "duration_s": 1}, r"target\n.*'rtk'"),
        (
            {"kind": "dropout", "target": "accel", "start_s": 0, "duration_s": 1},
            r"target\n.*'imu', 'mag', 'baro'",
        ),
        (
            {"kind": "bias", "target": "baro", "step": [1, 2, 3], "start_s": 0, "duration_s": 1},
            r"step: target baro",
        ),
        (
            {"kind": "spoof", "target": "rtk", "rate": [1, 2], "start_s": 0, "duration_s": 1},
            r"rate\n.*3 finite",
        ),
        (
            {
                "kind": "outliers",
                "target": "mag",
                "probability": 1.5,
                "size": 1,
                "start_s": 0,
                "duration_s": 1,
            },
            r"probability",
        ),
        ({"kind": "noise", "target": "baro", "start_s": 0, "duration_s": 1}, r"factor\n.*Field required"),
        (
            {"kind": "noise", "target": "baro", "factor": 2, "sigma": 1, "start_s": 0, "duration_s": 1},
            r"sigma\n.*Extra",
        ),
        (
            {"kind": "rtk_fix_loss", "mode": "rtcm", "start_s": 0, "duration_s": 1},
            r"mode\n.*'gnss' or 'none'",
        ),
    ],
)
def test_bad_events_are_errors_naming_the_field_and_the_allowed_values(event, match):
    with pytest.raises(ValidationError, match=match):
        EVENTS.validate_python([event])


def test_a_delay_that_is_not_whole_ticks_names_the_event():
    events = EVENTS.validate_python(
        [
            {"kind": "dropout", "target": "baro", "start_s": 0, "duration_s": 1},
            {"kind": "delay", "target": "imu", "extra_s": 0.0005, "start_s": 0, "duration_s": 1},
        ]
    )
    with pytest.raises(ValueError, match=r"interference\[1\]\.extra_s"):
        SensorSuite(FakePlant(), EXACT, RatesConfig(), events, 0)


def test_a_scenario_file_error_gives_the_key_path():
    """Through the scenario loader's formatter: the error names the file, the key path and what is allowed."""
    raw = {"interference": [{"kind": "rtk_fix_loss", "target": "baro", "start_s": 1, "duration_s": 1}]}
    with pytest.raises(ValidationError) as exc:
        InterferenceList.model_validate(raw)
    msg = format_validation_error("s.yaml", exc.value, raw)
    assert msg == "s.yaml: interference[0].target: Input should be 'rtk' (got 'baro')"


def test_baro_bias_is_a_height_offset_seen_through_the_pressure_model():
    """A baro bias of Δh reads as the pressure of z + Δh (quantized), so it stays on the pressure grid."""
    cfg = SensorsConfig(baro=BaroConfig(noise_pa=0.0, drift_sigma_pa=0.0))
    got = run([{"kind": "bias", "target": "baro", "step": 5.0, "start_s": 0.0, "duration_s": 2.0}], cfg)
    expected = isa_altitude_m(round(isa_pressure_pa(Z + 5.0)))
    assert got["baro"][0].height_m == pytest.approx(expected, abs=1e-9)
