"""Defects found by trying uavctl as a new user would (issue 13): bad scenario files, bad options and
output folders, batches sharing a folder, stray files, slow start-up, the viewer left running."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
import yaml

from uavctl import batch, docblock
from uavctl.cli import main
from uavctl.safe_yaml import MAX_BYTES, MAX_DEPTH, parse_yaml
from uavctl.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parent.parent
PX4_LOG = ROOT / "tests" / "data" / "px4_bench_fmuv4pro.ulg"
SHORT = {"name": "short", "duration_s": 0.3, "vehicle": {"hold_s": 0.05},
         "estimator": {"ekf": {"align_s": 0.05}, "complementary": {"align_s": 0.05}}}
HEAVY = ("numba", "rerun", "dask", "distributed", "matplotlib", "scipy", "filterpy", "pyarrow")


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def _short(tmp_path: Path, **changes) -> Path:
    return _write(tmp_path, yaml.safe_dump({**SHORT, **changes}), "short.yaml")


def _exit_2(argv: list[str], capsys) -> str:
    """Run the command line in this process; it must exit 2 with a one-line-per-problem message."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("uavctl: ") and "Traceback" not in err
    return err


@pytest.fixture
def no_flight(monkeypatch):
    """Flying is an error: the checks under test must come before any flight."""
    from uavctl.flight import Flight

    def refuse(*args, **kwargs):
        raise AssertionError("flew before checking the input")

    monkeypatch.setattr(Flight, "run", refuse)


# --- scenario files ----------------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["run", "check"])
def test_a_binary_file_is_bad_input(tmp_path, capsys, command):
    # GIVEN a binary file (a ULog) given as the scenario
    log = tmp_path / "x.ulg"
    log.write_bytes(b"ULog\x01\x12\x35\xa3\xff\x00" * 50)
    # THEN exit 2, naming the file and saying it is not text
    assert main([command, str(log)]) == 2
    err = capsys.readouterr().err
    assert f"{log}: not a YAML text file (byte 0xa3 at offset 7 is not UTF-8)" in err and "Traceback" not in err


def test_deep_nesting_is_refused_with_the_key_path(tmp_path):
    path = _write(tmp_path, "a: " + "[" * 50_000 + "]" * 50_000 + "\n")
    expected = rf"s\.yaml: not valid YAML: line 1, .*: a\[0\]\[0\]\[0\].* \({MAX_DEPTH + 1} levels\): nested deeper"
    with pytest.raises(ScenarioError, match=expected):
        load_scenario(path)


