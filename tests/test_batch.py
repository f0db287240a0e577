"""Batch runs: sweep validation and expansion, failure isolation, timeouts, resume, Ctrl-C, the summary,
and real short flights on a local process pool and on a real local Dask cluster with identical metrics."""

from __future__ import annotations

import ctypes
import dataclasses
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from uavctl import batch
from uavctl.atomic import write_json
from uavctl.cli import main as cli_main

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
UAVCTL = [sys.executable, "-m", "uavctl.cli"]
FAIL_SEED = 2  # the fake run raises for this seed
SLOW_SEED = 3  # the fake run never ends for this seed (until its timeout)


# --- fakes (module level: they must pickle into process-pool workers) -------------------------------


def fake_run(scn, out_dir, controller, estimator, seed, recording=True, live=False, scenario_file=None):
    """Writes a result.json like runner.run_to_dir, with metrics that depend on what was flown."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if seed == FAIL_SEED:
        raise RuntimeError(f"motor 3 fell off ({scn.name})")
    if seed == SLOW_SEED:
        while True:  # a run that hangs (in Python code, as a stuck flight loop would)
            time.sleep(0.01)
    result = {
        "scenario": scn.name, "scenario_file": scenario_file, "controller": controller,
        "estimator": estimator, "seed": seed, "outcome": "crashed" if controller == "pid" else "ok",
        "outcome_time_s": 1.0 if controller == "pid" else None, "outcome_cause": "",
        "metrics": {"pitch": {"overshoot_pct": 10.0 * seed + scn.duration_s, "steps": [{"t_s": 1.0}]},
                    "flight": {"pid": controller == "pid"}},
        "provenance": {"scenario_sha256": scn.source_hash, "pid": os.getpid()},
        "files": {"timeseries": "flight.npz", "recording": "flight.rrd" if recording else None},
    }
    if recording:
        (out_dir / "flight.rrd").write_bytes(b"rrd")
    write_json(out_dir / "result.json", result)
    return result


def slow_fake_run(scn, out_dir, controller, estimator, seed, recording=True, live=False, scenario_file=None):
    time.sleep(0.3)
    return fake_run(scn, out_dir, controller, estimator, seed, recording, live, scenario_file)


def blas_threads() -> list[int]:
    """Thread counts of the OpenBLAS libraries loaded in this process (numpy's, scipy's)."""
    out = []
    for line in Path("/proc/self/maps").read_text().splitlines():
        if "openblas" in line.lower() and line.split()[-1].startswith("/"):
            lib = ctypes.CDLL(line.split()[-1])
            for name in ("openblas_get_num_threads", "scipy_openblas_get_num_threads64_",
                         "scipy_openblas_get_num_threads"):
                if hasattr(lib, name):
                    out.append(getattr(lib, name)())
                    break
    return sorted(set(out))


# --- helpers --------------------------------------------------------------------------------------------


def write_scenario(path: Path, name: str, duration_s: float = 2.0, extra: str = "") -> Path:
    path.write_text(f"name: {name}\nduration_s: {duration_s}\nseed: 0\n{extra}", encoding="utf-8")
    return path


def write_sweep(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture
def two_scenarios(tmp_path) -> tuple[Path, Path]:
    return write_scenario(tmp_path / "a.yaml", "alpha"), write_scenario(tmp_path / "b.yaml", "beta")


@pytest.fixture
def sweep(tmp_path, two_scenarios) -> Path:
    return write_sweep(tmp_path / "sweep.yaml", """\
scenarios: [a.yaml, b.yaml]
controllers: [pid, adrc]
estimators: [ekf]
seeds: [0, 2, 5]
overrides: {duration_s: 1.5}
grid:
  vehicle.crash_tilt_deg: [60.0, 70.0]
