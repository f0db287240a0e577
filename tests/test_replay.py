"""Replay of the real PX4 bench log (tests/data) and of ULogs written here in the other PX4 layouts."""

from __future__ import annotations

import json
import struct
import sys
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from uavctl import docblock
from uavctl.estimation import EkfConfig
from uavctl.replay import PX4_NOISE_PARAMS, ReplayError, format_table, px4_noise, px4_settled_from, run_replay

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
import replay_numbers

LOG = Path(__file__).resolve().parent / "data" / "px4_bench_fmuv4pro.ulg"  # with its source and licence
PARAMS = {k: ULog(str(LOG)).initial_parameters[k] for k in PX4_NOISE_PARAMS}  # the log's EKF2 sensor noise


def write_ulog(path: Path, topics: dict[str, dict[str, np.ndarray]], params: dict[str, float] | None = None) -> None:
    """A minimal ULog (header, formats, float parameters, subscriptions, data): each topic's `timestamp` (µs)
    as uint64_t, 1-D fields as float, (N, k) fields as float[k]."""
    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 0))
    for name, fields in topics.items():  # the definitions section: every format first
        spec = "".join(
            f"float[{v.shape[1]}] {k};" if v.ndim == 2 else f"float {k};"
            for k, v in fields.items()
            if k != "timestamp"
        )
        fmt = f"{name}:uint64_t timestamp;{spec}".encode()
        out += struct.pack("<HB", len(fmt), ord("F")) + fmt
    for key, value in (params or {}).items():  # then the initial parameters
        k = f"float {key}".encode()
        body = struct.pack("<B", len(k)) + k + struct.pack("<f", value)
        out += struct.pack("<HB", len(body), ord("P")) + body
    rows = []
    for msg_id, (name, fields) in enumerate(topics.items()):
        sub = struct.pack("<BH", 0, msg_id) + name.encode()
        out += struct.pack("<HB", len(sub), ord("A")) + sub
        for i, ts in enumerate(fields["timestamp"]):
            vals = [x for k, v in fields.items() if k != "timestamp" for x in np.atleast_1d(v[i])]
            payload = struct.pack(f"<HQ{len(vals)}f", msg_id, int(ts), *vals)
            rows.append((int(ts), struct.pack("<HB", len(payload), ord("D")) + payload))
    for _, row in sorted(rows, key=lambda r: r[0]):
        out += row
    path.write_bytes(bytes(out))


def real_topics() -> dict[str, dict[str, np.ndarray]]:
    """The real log's accelerometer, gyro, barometer (deduplicated), attitude and PX4 estimate."""
    u = ULog(str(LOG))
    sc = u.get_dataset("sensor_combined").data
    baro_t, first = np.unique(
        sc["timestamp"].astype(np.int64) + sc["baro_timestamp_relative"].astype(np.int64), return_index=True
    )
    va = u.get_dataset("vehicle_attitude").data
    lp = u.get_dataset("vehicle_local_position").data
    return {
        "sensor_combined": {
            "timestamp": sc["timestamp"],
            "gyro_rad": np.column_stack([sc[f"gyro_rad[{i}]"] for i in range(3)]),
            "accelerometer_m_s2": np.column_stack([sc[f"accelerometer_m_s2[{i}]"] for i in range(3)]),
        },
        "vehicle_air_data": {"timestamp": baro_t, "baro_alt_meter": sc["baro_alt_meter"][first]},
        "vehicle_attitude": {
            "timestamp": va["timestamp"],
            "q": np.column_stack([va[f"q[{i}]"] for i in range(4)]),
        },
        "vehicle_local_position": {"timestamp": lp["timestamp"], "z": lp["z"], "vz": lp["vz"]},
    }


@pytest.fixture(scope="module")
def real(tmp_path_factory: pytest.TempPathFactory):
    return run_replay(LOG, tmp_path_factory.mktemp("replay"))


