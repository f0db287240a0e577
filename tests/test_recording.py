"""Rerun recordings read back with rerun.chunk.RrdReader: entities, values, NaN rows, flags, the viewer."""

from __future__ import annotations

import itertools
import math
import os
import socket
import subprocess
import time
import urllib.request
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from uavctl import recording, viewer
from uavctl.flightlog import FlightLog, Step, Window
from uavctl.recording import LiveStream, write_recording
from uavctl.viewer import view, viewer_command

HZ = 100


@pytest.fixture(autouse=True)
def strict_rerun() -> Iterator[None]:
    """Make a misused Rerun API raise instead of logging a warning and dropping the data."""
    before = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(before)


def make_log(duration_s: float = 10.0, rows: int | None = None) -> FlightLog:
    """A flight circling at about 1 m with a roll step, a barometer on every 2nd row, one jamming window."""
    n = round(duration_s * HZ)
    meta = {"scenario": "synthetic", "controller": "adrc", "estimator": "ekf", "seed": 7, "log_hz": HZ}
    log = FlightLog.allocate(rows or n, ("baro", "rtk"), **meta)
    s = log.series
    t = np.arange(n) / HZ
    s["t_s"][:n] = t
    s["true_pos_w"][:n] = np.column_stack([np.cos(t), np.sin(t), 1.0 + 0.1 * np.sin(3 * t)])
    s["true_vel_w"][:n] = np.column_stack([-np.sin(t), np.cos(t), 0.3 * np.cos(3 * t)])
    roll = np.where(t >= 1.0, 0.1, 0.0)
    s["true_euler"][:n] = np.column_stack([roll, np.zeros(n), np.zeros(n)])
    s["true_quat"][:n] = np.column_stack([np.cos(roll / 2), np.sin(roll / 2), np.zeros(n), np.zeros(n)])
    s["sp_pos_w"][:n] = [0.0, 0.0, 1.0]
    s["sp_euler"][:n] = np.column_stack([roll, np.zeros(n), np.zeros(n)])
    s["est_z"][:n] = s["true_pos_w"][:n, 2] + 0.01
    s["est_vz"][:n] = s["true_vel_w"][:n, 2]
    s["height_ekf"][:n] = s["est_z"][:n]
    s["est_euler"][:n] = s["true_euler"][:n]
    s["meas_baro_z"][:n:2] = s["true_pos_w"][:n:2, 2] + 0.2
    s["rotor_thrust"][:n] = 3.68 + 0.01 * np.arange(4)
    s["cmd_torque_b"][:n] = np.column_stack([0.01 * np.sin(t), np.zeros(n), np.zeros(n)])
    log.n = n
    log.steps.append(Step("roll", 1.0, 0.0, 0.1))
    log.windows.append(Window("dropout", "baro", 3.0, 5.5))
    log.outcome, log.outcome_time_s, log.outcome_cause = "crashed", duration_s, "hit the ground at 3.1 m/s"
    return log


def read(path: Path) -> tuple[dict, dict]:
    """(temporal record batches per entity, last static record batch per entity) of a recording."""
    temporal, static = defaultdict(list), {}
    for ch in RrdReader(path).stream():
        if ch.is_static:
            static[ch.entity_path] = ch.to_record_batch()
        else:
            temporal[ch.entity_path].append(ch.to_record_batch())
    return temporal, static


def column(batches: list, name: str) -> tuple[np.ndarray, np.ndarray, list]:
    """(step, sim_time ns, values) of a component over all chunks, sorted by step."""
    steps, times, values = [], [], []
    for rb in batches:
        steps += rb.column("step").to_pylist()
        times += rb.column("sim_time").cast("int64").to_pylist()
        values += rb.column(name).to_pylist()
    order = np.argsort(steps, kind="stable")
    return np.array(steps)[order], np.array(times)[order], [values[i] for i in order]


def doc(static: dict, entity: str) -> str:
    """The text of a static TextDocument."""
    (text,) = static[entity].column("TextDocument:text")[-1].as_py()  # the last static write wins
    return text


def scalars(batches: list) -> tuple[np.ndarray, np.ndarray]:
    steps, _, v = column(batches, "Scalars:scalars")
    assert all(len(x) == 1 for x in v)
    return steps, np.array([x[0] for x in v])