""")


@pytest.fixture
def pool():
    with ProcessPoolExecutor(2) as ex:
        yield ex


class Recorder:
    """A Progress that remembers what it was told, and how many summary rows were on disk each time."""

    def __init__(self, out: Path) -> None:
        self.out, self.rows, self.on_disk, self.notes = out, [], [], []
        self.total = self.skipped = None

    def start(self, total, skipped):
        self.total, self.skipped = total, skipped

    def advance(self, row):
        self.rows.append(row)
        self.on_disk.append(len(batch.read_summary(self.out)))

    def note(self, text):
        self.notes.append(text)

    def close(self):
        pass


# --- the sweep file -----------------------------------------------------------------------------------


def test_sweep_expands_to_every_combination_with_stable_ids(sweep):
    runs = batch.plan_runs([sweep])
    assert len(runs) == 2 * 2 * 3 * 2
    ids = [r.run_id for r in runs]
    assert len(set(ids)) == len(ids)
    assert ids == [r.run_id for r in batch.plan_runs([sweep])]
    first = runs[0]
    assert first.run_id.startswith("alpha/pid-ekf-s0-")
    assert first.scenario.duration_s == 1.5  # the sweep-wide override
    assert {r.scenario.vehicle.crash_tilt_deg for r in runs} == {60.0, 70.0}
    assert {r.params["vehicle.crash_tilt_deg"] for r in runs} == {60.0, 70.0}
    # the override hash separates the grid points; seeds, controllers and scenarios are in the id
    assert len({r.run_id.rsplit("-", 1)[1] for r in runs}) == 2


def test_seeds_count_from_the_command_line_replaces_the_file(sweep):
    runs = batch.plan_runs([sweep], seeds=2)
    assert sorted({r.seed for r in runs}) == [0, 1]


def test_scenario_files_run_with_their_own_controller_and_seeds(two_scenarios):
    runs = batch.plan_runs(list(two_scenarios), seeds=3)
    assert [r.run_id for r in runs[:3]] == [f"alpha/adrc-ekf-s{s}" for s in range(3)]
    assert len(runs) == 6


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("scenarios: [a.yaml]\nseedz: 3\n", r"sweep.yaml: seedz: unknown key; allowed keys: name, "),
        ("scenarios: [a.yaml]\ncontrollers: [pid, pd]\n",
         r"sweep.yaml: controllers\[1\]: .*unknown attitude controller 'pd'; allowed: adrc"),
        ("scenarios: [a.yaml]\nseeds: 0\n", r"sweep.yaml: seeds: Input should be greater than or equal to 1"),
        ("scenarios: [a.yaml]\ngrid: {duration_s: []}\n", r"sweep.yaml: grid.duration_s: List should have"),
        ("scenarios: []\n", r"sweep.yaml: scenarios: List should have at least 1 item"),
        ("scenarios: [a.yaml]\nrun_timeout_s: -1\n", r"sweep.yaml: run_timeout_s: Input should be greater"),
    ],
)
def test_bad_sweep_files_name_the_file_and_the_key_path(tmp_path, two_scenarios, text, expected):
    path = write_sweep(tmp_path / "sweep.yaml", text)
    with pytest.raises(batch.SweepError, match=expected):
        batch.plan_runs([path])


def test_bad_overrides_name_the_sweep_the_scenario_and_the_key_path(tmp_path, two_scenarios):
    path = write_sweep(tmp_path / "sweep.yaml", "scenarios: [a.yaml, b.yaml]\n"
                       "grid: {vehicle.crash_tilt_deg: [45.0, 500.0], vehicle.wheels: [4]}\n")
    with pytest.raises(batch.SweepError) as err:
        batch.plan_runs([path])
    msg = str(err.value)
    assert "sweep.yaml: scenarios[0] with vehicle.crash_tilt_deg=500.0" in msg
    assert "a.yaml: vehicle.crash_tilt_deg: Input should be less than or equal to 180" in msg
    assert "b.yaml: vehicle.wheels: unknown key" in msg


def test_cli_exits_2_on_a_bad_sweep_before_any_run(tmp_path, two_scenarios, capsys):
    path = write_sweep(tmp_path / "sweep.yaml", "scenarios: [a.yaml, missing.yaml]\n")
    out = tmp_path / "out"
    assert cli_main(["batch", str(path), "--out", str(out), "--quiet"]) == 2
    assert "missing.yaml: cannot read the scenario file" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(("option", "message"), [
    (["--workers", "0"], "--workers 0: must be at least 1"),
    (["--seeds", "0"], "--seeds 0: must be at least 1"),
    (["--run-timeout", "0"], "--run-timeout 0.0: must be > 0 seconds"),
])
def test_cli_exits_2_on_bad_options(tmp_path, two_scenarios, capsys, option, message):
    assert cli_main(["batch", str(two_scenarios[0]), "--out", str(tmp_path / "out"), *option]) == 2
    assert message in capsys.readouterr().err


def test_progress_bar_counts_runs_and_failures():
    stream = io.StringIO()
    bar = batch.BarProgress(stream)
    bar.start(3, 2)
    for status in ("done", "error", "done"):
        bar.advance({"status": status})
    bar.close()
    text = stream.getvalue()
    assert "batch (2 already done)" in text and "3/3" in text and "failed=1" in text


def test_duplicate_run_ids_are_refused(tmp_path, two_scenarios):
    twin = write_scenario(tmp_path / "twin.yaml", "alpha")
    with pytest.raises(batch.SweepError, match="run alpha/adrc-ekf-s0 also comes from"):
        batch.plan_runs([two_scenarios[0], twin])


# --- the machinery, on a process pool with a fake flight --------------------------------------------


def test_a_failing_run_becomes_a_row_and_the_others_finish(tmp_path, two_scenarios, pool):
    runs = batch.plan_runs(list(two_scenarios), seeds=3)  # seeds 0, 1, 2: seed 2 fails
    out = tmp_path / "out"
    result = batch.run_batch(runs, out, pool, run_fn=fake_run, progress=Recorder(out))
    assert result.failed == 2 and len(result.rows) == 6 and not result.interrupted
    rows = {r["run_id"]: r for r in batch.read_summary(out)}
    bad = rows["alpha/adrc-ekf-s2"]
    assert bad["status"] == "error" and bad["error"] == "RuntimeError: motor 3 fell off (alpha)"
    assert "fell off" in (out / "alpha/adrc-ekf-s2/error.txt").read_text()
    assert not (out / "alpha/adrc-ekf-s2/result.json").exists()
    good = rows["beta/adrc-ekf-s1"]
    assert good["status"] == "done" and good["outcome"] == "ok"
    assert good["metrics.pitch.overshoot_pct"] == pytest.approx(12.0)
    assert good["metrics.pitch.steps[0].t_s"] == 1.0
    assert (out / "beta/adrc-ekf-s1/result.json").is_file()
    csv_lines = (out / "summary.csv").read_text().splitlines()
    assert len(csv_lines) == 7 and "metrics.pitch.overshoot_pct" in csv_lines[0]


def test_a_run_over_its_timeout_is_stopped_and_recorded(tmp_path, two_scenarios, pool):
    runs = batch.plan_runs([two_scenarios[0]], seeds=4, run_timeout_s=0.5)  # seed 3 hangs
    out = tmp_path / "out"
    t0 = time.perf_counter()
    result = batch.run_batch(runs, out, pool, run_fn=fake_run, progress=Recorder(out))
    assert time.perf_counter() - t0 < 10.0
    rows = {r["seed"]: r for r in result.rows}
    assert rows[3]["status"] == "timeout" and "0.5 s" in rows[3]["error"]
    assert 0.5 <= rows[3]["elapsed_s"] < 3.0
    assert rows[0]["status"] == rows[1]["status"] == "done"
    # the worker that ran the hung flight is free again: another batch runs on the same pool
    again = batch.run_batch(runs[:2], tmp_path / "again", pool, run_fn=fake_run, progress=Recorder(out))
    assert [r["status"] for r in again.rows] == ["done", "done"]


def test_summary_is_written_as_runs_finish(tmp_path, two_scenarios, pool):
    runs = batch.plan_runs(list(two_scenarios), seeds=2)
    out = tmp_path / "out"
    rec = Recorder(out)
    batch.run_batch(runs, out, pool, run_fn=fake_run, progress=rec, summary_every_s=0.0)
    assert rec.on_disk == [1, 2, 3, 4]
    table = pq.read_table(out / "summary.parquet")
    assert table.schema.field("seed").type == "int64"
    assert table.schema.field("metrics.pitch.overshoot_pct").type == "double"
    assert table.schema.field("metrics.flight.pid").type == "bool"


def test_resume_skips_matching_runs_and_redoes_the_rest(tmp_path, sweep, pool):
    runs = batch.plan_runs([sweep])
    out = tmp_path / "out"
    first = batch.run_batch(runs, out, pool, run_fn=fake_run, progress=Recorder(out))
    failed = {r["run_id"] for r in first.rows if r["status"] != "done"}
    assert failed and len(first.rows) == len(runs)
    inodes = {r.run_id: (out / r.run_id / "result.json").stat().st_ino
              for r in runs if r.run_id not in failed}
    # tamper with one finished run: it no longer matches and must be flown again
    victim = next(iter(inodes))
    res = json.loads((out / victim / "result.json").read_text())
    res["provenance"]["scenario_sha256"] = "0" * 64
    write_json(out / victim / "result.json", res)
    rec = Recorder(out)
    second = batch.run_batch(runs, out, pool, run_fn=fake_run, progress=rec)
    assert rec.skipped == len(inodes) - 1
    assert rec.total == len(failed) + 1
    assert {r["run_id"] for r in rec.rows} == failed | {victim}
    for rid, ino in inodes.items():
        if rid != victim:
            assert (out / rid / "result.json").stat().st_ino == ino  # untouched
    rows = {r["run_id"]: r for r in second.rows}
    assert len(rows) == len(runs)
    assert rows[victim]["resumed"] is False and rows[next(r for r in inodes if r != victim)]["resumed"]


def test_resume_redoes_runs_when_the_scenario_changes(tmp_path, two_scenarios, pool):
    out = tmp_path / "out"
    runs = batch.plan_runs([two_scenarios[0]], seeds=2)
    batch.run_batch(runs, out, pool, run_fn=fake_run, progress=Recorder(out))
    write_scenario(two_scenarios[0], "alpha", duration_s=3.0)
    rec = Recorder(out)
    result = batch.run_batch(batch.plan_runs([two_scenarios[0]], seeds=2), out, pool, run_fn=fake_run,
                             progress=rec)
    assert rec.skipped == 0 and rec.total == 2
    assert [r["metrics.pitch.overshoot_pct"] for r in result.rows] == [3.0, 13.0]


def test_resume_wants_a_recording_if_the_batch_records(tmp_path, two_scenarios, pool):
    out = tmp_path / "out"
    runs = batch.plan_runs([two_scenarios[0]], seeds=1, recording=False)
    batch.run_batch(runs, out, pool, run_fn=fake_run, progress=Recorder(out))
    rec = Recorder(out)
    batch.run_batch(batch.plan_runs([two_scenarios[0]], seeds=1), out, pool, run_fn=fake_run, progress=rec)
    assert rec.total == 1
    rec = Recorder(out)
    batch.run_batch(runs, out, pool, run_fn=fake_run, progress=rec)  # no recording wanted: one is fine
    assert rec.total == 0 and rec.skipped == 1


def test_ctrl_c_cancels_pending_runs_and_keeps_what_finished(tmp_path, two_scenarios):
    runs = batch.plan_runs(list(two_scenarios), seeds=2)
    runs += batch.plan_runs([write_scenario(tmp_path / "c.yaml", "gamma")], seeds=2)
    out = tmp_path / "out"

    class CtrlCAfterFirst(Recorder):
        """Ctrl-C as soon as the first run has finished (an event, not a timer: a loaded machine is slow)."""

        def advance(self, row):
            super().advance(row)
            if len(self.rows) == 1:
                os.kill(os.getpid(), signal.SIGINT)

    with ProcessPoolExecutor(1, initializer=batch._worker_init, initargs=(os.getpid(),)) as ex:
        result = batch.run_batch(runs, out, ex, run_fn=slow_fake_run, max_in_flight=2, progress=CtrlCAfterFirst(out))
    assert result.interrupted
    done = [r["run_id"] for r in result.rows]
    assert 1 <= len(done) < len(runs)
    assert [r["run_id"] for r in batch.read_summary(out)] == done
    for r in runs:
        assert (out / r.run_id / "result.json").is_file() == (r.run_id in done)


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="finds the libraries through /proc")
def test_pool_workers_run_blas_single_threaded():
    import scipy.linalg  # noqa: F401 (loads scipy's OpenBLAS too)

    with ProcessPoolExecutor(1, initializer=batch._worker_init, initargs=(os.getpid(),)) as ex:
        assert ex.submit(blas_threads).result() == [1]


# --- real flights ----------------------------------------------------------------------------------------

REAL_SWEEP = f"""\
scenarios: [{SCENARIOS / 'paper_fig8_pitch_step.yaml'}, {SCENARIOS / 'paper_fig7_ekf_vs_complementary.yaml'}]
controllers: [pid, adrc]
"""


def real_sweep(tmp_path: Path, duration_s: float | None, seeds: int = 3, recording: bool = False) -> Path:
    """2 paper scenarios x 2 controllers x `seeds` seeds, shortened to `duration_s` (None: full length)."""
    text = REAL_SWEEP + f"seeds: {seeds}\nrecording: {str(recording).lower()}\n"
    if duration_s is not None:
        text += f"overrides: {{duration_s: {duration_s}}}\n"
    return write_sweep(tmp_path / "real.yaml", text)


def metrics_of(out: Path) -> dict[str, dict]:
    rows = batch.read_summary(out)
    return {r["run_id"]: {k: v for k, v in r.items() if k.startswith(("metrics.", "outcome"))} for r in rows}


def same_numbers(a: dict, b: dict) -> bool:
    def eq(x, y):
        return (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)) or x == y

    return a.keys() == b.keys() and all(eq(a[k], b.get(k)) for k in a)


def _local_vs_dask(tmp_path: Path, duration_s: float | None, recording: bool = False) -> None:
    """The sweep run by run on a local pool, and on Dask by the default lockstep groups (one slot, --workers 1:
    12 runs of one key make groups of 2, each a Dask task)."""
    from uavctl.lockstep.plan import LOCKSTEP_DEFAULT, plan_groups

    spec = real_sweep(tmp_path, duration_s, recording=recording)
    if duration_s is not None:  # the full-length flights are of two durations: two keys, groups of 1
        assert {len(g) for g in plan_groups(batch.plan_runs([spec]), LOCKSTEP_DEFAULT, workers=1)} == {2}
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert cli_main(["batch", str(spec), "--workers", "2", "--out", str(local), "--quiet", "--no-lockstep"]) == 0
    distributed = pytest.importorskip("distributed")
    # started after the local pool has run, so that its threads are not forked into the pool's workers
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        cmd = ["batch", str(spec), "--scheduler", cluster.scheduler_address, "--workers", "1", "--out", str(dask),
               "--quiet"]
        assert cli_main(cmd) == 0
    a, b = metrics_of(local), metrics_of(dask)
    assert len(a) == 2 * 2 * 3
    assert all(r["status"] == "done" for r in batch.read_summary(local))
    assert any(k.startswith("metrics.pitch.") for k in next(iter(a.values())))
    for rid in a:
        assert same_numbers(a[rid], b[rid]), rid
    # different seeds give different flights (the comparison above is not comparing constants)
    assert len({json.dumps(m, sort_keys=True, default=str) for m in a.values()}) == len(a)


def test_real_sweep_same_metrics_on_local_pool_and_dask(tmp_path):
    _local_vs_dask(tmp_path, 2.0)


@pytest.mark.slow
def test_real_sweep_same_metrics_on_local_pool_and_dask_full_flights_with_recordings(tmp_path):
    _local_vs_dask(tmp_path, None, recording=True)
    assert len(list((tmp_path / "dask").rglob("flight.rrd"))) == 12


KILL_SEEDS = 6  # 2 scenarios x 2 controllers x 6 seeds: enough runs to stop a batch partway


def _wait_for_results(out: Path, n: int, proc: subprocess.Popen, timeout_s: float = 60.0) -> int:
    """Wait until n runs have their result.json (written by a rename: a file found is whole). Polled
    every 50 ms, not through the summary: that is rewritten at most once a second or so, and a fast or a
    busy machine can finish every run between two writes, leaving no run for the test to interrupt."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        done = sum(1 for _ in out.rglob("result.json"))
        if done >= n:
            return done
        time.sleep(0.05)
    raise AssertionError(f"batch did not reach {n} finished runs (rc={proc.poll()})")