def test_real_log_against_px4_ekf2(real) -> None:
    s = real.stats
    assert real.baro_topic == "sensor_combined.baro_alt_meter"
    assert real.attitude_source == "vehicle_attitude"
    # PX4 EKF2's height settles 1.8 s into the log; the spreads are taken from there (the log is 9.6 s long)
    assert real.px4_settled is True and real.compare_from_s == pytest.approx(1.8, abs=0.1)
    assert not real.warnings
    # The log reads as documented there: raw baro 1.89 m p-p (std 0.286 m), PX4 EKF2 std 0.035 m, 0.021 m/s
    assert s["raw_baro"].height_p2p_m == pytest.approx(1.89, abs=0.01)
    assert s["raw_baro"].height_std_m == pytest.approx(0.286, abs=0.005)
    assert s["px4_ekf2"].height_std_m == pytest.approx(0.035, abs=0.003)
    assert s["px4_ekf2"].vz_std_mps == pytest.approx(0.021, abs=0.002)
    # Our EKF runs with PX4's sensor noise from the log's parameters, and with the flights' defaults beside it
    assert real.noise.source == "px4 parameters" and real.noise.baro_sigma_m == pytest.approx(2.0)
    assert set(s) == {"raw_baro", "ekf", "ekf_defaults", "complementary", "px4_ekf2"}
    # Both smooth the barometer, and their vertical speed spreads less than PX4's (their height's spread is
    # compared with PX4's in the README block, test_readme_block_is_the_replay's)
    for name in ("ekf", "ekf_defaults", "complementary"):
        assert s[name].height_std_m < s["raw_baro"].height_std_m / 5
    assert s["ekf"].vz_std_mps <= s["px4_ekf2"].vz_std_mps
    assert s["ekf_defaults"].vz_std_mps <= s["px4_ekf2"].vz_std_mps
    # our accelerometer bias is still being learned in the compared part (the README block's explanation)
    b3 = real.series["ekf/accel_bias_std"][1]
    assert np.all(np.isfinite(b3)) and b3[-1] < b3[int(real.compare_from_s * 100)]


def test_readme_block_is_the_replay(real) -> None:
    text = replay_numbers.README.read_text(encoding="utf-8")
    assert docblock.read(text, replay_numbers.BLOCK) == replay_numbers.render(real), (
        "README.md's replay block is stale: run python tools/replay_numbers.py --write"
    )


def test_px4_noise_is_converted_to_our_filter() -> None:
    params = {"EKF2_BARO_NOISE": 3.5, "EKF2_ACC_NOISE": 0.35, "EKF2_ACC_B_NOISE": 0.003}
    old = px4_noise(params)  # no EKF2_PREDICT_US: PX4's 12 ms prediction period
    assert old is not None and old.source == "px4 parameters" and old.baro_sigma_m == 3.5
    # the same white acceleration noise density: 0.35² · 0.012 s = σ² · 0.01 s
    assert old.ekf.accel_noise_mps2**2 * 0.01 == pytest.approx(0.35**2 * 0.012)
    assert old.ekf.accel_bias_rw == pytest.approx(0.003 * 0.012**0.5)
    new = px4_noise({**params, "EKF2_PREDICT_US": 10000})
    assert new is not None and new.ekf.accel_noise_mps2 == pytest.approx(0.35)
    assert new.px4_params["EKF2_PREDICT_US"] == 10000
    # the rest of the EKF keeps its defaults; a log missing one of the three has no PX4 noise to give
    assert new.ekf.jerk_psd == EkfConfig().jerk_psd and new.ekf.align_s == EkfConfig().align_s
    assert px4_noise({"EKF2_BARO_NOISE": 2.0, "EKF2_ACC_NOISE": 0.35}) is None


def test_real_log_outputs(real) -> None:
    from rerun.chunk import RrdReader

    doc = json.loads(real.json_path.read_text())
    assert doc["stats"]["ekf"]["height_std_m"] == real.stats["ekf"].height_std_m
    assert doc["ekf_config"]["gate_sigma"] == 5.0
    assert doc["noise_source"] == "px4 parameters" and doc["baro_sigma_m"] == pytest.approx(2.0)
    assert doc["ekf_config"]["accel_noise_mps2"] == real.noise.ekf.accel_noise_mps2
    assert doc["ekf_defaults_config"] == EkfConfig().model_dump() and set(doc["px4_noise_params"]) == set(PARAMS)
    assert not list(real.json_path.parent.glob("*.tmp"))
    entities = {ch.entity_path for ch in RrdReader(real.rrd_path).stream() if not ch.is_static}
    assert {
        "/plots/height_deviation/ekf",
        "/plots/vz/px4_ekf2",
        "/plots/height_deviation/raw_baro",
    } <= entities
    assert real.png_path is not None and real.png_path.stat().st_size > 10_000
    assert doc["px4_settled"] is True and doc["warnings"] == []
    table = format_table(real)
    for name in ("raw_baro", "ekf", "ekf_defaults", "complementary", "px4_ekf2", "EKF2_BARO_NOISE"):
        assert name in table
    assert f"{real.stats['ekf'].height_std_m:.3f} m" in table