EXPECTED = {
    "/world/vehicle", "/world/vehicle/hull", "/world/vehicle/arms", "/world/vehicle/rotors", "/world/path",
    "/world/setpoint", "/plots/height/true", "/plots/height/setpoint", "/plots/height/estimate",
    "/plots/height/ekf", "/plots/height/complementary", "/plots/height/raw", "/plots/height/raw/baro",
    "/plots/height/raw/range", "/plots/height/raw/gnss", "/plots/vertical_speed/true",
    "/plots/vertical_speed/estimate", "/plots/rotors/1", "/plots/rotors/4", "/plots/torque/x",
    "/plots/torque/z", "/interference", "/interference/dropout_baro", "/events/outcome", "/summary",
    *(f"/plots/attitude/{a}/{k}" for a in ("roll", "pitch", "yaw") for k in ("setpoint", "true", "estimate")),
}  # fmt: skip


def test_recording_holds_the_flight(tmp_path: Path) -> None:
    # GIVEN a 10 s flight; WHEN it is written
    log = make_log()
    path = tmp_path / "flight.rrd"
    write_recording(log, path, recording_id="synthetic-adrc-7")
    temporal, static = read(path)
    # THEN every entity is there, under the given recording id, with a blueprint beside it
    assert set(temporal) | set(static) >= EXPECTED
    reader = RrdReader(path)
    ids = [(r.application_id, r.recording_id) for r in reader.recordings()]
    assert ids == [("uavctl", "synthetic-adrc-7")]
    assert len(reader.blueprints()) == 1
    assert os.listdir(tmp_path) == ["flight.rrd"]  # no temporary left behind
    # the height series is the log column, row by row, on both timelines
    steps, times, _ = column(temporal["/plots/height/true"], "Scalars:scalars")
    np.testing.assert_array_equal(steps, np.arange(log.n))
    np.testing.assert_array_equal(times, np.round(log.t_s * 1e9).astype(np.int64))
    np.testing.assert_allclose(scalars(temporal["/plots/height/true"])[1], log.true_pos_w[:, 2])
    # the barometer's NaN rows are absent; empty columns have their styling only
    baro_steps, baro = scalars(temporal["/plots/height/raw/baro"])
    np.testing.assert_array_equal(baro_steps, np.arange(0, log.n, 2))
    np.testing.assert_allclose(baro, log.meas_baro_z[::2])
    for empty in ("/plots/height/complementary", "/plots/height/raw/gnss"):
        assert empty not in temporal and empty in static
    # angles in degrees
    roll = scalars(temporal["/plots/attitude/roll/true"])[1]
    np.testing.assert_allclose(roll, np.degrees(log.true_euler[:, 0]))
    # the interference flag is 1 inside the window [3, 5.5) s only
    flag_steps, flag = scalars(temporal["/interference/dropout_baro"])
    np.testing.assert_array_equal(flag_steps, np.arange(log.n))
    np.testing.assert_array_equal(flag, ((log.t_s >= 3.0) & (log.t_s < 5.5)).astype(float))
    assert "dropout" in doc(static, "/interference")
    # the vehicle pose: translation and the quaternion in Rerun's x, y, z, w order
    _, _, trans = column(temporal["/world/vehicle"], "Transform3D:translation")
    _, _, quat = column(temporal["/world/vehicle"], "Transform3D:quaternion")
    np.testing.assert_allclose(np.array([x[0] for x in trans]), log.true_pos_w)
    np.testing.assert_allclose(np.array([x[0] for x in quat]), log.true_quat[:, [1, 2, 3, 0]])
    # the outcome closes the story
    _, t_out, text = column(temporal["/events/outcome"], "TextLog:text")
    assert text == [["crashed at 10.0 s: hit the ground at 3.1 m/s"]]
    assert t_out[0] == 10_000_000_000
    assert "crashed at 10.0 s" in doc(static, "/summary")


def path_points(batches: list) -> tuple[np.ndarray, list[np.ndarray]]:
    """(step of each strip, strips as (k, 3) arrays) of world/path."""
    steps, _, v = column(batches, "LineStrips3D:strips")
    return steps, [np.array(x[0]) for x in v]


def test_path_strips_join_up_and_cover_the_flight(tmp_path: Path) -> None:
    log = make_log()
    write_recording(log, tmp_path / "f.rrd")
    temporal, _ = read(tmp_path / "f.rrd")
    steps, strips = path_points(temporal["/world/path"])
    assert len(strips) == log.n // 10  # one strip per 0.1 s
    for a, b in itertools.pairwise(strips):
        np.testing.assert_array_equal(a[-1], b[0])  # each strip starts where the last ended
    np.testing.assert_allclose(np.vstack([strips[0], *(s[1:] for s in strips[1:])]), log.true_pos_w)
    assert steps[-1] == log.n - 1