# how the batch flies: the default lockstep groups (of 3 here: 24 runs of one key on one worker), or run by run
MODES = pytest.mark.parametrize("mode", [[], ["--no-lockstep"]], ids=["lockstep", "per-flight"])


def _start(spec: Path, out: Path, *extra: str) -> subprocess.Popen:
    """The batch command in its own process group."""
    return subprocess.Popen([*UAVCTL, "batch", str(spec), "--out", str(out), "--quiet", *extra],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


@MODES
def test_killed_batch_resumes_without_redoing_or_losing_runs(tmp_path, mode):
    spec = real_sweep(tmp_path, 3.0, seeds=KILL_SEEDS)
    out = tmp_path / "out"
    proc = _start(spec, out, "--workers", "1", *mode)
    try:
        _wait_for_results(out, 3, proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the batch and its workers, as a crash or `kill -9` would
        proc.communicate()
    finished = {p.parent: p.stat().st_ino for p in out.rglob("result.json")}
    assert 3 <= len(finished) < 4 * KILL_SEEDS
    proc = _start(spec, out, "--workers", "2", *mode)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    assert f"({len(finished)} from before)" in stdout
    for run_dir, ino in finished.items():
        assert (run_dir / "result.json").stat().st_ino == ino  # not flown again
    rows = batch.read_summary(out)
    assert len(rows) == 4 * KILL_SEEDS and all(r["status"] == "done" for r in rows)
    assert sum(r["resumed"] for r in rows) == len(finished)


@MODES
def test_ctrl_c_on_the_command_exits_130_with_the_summary_of_what_finished(tmp_path, mode):
    spec = real_sweep(tmp_path, 3.0, seeds=KILL_SEEDS)
    out = tmp_path / "out"
    proc = _start(spec, out, "--workers", "1", *mode)
    try:
        _wait_for_results(out, 2, proc)
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole process group
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "runs finished" in stdout
    rows = batch.read_summary(out)
    assert 2 <= len(rows) < 4 * KILL_SEEDS
    assert {r["run_dir"] for r in rows} == {str(p.parent) for p in out.rglob("result.json")}


SLOW_PLUGIN = '''
import time
import numpy as np

class Slow:  # a valid controller that takes 50 ms per update once the flight is under way
    def __init__(self, **kwargs):
        pass
    def update(self, setpoint_rad, att):
        if att.t_s > 0.1:
            time.sleep(0.05)
        return np.zeros(3)
    def reset(self):
        pass
'''


def test_a_timed_out_plugin_run_is_a_timeout_not_its_error_and_is_flown_again(tmp_path, monkeypatch):
    """A timeout is raised inside whatever code the run is in, a plug-in's update included: it must not
    become that plug-in's error (outcome `error`, status done), and a resumed batch flies the run again."""
    (tmp_path / "slowplug.py").write_text(SLOW_PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    scn = write_scenario(tmp_path / "a.yaml", "alpha")
    runs = [dataclasses.replace(r, controller="slowplug:Slow", recording=False)
            for r in batch.plan_runs([scn], seeds=1, run_timeout_s=2.0)]
    out = tmp_path / "out"
    with ThreadPoolExecutor(1) as ex:  # the deadline works in any thread
        first = batch.run_batch(runs, out, ex, progress=Recorder(out))
        [row] = first.rows
        assert row["status"] == "timeout" and row["outcome"] is None
        assert "2 s" in row["error"] and "attitude controller" not in row["error"]
        assert not (out / row["run_id"] / "result.json").exists()
        again = batch.run_batch(runs, out, ex, progress=Recorder(out))
    assert again.skipped == 0 and [r["status"] for r in again.rows] == ["timeout"]
    sys.modules.pop("slowplug", None)


def test_a_full_disk_fails_runs_not_the_batch(tmp_path, two_scenarios, monkeypatch):
    """ENOSPC in the driver (a failed run's error.txt, the summary) does not abort the batch: the rows are
    kept and the summary is written once it can be; a summary that can never be written is a WriteError."""
    import errno

    full = {"on": False}
    real_summary = batch.write_summary

    def no_space(*args, **kwargs):
        if full["on"]:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_summary(*args, **kwargs)

    def fill_disk_then_run(*args, **kwargs):
        full["on"] = True
        return fake_run(*args, **kwargs)

    class FreedAtTheEnd(Recorder):
        def advance(self, row):
            super().advance(row)
            if len(self.rows) == 3:  # the last run: the disk has room again for the final summary
                full["on"] = False

    monkeypatch.setattr(batch, "write_summary", no_space)
    monkeypatch.setattr(batch, "write_text", no_space)
    runs = batch.plan_runs([two_scenarios[0]], seeds=3)  # seed 2 fails: its traceback goes to error.txt
    out = tmp_path / "out"
    with ThreadPoolExecutor(1) as ex:
        progress = FreedAtTheEnd(out)
        result = batch.run_batch(runs, out, ex, run_fn=fill_disk_then_run, progress=progress)
        assert [r["status"] for r in result.rows] == ["done", "done", "error"]
        assert [r["seed"] for r in batch.read_summary(out)] == [0, 1, 2]
        assert any("cannot write error.txt (No space left on device)" in n for n in progress.notes)
        full["on"] = False
        with pytest.raises(batch.WriteError, match=r"cannot write the batch summary \(No space left on device\)"):
            batch.run_batch(runs, tmp_path / "out2", ex, run_fn=fill_disk_then_run, progress=Recorder(out))


ZERO_PLUGIN = '''
import numpy as np

class Zero:
    def __init__(self, **kwargs):
        pass
    def update(self, setpoint_rad, att):
        return np.zeros(3)
    def reset(self):
        pass
'''


@pytest.mark.slow  # a spawned worker starts from scratch (imports, numba kernels): about 20 s
def test_workers_in_another_folder_import_plugins_from_the_drivers_directory(tmp_path, monkeypatch):
    """A module:Class plug-in beside the user (the driver's current directory, not on sys.path) flies in a
    spawned worker that runs in another folder, as a Dask worker may: the run carries the driver's folder."""
    import multiprocessing

    (tmp_path / "zeroplug.py").write_text(ZERO_PLUGIN)
    scn = write_scenario(tmp_path / "a.yaml", "alpha")
    monkeypatch.chdir(tmp_path)
    runs = [dataclasses.replace(r, controller="zeroplug:Zero", recording=False)
            for r in batch.plan_runs([scn], seeds=1)]
    assert runs[0].plugin_dir == str(tmp_path)
    out = tmp_path / "out"
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=spawn, initializer=os.chdir, initargs=("/",)) as ex:
        result = batch.run_batch(runs, out, ex, progress=Recorder(out))
    [row] = result.rows
    assert row["status"] == "done", row["error"]
    assert json.loads((out / row["run_id"] / "result.json").read_text())["controller"] == "zeroplug:Zero"


class InterruptedRightAfterSubmit(ThreadPoolExecutor):
    """A pool where Ctrl-C comes just after the second task is handed over, before the batch notes it."""

    def __init__(self) -> None:
        super().__init__(1)
        self.submitted = 0

    def submit(self, fn, /, *args, **kwargs):
        fut = super().submit(fn, *args, **kwargs)
        self.submitted += 1
        if self.submitted == 2:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # Python runs the handler at the next bytecode of the main thread
        return fut


def test_ctrl_c_between_submit_and_in_flight_still_records_the_run(two_scenarios, tmp_path):
    runs = batch.plan_runs([two_scenarios[0]], seeds=3)
    out = tmp_path / "out"
    with InterruptedRightAfterSubmit() as ex:
        result = batch.run_batch(runs, out, ex, progress=Recorder(out))
    # the pool has shut down: every task it was handed has run, or was cancelled by the batch
    assert result.interrupted
    flown = {str(p.parent) for p in out.rglob("result.json")}
    assert flown and {r["run_dir"] for r in batch.read_summary(out)} == flown


class HandsOverOtherFutures(ThreadPoolExecutor):
    """A one-thread pool that counts the tasks it is handed; `instead(n)` may give another future for the
    n-th (1-based), which then does not run."""

    def __init__(self) -> None:
        super().__init__(1)
        self.submitted = 0

    def instead(self, n: int) -> Future | None:
        return None

    def submit(self, fn, /, *args, **kwargs):
        self.submitted += 1
        fut = self.instead(self.submitted)
        return fut if fut is not None else super().submit(fn, *args, **kwargs)


class CancelsEverySecondTask(HandsOverOtherFutures):
    """A pool that cancels every second task it is handed before it runs (as a Dask scheduler may)."""

    def instead(self, n: int) -> Future | None:
        if n % 2:
            return None
        fut: Future = Future()
        fut.cancel()
        fut.set_running_or_notify_cancel()  # as an executor does: the waiters see it done
        return fut


def test_a_task_the_executor_cancels_is_an_error_row_not_lost(two_scenarios, tmp_path):
    runs = batch.plan_runs([two_scenarios[0]], seeds=3)
    out = tmp_path / "out"
    with CancelsEverySecondTask() as ex:
        result = batch.run_batch(runs, out, ex, progress=Recorder(out))
    assert [r["status"] for r in result.rows] == ["done", "error", "done"]
    assert "CancelledError" in result.rows[1]["error"]


class CtrlCWhileReadingAResult(Future):
    """A finished task whose result is read just as a Ctrl-C lands (the signal can reach another thread
    first, so Python raises it a little later, wherever the main thread then is)."""

    def result(self, timeout=None):
        raise KeyboardInterrupt


class HandsOverOneInterruptedResult(HandsOverOtherFutures):
    """A pool whose second task is one whose result is read as a Ctrl-C lands."""

    def instead(self, n: int) -> Future | None:
        if n != 2:
            return None
        fut = CtrlCWhileReadingAResult()
        fut.set_running_or_notify_cancel()
        fut.set_result(None)
        return fut


def test_a_ctrl_c_while_a_result_is_read_interrupts_the_batch(two_scenarios, tmp_path):
    runs = batch.plan_runs([two_scenarios[0]], seeds=4)
    out = tmp_path / "out"
    with HandsOverOneInterruptedResult() as ex:
        result = batch.run_batch(runs, out, ex, progress=Recorder(out), max_in_flight=1)
    assert result.interrupted  # not an error row of that task's runs, with the batch flying on
    assert all(r["status"] != "error" for r in result.rows)