def test_an_alias_bomb_is_refused_at_once(tmp_path):
    lines = ['a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for prev, name in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]")
    path = _write(tmp_path, "\n".join(lines) + "\n")
    assert path.stat().st_size < 1000  # expands to 9^9 strings
    with pytest.raises(ScenarioError, match=r"expands to more than .* values"):
        load_scenario(path)


def test_a_recursive_alias_is_refused():
    with pytest.raises(ValueError, match="refers to the node that contains it"):
        parse_yaml("&a [*a]\n", "x.yaml")


def test_a_file_over_the_size_limit_is_refused(tmp_path):
    path = _write(tmp_path, "name: big\ndescription: '" + "x" * MAX_BYTES + "'\n")
    with pytest.raises(ScenarioError, match=r"s\.yaml: larger than"):
        load_scenario(path)


def test_a_key_given_twice_is_an_error_naming_both_lines(tmp_path):
    path = _write(tmp_path, """\
        name: dup
        duration_s: 2
        vehicle:
          hold_s: 1.0
          hold_s: 2.0
        """)
    with pytest.raises(ScenarioError, match=r"line 5.*vehicle\.hold_s: key 'hold_s' given twice \(first on line 4\)"):
        load_scenario(path)


@pytest.mark.parametrize(("section", "path"), [
    ({"interference": [{"kind": "dropout", "target": "baro", "start_s": float("inf"), "duration_s": 1.0}]},
     "interference[0].start_s"),
    ({"disturbances": {"payload": [{"t_s": float("inf"), "extra_mass_kg": 0.1}]}}, "disturbances.payload[0].t_s"),
    ({"disturbances": {"pushes": [{"start_s": float("inf"), "duration_s": 1.0}]}}, "disturbances.pushes[0].start_s"),
    ({"setpoints": {"altitude": [{"t_s": 0.0, "z_m": float("nan")}]}}, "setpoints.altitude[0].z_m"),
    ({"vehicle": {"start_pos_m": [0.0, float("inf"), 1.0]}}, "vehicle.start_pos_m[1]"),
    ({"controller": {"pid": {"rate_rp": {"kp": float("nan")}}}}, "controller.pid.rate_rp.kp"),
])
def test_nan_and_infinity_are_not_numbers(tmp_path, section, path):
    scn = _short(tmp_path, **section)
    with pytest.raises(ScenarioError, match=rf"{re.escape(path)}: Input should be a finite number"):
        load_scenario(scn)


@pytest.mark.parametrize("physics", [0, -1000])
def test_a_physics_rate_below_1_is_refused(tmp_path, physics):
    with pytest.raises(ScenarioError, match=r"rates_hz\.physics: Input should be greater than or equal to 1"):
        load_scenario(_short(tmp_path, rates_hz={"physics": physics}))


@pytest.mark.parametrize("interp", ["step", "linear"])
def test_repeated_setpoint_times_are_refused(tmp_path, interp):
    altitude = [{"t_s": 0.0, "z_m": 1.0}, {"t_s": 2.0, "z_m": 1.0}, {"t_s": 2.0, "z_m": 3.0}]
    scn = _short(tmp_path, setpoints={"altitude": altitude, "altitude_interp": interp})
    with pytest.raises(ScenarioError, match=r"setpoints: .*altitude: times must be strictly increasing"):
        load_scenario(scn)


def test_an_event_after_the_end_of_the_flight_is_a_warning(tmp_path, capsys):
    # A warning, not an error: sweeps shorten duration_s below a scenario's later events on purpose.
    event = {"kind": "dropout", "target": "baro", "start_s": 5.0, "duration_s": 1.0}
    path = _short(tmp_path, interference=[event])
    assert main(["check", str(path)]) == 0
    captured = capsys.readouterr()
    assert captured.err.strip() == (f"uavctl: warning: {path}: interference[0].start_s: 5 s is at or after the end "
                                    "of the flight (duration_s 0.3 s): it never happens")
    assert "ok" in captured.out


def test_numbers_in_yaml_1_2_form_are_numbers():
    data = parse_yaml("a: 1.0e12\nb: 1e-3\nc: 2E+2\nd: 12\ne: '1e3'\nf: .inf\ng: 1.5\n", "x.yaml")
    assert data == {"a": 1.0e12, "b": 1e-3, "c": 200.0, "d": 12, "e": "1e3", "f": float("inf"), "g": 1.5}
    assert isinstance(data["d"], int) and isinstance(data["a"], float)


# Scenarios the physics cannot fly (issue 1), timing `run` used to crash on (issue 2), non-physical set-ups
# (issue 3): each is refused when the file loads, so `check` and `run` both exit 2 naming the field.
RATES_50 = {"physics": 50, "imu": 50, "mag": 50, "attitude": 50, "estimator": 50, "height": 50, "position": 50,
            "baro": 50, "gnss": 10, "ultrasonic": 10, "log": 50}
REFUSED = [
    ({"disturbances": {"pushes": [{"start_s": 0.1, "duration_s": 0.1, "force_n": [0, 0, 1e12]}]}},
     "disturbances.pushes[0].force_n: a force of 1e+12 N is above the limit: allowed a magnitude of at most 1000 N"),
    ({"disturbances": {"pushes": [{"start_s": 0.1, "duration_s": 0.1, "torque_nm": [0, 200, 0]}]}},
     "disturbances.pushes[0].torque_nm: a torque of 200 N·m is above the limit: allowed a magnitude of at most "
     "100 N·m"),
    ({"disturbances": {"wind": {"mean_mps": [1e6, 0, 0]}}},
     "disturbances.wind.mean_mps: a wind speed of 1e+06 m/s is above the limit: allowed a magnitude of at most "
     "120 m/s"),
    ({"disturbances": {"wind": {"gusts": [{"start_s": 0.1, "duration_s": 0.1, "peak_mps": [90, 90, 0]}]}}},
     "disturbances.wind.gusts[0].peak_mps: a gust peak of 127.279 m/s is above the limit"),
    ({"sensors": {"rtk": {"latency_s": 0.0005}}},
     "sensors.rtk.latency_s: 0.0005 s is not a whole number of physics ticks at 1000 Hz (allowed: multiples of "
     "0.001 s)"),
    ({"interference": [{"kind": "delay", "target": "baro", "start_s": 0.1, "duration_s": 0.1, "extra_s": 0.0003}]},
     "interference[0].extra_s: 0.0003 s is not a whole number of physics ticks at 1000 Hz (allowed: multiples of "
     "0.001 s)"),
    ({"rates_hz": RATES_50, "disturbances": {"wind": {"rate_hz": 50}}},  # the default latencies at 50 Hz
     "sensors.rtk.latency_s: 0.11 s is not a whole number of physics ticks at 50 Hz (allowed: multiples of 0.02 s)"),
    ({"rates_hz": {name: 7 for name in RATES_50}, "disturbances": {"wind": {"rate_hz": 7}}},
     "sensors.rtk.latency_s: 0.11 s is not a whole number of physics ticks at 7 Hz (allowed: multiples of "
     "0.142857 s)"),
    ({"disturbances": {"wind": {"rate_hz": 300}}},
     "disturbances.wind.rate_hz: 300 Hz does not divide the physics rate 1000 Hz (allowed: a divisor of 1000)"),
    ({"vehicle": {"hold_s": 0.05, "start_pos_m": [0, 0, -5]}},
     "vehicle.start_pos_m: z = -5 m puts the vehicle's feet in the ground (they are 0.112 m below the body origin "
     "of scene.xml): allowed z >= 0.112 m, or vehicle.start_on_ground: true"),
    ({"vehicle": {"hold_s": 0.05, "start_pos_m": [0, 0, 0.05]}}, "vehicle.start_pos_m: z = 0.05 m puts"),
    ({"duration_s": 2.0, "vehicle": {"hold_s": 5.0}},
     "vehicle.hold_s: 5 s is not shorter than the flight (duration_s 2 s): the vehicle would never fly; "
     "allowed < 2 s"),
    ({"duration_s": 0.3, "vehicle": {"hold_s": 0.3}}, "vehicle.hold_s: 0.3 s is not shorter than the flight"),
    ({"duration_s": 1e-3, "vehicle": {"hold_s": 0.0},
      "estimator": {"ekf": {"align_s": 0.0}, "complementary": {"align_s": 0.0}}},
     "duration_s: 0.001 s leaves 0.001 s of flight after vehicle.hold_s (0 s), less than one period of the slowest "
     "rate (rates_hz.gnss: 10 Hz, 0.1 s), which would never update: allowed >= 0.1 s"),
]


@pytest.mark.parametrize("command", ["check", "run"])
@pytest.mark.parametrize(("section", "expected"), REFUSED, ids=lambda x: str(x)[:40])
def test_a_scenario_the_flight_cannot_take_is_refused_at_load(tmp_path, capsys, no_flight, command, section, expected):
    path = _short(tmp_path, **section)
    assert main([command, str(path), *(["--out", str(tmp_path / "o")] if command == "run" else [])]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {expected}" in err and "Traceback" not in err


@pytest.mark.parametrize("section", [
    {"vehicle": {"hold_s": 0.05, "start_on_ground": True, "start_pos_m": [0, 0, -5]}},  # z is the model's then
    {"vehicle": {"hold_s": 0.05, "start_pos_m": [0, 0, 0.112]}},  # standing on its feet
    {"duration_s": 0.15},  # 0.1 s of flight after the hold: one GNSS period
    {"disturbances": {"pushes": [{"start_s": 0.1, "duration_s": 0.1, "force_n": [0, 0, 1000]}],
                      "wind": {"mean_mps": [120, 0, 0]}}},
])
def test_the_limits_themselves_are_allowed(tmp_path, section):
    load_scenario(_short(tmp_path, **section))


# --- options and output folders --------------------------------------------------------------------------


def test_a_negative_seed_is_bad_input(tmp_path, capsys, no_flight):
    err = _exit_2(["run", str(_short(tmp_path)), "--seed", "-1", "--out", str(tmp_path / "o")], capsys)
    assert "--seed -1: allowed values are an integer in [0," in err


def test_compare_with_no_workers_is_bad_input(tmp_path, capsys, no_flight):
    err = _exit_2(["compare", str(_short(tmp_path)), "--workers", "0", "--out", str(tmp_path / "o")], capsys)
    assert "--workers 0: allowed values are an integer >= 1" in err


def _bad_out(tmp_path: Path, kind: str) -> tuple[Path, str]:
    """An output folder that cannot be used, and what the message must say."""
    if kind == "file":
        (tmp_path / "f").write_text("x")
        return tmp_path / "f", "is a file, not a folder"
    if kind == "under a file":
        (tmp_path / "f").write_text("x")
        return tmp_path / "f" / "out", "is a file, not a folder"
    if kind == "dangling symlink":
        (tmp_path / "link").symlink_to(tmp_path / "gone")
        return tmp_path / "link", "a symbolic link to"
    return Path("/proc/uavctl-read-only"), "cannot write there"  # read-only for root too


@pytest.mark.parametrize("kind", ["file", "under a file", "dangling symlink", "read-only"])
@pytest.mark.parametrize("command", ["run", "compare", "batch", "replay"])
def test_an_unusable_out_is_bad_input_before_flying(tmp_path, capsys, no_flight, kind, command):
    out, why = _bad_out(tmp_path, kind)
    target = str(PX4_LOG) if command == "replay" else str(_short(tmp_path))
    err = _exit_2([command, target, "--out", str(out)], capsys)
    assert f"--out {out}: " in err and why in err


def test_report_into_an_unwritable_folder_is_bad_input(capsys):
    assert "DIR /proc/self: cannot write there" in _exit_2(["report", "/proc/self"], capsys)


def test_a_second_batch_into_the_same_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    # GIVEN a batch writing into out (holding its lock)
    with batch._locked(out):
        # WHEN another batch starts there THEN it is refused, and flies nothing
        err = _exit_2(["batch", str(_short(tmp_path)), "--out", str(out), "--quiet"], capsys)
    assert f"--out {out}: another batch is writing into this folder (pid {os.getpid()})" in err
    assert not (out / "summary.csv").exists()


def test_a_later_smaller_batch_keeps_the_earlier_rows(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from test_batch import fake_run, write_scenario

    a, b = write_scenario(tmp_path / "a.yaml", "alpha"), write_scenario(tmp_path / "b.yaml", "beta")
    out = tmp_path / "out"
    with ThreadPoolExecutor(1) as ex:
        batch.run_batch(batch.plan_runs([a, b], seeds=2), out, ex, run_fn=fake_run, progress=batch.LineProgress(
            open(os.devnull, "w")))  # noqa: SIM115
        second = batch.run_batch(batch.plan_runs([b], seeds=1), out, ex, run_fn=fake_run,
                                 progress=batch.LineProgress(open(os.devnull, "w")))  # noqa: SIM115
    assert [r["run_id"] for r in second.rows] == ["beta/adrc-ekf-s0"]
    on_disk = [r["run_id"] for r in batch.read_summary(out)]
    assert on_disk[0] == "beta/adrc-ekf-s0"
    assert sorted(on_disk) == ["alpha/adrc-ekf-s0", "alpha/adrc-ekf-s1", "beta/adrc-ekf-s0", "beta/adrc-ekf-s1"]
    assert len((out / "summary.csv").read_text().splitlines()) == 5
    assert len(json.loads((out / "batch.json").read_text())["runs"]) == 4


def test_sigterm_stops_a_batch_with_its_summary_up_to_date(tmp_path):
    scn = _short(tmp_path)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "uavctl.cli", "batch", str(scn), "--seeds", "40", "--workers",
                             "1", "--no-recording", "--quiet", "--out", str(out)], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while len(list(out.glob("*/*/result.json"))) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    finished = sorted(p.parent.relative_to(out).as_posix() for p in out.glob("*/*/result.json"))
    assert 2 <= len(finished) < 40
    assert sorted(r["run_id"] for r in batch.read_summary(out)) == finished


# --- stray files, start-up, the viewer ------------------------------------------------------------------


def test_mujoco_warnings_leave_no_log_file_in_the_current_folder(tmp_path):
    script = textwrap.dedent("""\
        import warnings
        import numpy as np
        from uavctl.mujoco_env import MujocoWarning, mujoco
        from uavctl.plant import Plant
        plant = Plant()
        plant.data.qpos[0] = np.nan
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            mujoco.mj_step(plant.model, plant.data)
        print([(w.category is MujocoWarning, str(w.message)[:30]) for w in seen])
        """)
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, check=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert "(True, 'MuJoCo: Nan, Inf or huge value" in done.stdout
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv", [["--help"], ["check", "scenarios/paper_fig8_pitch_step.yaml"]])
def test_help_and_check_do_not_import_the_heavy_libraries(argv):
    script = ("import sys, runpy\nsys.argv = ['uavctl', *sys.argv[1:]]\n"
              "try:\n    runpy.run_module('uavctl.cli', run_name='__main__')\nexcept SystemExit:\n    pass\n"
              f"print('loaded:', sorted(m for m in {HEAVY!r} if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", script, *argv], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert "loaded: []" in done.stdout, done.stdout + done.stderr
    if argv == ["--help"]:
        assert "mujoco" not in done.stdout  # (check compiles the vehicle model, so it imports MuJoCo)


def test_view_refuses_a_file_that_is_not_a_recording(tmp_path, capsys):
    (tmp_path / "flight.rrd").write_text("not a recording")
    assert "not a Rerun recording" in _exit_2(["view", str(tmp_path)], capsys)


def test_view_without_a_display_serves_the_web_viewer_and_sigterm_stops_it(tmp_path, capsys, monkeypatch):
    from uavctl import viewer

    (tmp_path / "flight.rrd").write_bytes(viewer.RRD_MAGIC + b"\0" * 16)
    pid_file = tmp_path / "viewer.pid"
    # a stand-in viewer that starts a child of its own, as the rerun binary does
    monkeypatch.setattr(viewer, "viewer_command", lambda rrd, web, *ports: [
        "sh", "-c", f"sleep 300 & echo $! > {pid_file}; wait"])
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    timer = threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    assert main(["view", str(tmp_path)]) == 130
    out = capsys.readouterr().out
    assert "serving the Rerun web viewer (no display found" in out and "open http://127.0.0.1:9090" in out
    child = int(pid_file.read_text())
    for _ in range(50):
        if not Path(f"/proc/{child}").exists() or "zombie" in Path(f"/proc/{child}/status").read_text().lower():
            break
        time.sleep(0.1)
    else:
        pytest.fail("the viewer's own child outlived `uavctl view`")


# --- reports and tables ------------------------------------------------------------------------------


def test_worst_runs_of_a_pitch_step_are_ranked_by_pitch():
    from uavctl.report import Run, worst_runs

    def run(controller: str, pitch_rms: float, alt_rms: float) -> Run:
        metrics = {"pitch": {"rms_error": pitch_rms, "step": {"t_s": 1.0, "from": 0.0, "to": 5.0}},
                   "roll": {"rms_error": 9.0, "step": None}, "altitude": {"rms_error": alt_rms, "step": None}}
        return Run({"controller": controller, "outcome": "ok", "metrics": metrics}, Path(controller))

    runs = [run("pid", 0.5, 0.9), run("adrc", 1.5, 0.1), run("ladrc", 1.0, 0.5)]
    metric, worst = worst_runs(runs, n=3)
    assert metric == "metrics.pitch.rms_error"
    assert [r.result["controller"] for r in worst] == ["adrc", "ladrc", "pid"]


def test_a_metric_some_seeds_lack_shows_how_many_it_comes_from():
    from uavctl.compare import format_table, table_rows
    from uavctl.report_table import mean_std

    assert mean_std([1.0, None, 3.0]) == "2 ± 1.4 (n=2)"
    assert mean_std([2.5, None, None]) == "2.5 (n=1)"
    assert mean_std([1.0, 3.0]) == "2 ± 1.4"
    results = [{"controller": "pid", "estimator": "ekf", "seed": 1, "outcome": "ok",
                "metrics": {"pitch": {"overshoot_pct": 4.0}}},
               {"controller": "pid", "estimator": "ekf", "seed": 2, "outcome": "crashed",
                "metrics": {"pitch": {"overshoot_pct": None}}}]
    rows = table_rows(results, [1, 2], "pid")
    over = next(r for r in rows if r["metric"] == "pitch overshoot %")
    assert (over["n"], over["missing"], over["mean"]) == (1, 1, 4.0)  # the row stays, with its count
    assert "pitch overshoot %" in format_table(rows)


def test_report_prints_the_files_it_wrote(tmp_path, capsys):
    from test_report import make_run

    for seed in range(2):
        make_run(tmp_path, "pitch", "pid", seed, pitch=True)
    assert main(["report", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {tmp_path / 'report.md'} and 1 figures in {tmp_path / 'figures'}:" in out
    assert "  fig8_pitch_pitch.png" in out


def test_replay_prints_the_files_it_wrote(tmp_path, capsys):
    assert main(["replay", str(PX4_LOG), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {tmp_path / 'replay.json'}, {tmp_path / 'replay.rrd'} and {tmp_path / 'replay.png'}" in out


def test_the_pyproject_licence_is_an_spdx_expression():
    import tomllib

    doc = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert doc["project"]["license"] == "MIT"
    assert any(r.replace(" ", "").startswith("setuptools>=77") for r in doc["build-system"]["requires"])


def test_code_comments_cite_documents_in_the_repository():
    for folder in ("uavctl", "tests", "tools"):
        for path in (ROOT / folder).rglob("*.py"):
            text = path.read_text(encoding="utf-8")
            outside = ("DESIGN" + " section", "shared/" + "data")  # (split, so this file does not match)
            assert not any(o in text for o in outside), path
    assert "## 5. Physical defaults" in (ROOT / "docs" / "design.md").read_text()


def test_the_readme_performance_block_is_the_recorded_measurement():
    import importlib.util

    spec = importlib.util.spec_from_file_location("perf_doc", ROOT / "tools" / "perf_doc.py")
    perf_doc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(perf_doc)
    doc = json.loads(perf_doc.RECORD.read_text())
    assert len(doc["ratios"]) == len(doc["raw_rtf"]) == len(doc["full_rtf"]) == doc["repeats"]
    assert doc["cpu"] and doc["date"]
    assert docblock.read(perf_doc.README.read_text(), perf_doc.BLOCK) == perf_doc.render(doc)


def test_the_readme_states_the_limits_the_reader_applies():
    from uavctl.safe_yaml import MAX_NODES

    text = " ".join((ROOT / "README.md").read_text().split())
    assert f"at most {MAX_BYTES // 1_000_000} MB, nested at most {MAX_DEPTH} levels" in text
    assert f"at most {MAX_NODES:,} values" in text


# --- harden3: YAML 1.2 core schema, ... (a separate block: another helper also adds tests above) ---------


def test_yaml_scalars_resolve_as_the_yaml_1_2_core_schema():
    text = ("a: 1:30\nb: 010\nc: 0o10\nd: 0x10\ne: yes\nf: off\ng: True\nh: FALSE\ni: 1_000\nj: -7\nk: +3\n"
            "l: 2024-01-02\nm: ~\nn: null\no: .NaN\np: -.inf\nq: 0b11\nr: 5.\ns: on\n")
    data = parse_yaml(text, "x.yaml")
    assert data == {"a": "1:30", "b": 10, "c": 8, "d": 16, "e": "yes", "f": "off", "g": True, "h": False,
                    "i": "1_000", "j": -7, "k": 3, "l": "2024-01-02", "m": None, "n": None, "o": data["o"],
                    "p": float("-inf"), "q": "0b11", "r": 5.0, "s": "on"}
    assert data["o"] != data["o"]  # NaN
    assert all(type(data[k]) is int for k in "bcdjk") and type(data["r"]) is float
    assert parse_yaml("on: 1\nyes: 2\n", "x.yaml") == {"on": 1, "yes": 2}  # keys too (1.1 made them True)


def test_check_refuses_a_yaml_1_1_sexagesimal_duration_and_reads_1_2_octal(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text("name: s\nduration_s: 1:30\n")
    assert main(["check", str(path)]) == 2  # YAML 1.1 read this as 90 s
    assert "duration_s" in capsys.readouterr().err
    path.write_text("name: s\nduration_s: 3\nseed: 0o10\n")
    assert load_scenario(path).seed == 8
    path.write_text("name: s\nduration_s: 3\nseed: 010\n")
    assert load_scenario(path).seed == 10