def test_crashed_short_log(tmp_path: Path) -> None:
    # GIVEN a 30 s buffer with 2.5 s written, and NaN poses at the end (no data that tick)
    log = make_log(2.5, rows=30 * HZ)
    log.series["true_pos_w"][240:250] = np.nan
    write_recording(log, tmp_path / "f.rrd")
    temporal, _ = read(tmp_path / "f.rrd")
    steps, _ = scalars(temporal["/plots/height/true"])
    np.testing.assert_array_equal(steps, np.arange(240))
    pose_steps, _, _ = column(temporal["/world/vehicle"], "Transform3D:translation")
    assert pose_steps.max() == 239
    assert scalars(temporal["/interference/dropout_baro"])[1].max() == 0.0  # the window starts after the end
    assert "/events/interference" not in temporal  # so it is no event either
    _, t_out, _ = column(temporal["/events/outcome"], "TextLog:text")
    assert t_out.tolist() == [2_500_000_000]


def blueprint_values(path: Path, component: str) -> list:
    """Every value of a blueprint component (e.g. "ScalarAxis:range") in a recording's blueprint."""
    reader = RrdReader(path)
    (bp,) = reader.blueprints()
    out = []
    for ch in reader.stream(store=bp):
        rb = ch.to_record_batch()
        if component in rb.schema.names:
            out += [v for v in rb.column(component).to_pylist() if v is not None]
    return out


def test_blueprint_fits_the_flight(tmp_path: Path) -> None:
    # GIVEN a flight whose barometer has a 6 m outlier, and two events with the same window
    log = make_log()
    log.series["meas_baro_z"][100] = 7.0
    log.windows.append(Window("noise", "baro", 3.0, 5.5))
    write_recording(log, tmp_path / "f.rrd")
    # THEN the height axis spans the true height and the setpoint (0.9..1.1 m) +- 0.5 m, not the outlier
    zmin, zmax = recording.height_range(log)
    assert zmax < 2.0
    true_z = log.true_pos_w[:, 2]
    assert zmin == pytest.approx(true_z.min() - recording.HEIGHT_MARGIN_M)
    assert zmax == pytest.approx(true_z.max() + recording.HEIGHT_MARGIN_M)
    ranges = blueprint_values(tmp_path / "f.rrd", "ScalarAxis:range")
    assert [zmin, zmax] in [list(np.ravel(r)) for r in ranges]
    # the camera starts next to the first position, looks at it, and follows the vehicle
    start = log.true_pos_w[0]
    (target,) = blueprint_values(tmp_path / "f.rrd", "EyeControls3D:look_target")
    (eye,) = blueprint_values(tmp_path / "f.rrd", "EyeControls3D:position")
    np.testing.assert_allclose(np.ravel(target), start)
    np.testing.assert_allclose(np.ravel(eye), start + recording.EYE_OFFSET_M)
    assert blueprint_values(tmp_path / "f.rrd", "EyeControls3D:tracking_entity") == [["/world/vehicle"]]
    # the two flags of the same window are drawn at different levels, in different colours
    temporal, static = read(tmp_path / "f.rrd")
    levels = {k: scalars(temporal[f"/interference/{k}"])[1].max() for k in ("dropout_baro", "noise_baro")}
    assert levels == {"dropout_baro": 1.0, "noise_baro": pytest.approx(1.0 + recording.FLAG_OFFSET)}
    colors = {static[f"/interference/{k}"].column("SeriesLines:colors")[0].as_py()[0] for k in levels}
    assert len(colors) == 2


def test_height_range_includes_altitude_steps_and_is_none_without_rows() -> None:
    log = make_log()
    log.steps.append(Step("altitude", 5.0, 1.0, 3.0))
    assert recording.height_range(log)[1] == pytest.approx(3.0 + recording.HEIGHT_MARGIN_M)
    log.n = 0
    assert recording.height_range(log) == (0.5, 3.5)  # the steps alone
    log.steps.clear()
    assert recording.height_range(log) is None and recording.start_position(log) is None


def test_failed_write_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*_: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(recording._Recorder, "send", boom)
    with pytest.raises(OSError, match="disk full"):
        write_recording(make_log(), tmp_path / "flight.rrd")
    assert os.listdir(tmp_path) == []