def test_newer_layouts_give_the_same_answer(tmp_path: Path, real) -> None:
    topics = real_topics()
    # vehicle_air_data.baro_alt_meter (PX4 >= 1.9): the same samples, the same estimates
    write_ulog(tmp_path / "air.ulg", topics, PARAMS)
    air = run_replay(tmp_path / "air.ulg", None)
    assert air.baro_topic == "vehicle_air_data.baro_alt_meter"
    assert air.stats["ekf"].height_std_m == pytest.approx(real.stats["ekf"].height_std_m, rel=1e-6)
    # sensor_baro.pressure (Pa, PX4 >= 1.13): altitude through the ISA formula, inverted here
    baro = topics.pop("vehicle_air_data")
    p = 101325.0 * (1.0 - baro["baro_alt_meter"].astype(float) / 44330.77) ** (1.0 / 0.190263)
    topics["sensor_baro"] = {
        "timestamp": baro["timestamp"],
        "pressure": p,
        "temperature": np.full(len(p), 25.0),
    }
    write_ulog(tmp_path / "baro.ulg", topics, PARAMS)
    pres = run_replay(tmp_path / "baro.ulg", None)
    assert pres.baro_topic == "sensor_baro.pressure"
    assert pres.stats["raw_baro"].height_std_m == pytest.approx(real.stats["raw_baro"].height_std_m, rel=1e-3)
    assert pres.stats["ekf"].height_std_m == pytest.approx(real.stats["ekf"].height_std_m, rel=1e-2)
    # Without vehicle_attitude our AHRS on the log's gyro gives the tilt
    topics.pop("vehicle_attitude")
    write_ulog(tmp_path / "ahrs.ulg", topics)  # and without PX4's parameters: the flights' defaults only
    ahrs = run_replay(tmp_path / "ahrs.ulg", None)
    assert ahrs.attitude_source == "ahrs"
    assert ahrs.noise.source == "defaults" and "ekf_defaults" not in ahrs.stats
    assert "the simulated flights' defaults" in format_table(ahrs)
    assert ahrs.stats["ekf"].height_std_m == pytest.approx(real.stats["ekf_defaults"].height_std_m, rel=0.1)
    assert ahrs.stats["ekf"].vz_std_mps == pytest.approx(real.stats["ekf_defaults"].vz_std_mps, rel=0.1)


def _imu(n: int = 50) -> dict[str, np.ndarray]:
    t = np.arange(n) * 4000 + 1_000_000
    acc = np.tile([0.0, 0.0, -9.81], (n, 1))
    return {"timestamp": t, "gyro_rad": np.zeros((n, 3)), "accelerometer_m_s2": acc}


def test_missing_topics_are_named(tmp_path: Path) -> None:
    path = tmp_path / "x.ulg"
    write_ulog(path, {"vehicle_attitude": {"timestamp": np.array([1, 2]), "q": np.array([[1, 0, 0, 0]] * 2)}})
    with pytest.raises(ReplayError, match="sensor_combined"):
        run_replay(path, None)
    write_ulog(path, {"sensor_combined": _imu()})
    with pytest.raises(ReplayError, match=r"no barometer.*vehicle_air_data\.baro_alt_meter.*sensor_baro"):
        run_replay(path, None)
    imu = _imu()
    imu.pop("gyro_rad")
    write_ulog(
        path,
        {
            "sensor_combined": imu,
            "vehicle_air_data": {"timestamp": imu["timestamp"], "baro_alt_meter": np.zeros(50)},
        },
    )
    with pytest.raises(ReplayError, match="vehicle_attitude"):
        run_replay(path, None)


def test_unreadable_files_are_replay_errors(tmp_path: Path) -> None:
    with pytest.raises(ReplayError, match="no such file"):
        run_replay(tmp_path / "absent.ulg", None)
    bad = tmp_path / "bad.ulg"
    bad.write_bytes(b"not a ulog at all")
    with pytest.raises(ReplayError, match="cannot read"):
        run_replay(bad, None)
    assert issubclass(ReplayError, ValueError)


