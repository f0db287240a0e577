"""The command line, in-process and as a subprocess: exit codes, messages, files written."""

import json
import subprocess
import sys
from pathlib import Path

import yaml

from uavctl.cli import main

FIXTURES = Path(__file__).resolve().parent / "fixtures"
SHORT = {
    "name": "cli_short",
    "duration_s": 2.0,
    "seed": 1,
    "vehicle": {"start_pos_m": [0.0, 0.0, 2.0]},
    "setpoints": {"attitude": [{"t_s": 1.2, "pitch_deg": 5.0}], "altitude": [{"t_s": 0.0, "z_m": 2.0}]},
}


def _scenario(tmp_path: Path) -> Path:
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SHORT))
    return path


def test_run_writes_the_run_directory(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(_scenario(tmp_path)), "--controller", "pid", "--seed", "3", "--out", str(out)]) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["controller"] == "pid" and result["seed"] == 3 and result["estimator"] == "ekf"
    assert result["outcome"] == "ok" and result["outcome_time_s"] is None
    assert result["metrics"]["pitch"]["overshoot_pct"] is not None
    assert "height_rms_error_m" in result["metrics"]["estimate"]
    assert result["provenance"]["scenario_sha256"]
    assert result["provenance"]["versions"]["mujoco"].startswith("4.")
    assert (out / "flight.npz").stat().st_size > 0 and (out / "flight.rrd").stat().st_size > 0
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))
    assert "outcome=ok" in capsys.readouterr().out


def test_compare_writes_csv_and_json(tmp_path, capsys):
    out = tmp_path / "cmp"
    args = ["compare", str(_scenario(tmp_path)), "--controllers", "pid,adrc", "--seeds", "2", "--out", str(out)]
    assert main(args) == 0
    table = capsys.readouterr().out
    assert "pid" in table and "adrc" in table and "95% CI" in table
    rows = json.loads((out / "compare.json").read_text())["rows"]
    assert {(r["controller"], r["n"] + r["missing"]) for r in rows} == {("pid", 2), ("adrc", 2)}
    # numbers in their own columns; ADRC gets its paired difference to the baseline (PID), seed by seed
    over = {r["controller"]: r for r in rows if r["metric"] == "pitch overshoot %"}
    assert isinstance(over["pid"]["mean"], float) and over["pid"]["baseline"] is None
    assert over["adrc"]["baseline"] == "pid" and over["adrc"]["diff_n"] == 2
    assert over["adrc"]["diff_ci_low"] <= over["adrc"]["diff_mean"] <= over["adrc"]["diff_ci_high"]
    header = (out / "compare.csv").read_text().splitlines()[0]
    assert header.startswith("controller,estimator,metric,path,n,missing,mean,std,baseline,diff_n")


def test_bad_input_exits_2_with_a_message(tmp_path, capsys):
    assert main(["run", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml: cannot read" in capsys.readouterr().err
    assert main(["run", str(FIXTURES / "bad_model.yaml"), "--out", str(tmp_path / "x")]) == 2
    assert "no_such_model.xml" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "nothing")]) == 2
    assert main(["replay", str(tmp_path / "nothing.ulg")]) == 2


def test_subprocess_exit_codes(tmp_path):
    ok = subprocess.run(
        [sys.executable, "-m", "uavctl.cli", "run", str(_scenario(tmp_path)), "--no-recording",
         "--out", str(tmp_path / "sub")],
        capture_output=True, text=True,
    )
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "sub" / "result.json").exists() and not (tmp_path / "sub" / "flight.rrd").exists()
    bad = subprocess.run(
        [sys.executable, "-m", "uavctl.cli", "check", str(FIXTURES / "bad_unknown_key.yaml")],
        capture_output=True, text=True,
    )
    assert bad.returncode == 2
    assert "interference[1].strat_s" in bad.stderr and "Traceback" not in bad.stderr
    usage = subprocess.run([sys.executable, "-m", "uavctl.cli", "run", "x.yaml", "--controller", "lqr"],
                           capture_output=True, text=True)
    assert usage.returncode == 2 and "allowed values are adrc, ladrc, pid" in usage.stderr


def test_crashed_flight_is_a_completed_run(tmp_path):
    spec = dict(SHORT, disturbances={"pushes": [{"start_s": 1.2, "duration_s": 0.5, "torque_nm": [3.0, 0, 0]}]})
    path = tmp_path / "crash.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert main(["run", str(path), "--no-recording", "--out", str(tmp_path / "c")]) == 0
    result = json.loads((tmp_path / "c" / "result.json").read_text())
    assert result["outcome"] == "crashed" and result["outcome_time_s"] > 1.2 and "tilt" in result["outcome_cause"]


def test_live_without_a_reachable_viewer_is_a_clear_error(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    assert main(["run", str(_scenario(tmp_path)), "--live-url", url, "--out", str(tmp_path / "l")]) == 2
    assert "no Rerun viewer at" in capsys.readouterr().err


def test_a_rerun_into_the_same_folder_leaves_none_of_the_earlier_runs_outputs(tmp_path, capsys):
    scenario, out = _scenario(tmp_path), tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out)]) == 0
    assert (out / "flight.rrd").is_file()
    (out / "error.txt").write_text("a batch's traceback from an earlier attempt")
    (out / "notes.txt").write_text("the user's own file")
    assert main(["run", str(scenario), "--out", str(out), "--no-recording"]) == 0
    assert not (out / "flight.rrd").exists() and not (out / "error.txt").exists()  # not from this flight
    assert (out / "notes.txt").read_text() == "the user's own file"
    assert json.loads((out / "result.json").read_text())["files"]["recording"] is None


def test_a_full_disk_is_a_message_and_leaves_no_truncated_recording(tmp_path, capsys, monkeypatch):
    """ENOSPC while writing the recording (Python writes it: Rerun's own file sink reports nothing and
    hangs on a full disk): exit 1 with the folder and the reason, no traceback, no file under its final
    name, no earlier result.json that could be taken for this run's."""
    import errno

    scenario, out = _scenario(tmp_path), tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--no-recording"]) == 0
    real_write = Path.write_bytes

    def full(self, data):
        if self.name.startswith(".flight.rrd."):
            real_write(self, data[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(self, data)

    monkeypatch.setattr(Path, "write_bytes", full)
    capsys.readouterr()
    assert main(["run", str(scenario), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"uavctl: {out}: cannot write the run's outputs (No space left on device)" in err
    assert "Traceback" not in err
    assert not (out / "flight.rrd").exists() and not (out / "result.json").exists()
    assert not list(out.glob(".*.tmp"))


def test_estimator_choices_name_truth_and_a_sweep_given_to_run_points_to_batch(tmp_path, capsys):
    import pytest

    with pytest.raises(SystemExit) as exit_:
        main(["run", str(_scenario(tmp_path)), "--estimator", "nosuch"])
    assert exit_.value.code == 2
    assert "allowed values are ekf, complementary, raw, truth, or module:Class" in capsys.readouterr().err
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("scenarios: [short.yaml]\ncontrollers: [pid, adrc]\n")
    assert main(["run", str(sweep)]) == 2
    err = capsys.readouterr().err
    assert f"{sweep}: a batch sweep file" in err and f"uavctl batch {sweep}" in err and "unknown key" not in err