def test_live_stream_sends_each_row_once(tmp_path: Path) -> None:
    # GIVEN a flight that the loop streams every 0.1 s while it fills the log
    full = make_log()
    log = make_log(rows=full.n)
    log.n = 0
    path = tmp_path / "live.rrd"
    with LiveStream(log, save_path=path) as live:
        for end in range(10, full.n + 1, 10):
            log.n = end
            live.send(end - 10, end)
    temporal, static = read(path)
    # THEN the file holds each row once, like the recording written afterwards
    steps, z = scalars(temporal["/plots/height/true"])
    np.testing.assert_array_equal(steps, np.arange(full.n))
    np.testing.assert_allclose(z, full.true_pos_w[:, 2])
    baro_steps, _ = scalars(temporal["/plots/height/raw/baro"])
    np.testing.assert_array_equal(baro_steps, np.arange(0, full.n, 2))
    _, strips = path_points(temporal["/world/path"])
    for a, b in itertools.pairwise(strips):
        np.testing.assert_array_equal(a[-1], b[0])
    _, _, events = column(temporal["/events/interference"], "TextLog:text")
    assert [e[0] for e in events] == ["dropout on baro starts", "dropout on baro ends"]
    assert "crashed" in doc(static, "/summary")
    # the blueprint waited for row 0, so its camera looks at the first position
    (target,) = blueprint_values(path, "EyeControls3D:look_target")
    np.testing.assert_allclose(np.ravel(target), full.true_pos_w[0])


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_live_stream_to_a_running_grpc_server() -> None:
    # GIVEN a headless Rerun server on localhost (the binary itself, so that its PID is the one killed)
    port = free_port()
    cmd = [str(viewer.rerun_binary()), "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                time.sleep(0.1)
        log = make_log(2.0)
        live = LiveStream(log, url=f"rerun+http://127.0.0.1:{port}/proxy")
        for end in range(10, log.n + 1, 10):
            live.send(end - 10, end)
        live.rec.flush(timeout_sec=10.0)  # raises if the data cannot be delivered
        live.close()
    finally:
        proc.kill()
        proc.wait(timeout=10)


def test_live_stream_fails_fast_without_a_viewer(monkeypatch: pytest.MonkeyPatch) -> None:
    log = make_log(1.0)
    t0 = time.perf_counter()
    with pytest.raises(ConnectionError, match="no Rerun viewer at rerun"):
        LiveStream(log, url=f"rerun+http://127.0.0.1:{free_port()}/proxy")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    with pytest.raises(RuntimeError, match="no display"):
        LiveStream(log, spawn=True)
    assert time.perf_counter() - t0 < 3.0


def test_view_resolves_the_run_directory_and_falls_back_to_the_web(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(FileNotFoundError, match=str(tmp_path / "flight.rrd")):
        view(tmp_path, web=False)
    write_recording(make_log(1.0), tmp_path / "flight.rrd")
    calls = []

    class FakeViewer:
        def __init__(self, cmd: list[str], **kwargs: object) -> None:
            calls.append(cmd)
            assert kwargs == {"start_new_session": True}  # its own process group, stopped as a whole

        def wait(self) -> int:
            return 0

        def poll(self) -> int:
            return 0

    monkeypatch.setattr(viewer.subprocess, "Popen", FakeViewer)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert view(tmp_path, web=False) == 0
    cmd = calls[-1]
    assert cmd[-1] == str(tmp_path / "flight.rrd")
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1" and "--web-viewer" in cmd
    monkeypatch.setenv("DISPLAY", ":0")
    view(tmp_path / "flight.rrd", web=False)
    assert calls[-1] == [str(viewer.rerun_binary()), str(tmp_path / "flight.rrd")]


def test_web_viewer_serves_the_recording_on_localhost(tmp_path: Path) -> None:
    write_recording(make_log(1.0), tmp_path / "flight.rrd")
    web_port, grpc_port = free_port(), free_port()
    cmd = viewer_command(tmp_path / "flight.rrd", web=True, web_port=web_port, grpc_port=grpc_port)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # the binary: its PID
    try:
        status, deadline = None, time.monotonic() + 20.0
        while status is None and time.monotonic() < deadline and proc.poll() is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=1.0) as r:
                    status = r.status
            except OSError:
                time.sleep(0.2)
        assert status == 200
    finally:
        proc.kill()
        proc.wait(timeout=10)


def test_outcome_text() -> None:
    log = make_log(1.0)
    assert recording.outcome_text(log) == "crashed at 1.0 s: hit the ground at 3.1 m/s"
    log.outcome, log.outcome_time_s, log.outcome_cause = "ok", None, ""
    assert recording.outcome_text(log) == "ok: flew 1.0 s"
    assert math.isclose(log.n / log.log_hz, 1.0)