def test_a_barometer_topic_without_valid_samples_is_named(tmp_path: Path) -> None:
    path = tmp_path / "x.ulg"
    imu = _imu()
    air = {"timestamp": imu["timestamp"], "baro_alt_meter": np.full(50, np.nan)}
    write_ulog(path, {"sensor_combined": imu, "vehicle_air_data": air})
    with pytest.raises(ReplayError, match=r"barometer: 50 samples in vehicle_air_data\.baro_alt_meter, all invalid"):
        run_replay(path, None)


def test_unsettled_px4_and_early_ends_are_reported() -> None:
    # PX4's height falling from 1.18 to 0.13 m over the whole log never settles: no comparison
    t = np.linspace(0.0, 20.0, 201)
    assert px4_settled_from(t, 1.18 - 1.05 * t / 20.0) is None
    # a height that converges within 3 s and then stays: settled from about then
    h = np.where(t < 3.0, 1.0 - t / 3.0, 0.0)
    assert px4_settled_from(t, h) == pytest.approx(3.5, abs=0.6)
    assert px4_settled_from(t[:10], h[:10]) is None  # too short to tell


def test_real_log_cut_short_warns(tmp_path: Path) -> None:
    topics = real_topics()
    air = topics["vehicle_air_data"]
    keep = air["timestamp"] < topics["sensor_combined"]["timestamp"][0] + 6_000_000  # baro stops after 6 s
    topics["vehicle_air_data"] = {k: v[keep] for k, v in air.items()}
    path = tmp_path / "cut.ulg"
    write_ulog(path, topics)
    result = run_replay(path, None)
    assert any("ends early for the barometer" in w for w in result.warnings)
    assert "warning:" in format_table(result)


def test_a_damaged_log_is_refused_naming_the_file(tmp_path: Path, capsys) -> None:
    """Bytes of the real log overwritten (past its definitions): pyulog skips what it cannot parse and sets
    file_corruption; the replay refuses the file instead of printing estimates made from garbage."""
    data = bytearray(LOG.read_bytes())
    rng = np.random.default_rng(1)
    for offset in rng.integers(2000, len(data), 20):
        data[offset] = rng.integers(0, 256)
    path = tmp_path / "c1.ulg"
    path.write_bytes(bytes(data))
    with pytest.raises(ReplayError, match=r"c1\.ulg: the file is damaged: pyulog found corrupt data"):
        run_replay(path, None)
    from uavctl.cli import main

    assert main(["replay", str(path)]) == 2
    out = capsys.readouterr()
    assert "c1.ulg: the file is damaged" in out.err and "Traceback" not in out.err
    assert "Warning" not in out.out  # pyulog's own print is not passed on


def test_impossible_sensor_values_are_refused_naming_topic_field_and_count(tmp_path: Path) -> None:
    """Damage inside messages' payloads is invisible to pyulog (ULog has no checksums): values no sensor
    gives are refused, each topic and field named with the number of samples."""
    topics = real_topics()
    topics["sensor_combined"]["accelerometer_m_s2"][[100, 200, 300], 2] = 4.6e19
    topics["vehicle_air_data"]["baro_alt_meter"][5] = 1.8e28
    path = tmp_path / "bad.ulg"
    write_ulog(path, topics, PARAMS)
    with pytest.raises(ReplayError) as err:
        run_replay(path, None)
    msg = str(err.value)
    assert msg.startswith(f"{path}: the log is damaged")
    assert "sensor_combined.accelerometer_m_s2: 3 of 2,373 samples outside [-2000, 2000] m/s^2 (e.g. 4.6e+19)" in msg
    assert "vehicle_air_data.baro_alt_meter: 1 of" in msg and "1.8e+28" in msg
    # timestamps that go back, and a hole no 250 Hz stream has (write_ulog sorts its rows: made here)
    from dataclasses import replace

    from uavctl.replay import _impossible_values, _read

    d = _read(LOG)
    att_t = d.att_t.copy()
    att_t[50] = 0.0
    imu_t = d.imu_t.copy()
    imu_t[-1] += 3600.0
    problems = _impossible_values(replace(d, att_t=att_t, imu_t=imu_t))
    assert "vehicle_attitude.timestamp: goes back in time at 1 of 306 samples" in problems
    assert any(p.startswith("sensor_combined.timestamp: a hole of 3.6e+03 s") for p in problems)
    assert _impossible_values(d) == []
