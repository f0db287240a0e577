"""`uavctl batch` flies lockstep groups by default: what a batch guarantees run by run holds for the runs of
a group (a bad run fails alone, resume, timeouts, cancelled tasks, busy workers), and the result files are
the bytes the per-flight path writes. The engine's bit-identity is tests/test_lockstep.py's."""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import pytest
import yaml

from uavctl import batch, cli
from uavctl.lockstep import group as lockstep_group
from uavctl.lockstep.plan import LOCKSTEP_DEFAULT, TASKS_PER_WORKER
from uavctl.sweep import RunSpec

ROOT = Path(__file__).resolve().parent.parent
BASE = {
    "name": "calm", "duration_s": 1.6, "seed": 0,
    "vehicle": {"start_pos_m": [0.0, 0.0, 3.0]},
    "setpoints": {"altitude": [{"t_s": 0.0, "z_m": 3.0}], "attitude": [{"t_s": 1.2, "pitch_deg": 5.0}]},
}
# a torque kick that tips the vehicle past its crash tilt soon after the hold (1 s) ends
TILT = {"pushes": [{"start_s": 1.05, "duration_s": 0.5, "torque_nm": [3.0, 0.0, 0.0]}]}
SEEDS = 12  # x 2 controllers x 1 scenario: 24 runs of one key, in groups of 3 on one worker (8 tasks per worker)


def _sweep(tmp_path: Path, scenarios: dict[str, dict], seeds: int = SEEDS) -> Path:
    for name, data in scenarios.items():
        (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"name": "ls", "scenarios": [f"{n}.yaml" for n in scenarios],
                                     "controllers": ["pid", "adrc"], "seeds": seeds, "recording": False}))
    return sweep


class Tasks(ThreadPoolExecutor):
    """A one-thread pool that notes the run ids of each task it is handed (a lockstep group, or one run)."""

    def __init__(self) -> None:
        super().__init__(1)
        self.tasks: list[list[str]] = []

    def submit(self, fn, /, *args, **kwargs):
        runs = args[0] if fn is batch.execute_group else [args[0]]
        self.tasks.append([r.run_id for r in runs])
        return super().submit(fn, *args, **kwargs)


class Quiet:
    def start(self, total, skipped):
        pass

    def advance(self, row):
        pass

    def note(self, text):
        pass

    def close(self):
        pass


def _command(monkeypatch, pool: Tasks, argv: list[str]) -> int:
    """`uavctl batch` on `pool` (for the local process pool it would make: the flights stay in this process)."""

    @contextmanager
    def this_pool(scheduler, workers, runs):
        yield pool, 2  # as a local pool of one worker: one slot more than the workers

    monkeypatch.setattr(batch, "open_executor", this_pool)
    return cli.main(["batch", *argv, "--quiet"])


def _files(out: Path) -> dict[str, bytes]:
    """Every result.json and flight.npz under `out`, by path."""
    return {p.relative_to(out).as_posix(): p.read_bytes()
            for p in sorted(out.rglob("*")) if p.name in ("result.json", "flight.npz")}


def test_batch_groups_by_default_with_the_bytes_of_no_lockstep_and_resumes_a_stopped_batch(tmp_path, monkeypatch):
    sweep = _sweep(tmp_path, {"calm": BASE})
    pools = {}
    for name, flags in (("default", []), ("two", ["--lockstep", "2"]), ("solo", ["--no-lockstep"])):
        pools[name] = Tasks()
        with pools[name]:
            assert _command(monkeypatch, pools[name], [str(sweep), "--out", str(tmp_path / name), *flags]) == 0
    assert sorted(len(t) for t in pools["default"].tasks) == [3] * 8  # 8 tasks per worker, at most 16 runs each
    assert sorted(len(t) for t in pools["two"].tasks) == [2] * 12
    assert sorted(len(t) for t in pools["solo"].tasks) == [1] * 24
    files = _files(tmp_path / "solo")
    assert len(files) == 2 * 2 * SEEDS
    assert _files(tmp_path / "default") == files == _files(tmp_path / "two")
    # a batch stopped partway (its runs in the air lost), then run again: only the missing runs fly
    out = tmp_path / "default"
    lost = sorted([*(f"calm/adrc-ekf-s{s}" for s in range(SEEDS)), *(f"calm/pid-ekf-s{s}" for s in range(8, 12))])
    for run_id in lost:
        (out / run_id / "result.json").unlink()
    kept = {p: p.stat().st_ino for p in out.rglob("result.json")}
    again = Tasks()
    with again:
        assert _command(monkeypatch, again, [str(sweep), "--out", str(out)]) == 0
    assert sorted(r for t in again.tasks for r in t) == lost
    assert sorted(len(t) for t in again.tasks) == [2] * 8  # the runs left, in groups
    assert {p: p.stat().st_ino for p in kept} == kept  # not flown again
    assert _files(out) == files
    rows = batch.read_summary(out)
    assert len(rows) == 24 and sum(r["resumed"] for r in rows) == 8 and all(r["status"] == "done" for r in rows)


def test_a_group_records_its_runs_and_a_batch_that_records_resumes_them(tmp_path):
    runs = [r for r in batch.plan_runs([_sweep(tmp_path, {"calm": {**BASE, "duration_s": 1.2}}, seeds=2)])
            if r.controller == "adrc"]
    runs = [RunSpec(r.run_id, r.scenario_file, r.scenario, r.controller, r.estimator, r.seed) for r in runs]
    assert all(r.recording for r in runs)
    statuses = batch.execute_group(runs, str(tmp_path / "out"))
    assert [s["status"] for s in statuses] == ["done", "done"]
    for run in runs:
        assert (tmp_path / "out" / run.run_id / "flight.rrd").stat().st_size > 0
        assert batch.finished_result(tmp_path / "out" / run.run_id, run) is not None  # a resumed batch skips it


UNBUILDABLE_SEED, RAISING_SEED = 2, 5


class FaultyFlight(lockstep_group.LockstepFlight):
    """A lockstep flight that cannot be built for one seed, and whose stages raise mid-flight for another."""

    def __init__(self, scn, controller, estimator, seed):
        if seed == UNBUILDABLE_SEED:
            raise RuntimeError("motor 3 is missing")
        super().__init__(scn, controller, estimator, seed)

    def _visitor(self):
        visit = super()._visitor()
        if self.seed != RAISING_SEED:
            return visit

        def broken(k: int) -> bool:
            if k > 1000:  # just after the hold, before the tilt crash
                raise RuntimeError("stage blew up")
            return visit(k)

        return broken


def test_a_bad_run_fails_alone_and_the_other_runs_of_its_group_are_written(tmp_path, monkeypatch):
    """In one batch: a run that cannot be built, a run whose flight raises, crashed flights; every other run of
    their groups is written with the bytes the per-flight path writes."""
    sweep = _sweep(tmp_path, {"calm": BASE, "tilt": {**BASE, "name": "tilt", "disturbances": TILT}}, seeds=6)
    runs = batch.plan_runs([sweep])
    solo = tmp_path / "solo"
    with ThreadPoolExecutor(1) as ex:
        batch.run_batch(runs, solo, ex, max_in_flight=2, lockstep=1, progress=Quiet())
    monkeypatch.setattr(lockstep_group, "LockstepFlight", FaultyFlight)
    out = tmp_path / "lockstep"
    pool = Tasks()
    with pool:
        result = batch.run_batch(runs, out, pool, max_in_flight=2, progress=Quiet())
    # the bad runs flew in groups with good ones: 24 runs of one key, groups of 3
    assert sorted(len(t) for t in pool.tasks) == [3] * 8
    bad = {r.run_id for r in runs if r.seed in (UNBUILDABLE_SEED, RAISING_SEED)}
    assert all(set(t) - bad for t in pool.tasks if set(t) & bad)
    rows = {r["run_id"]: r for r in result.rows}
    assert result.failed == len(bad) == 8
    for run_id in bad:
        assert rows[run_id]["status"] == "error" and not (out / run_id / "result.json").exists()
        why = "motor 3 is missing" if run_id.endswith(f"s{UNBUILDABLE_SEED}") else "stage blew up"
        assert why in rows[run_id]["error"] and why in (out / run_id / "error.txt").read_text()
    good = _files(solo)
    for run_id in bad:
        for f in ("result.json", "flight.npz"):
            good.pop(f"{run_id}/{f}", None)
    assert _files(out) == good and len(good) == 2 * (24 - 8)
    crashed = {k for k, r in rows.items() if r["outcome"] == "crashed"}
    assert crashed == {r.run_id for r in runs if r.scenario.name == "tilt"} - bad  # a crash is a result


SLOW_MANY = '''
import time
import numpy as np

class SlowMany:  # vectorized: zero torques, 20 ms per call once the flights are past 1.4 s
    vectorized = True
    def __init__(self, *, dt_s, inertia_kg_m2, mass_kg, params, **kwargs):
        pass
    def update_many(self, rows, setpoint_rad, att):
        if att.t_s.max() > 1.4:
            time.sleep(0.02)
        return np.zeros((len(rows), 3))
    def reset(self):
        pass
'''


def test_a_group_times_out_at_the_sum_of_its_runs_limits_and_keeps_the_flights_that_ended(tmp_path, monkeypatch):
    (tmp_path / "slowmany.py").write_text(SLOW_MANY)
    monkeypatch.syspath_prepend(str(tmp_path))
    sweep = _sweep(tmp_path, {"calm": {**BASE, "duration_s": 3.0},
                              "tilt": {**BASE, "name": "tilt", "duration_s": 3.0, "disturbances": TILT}}, seeds=1)
    runs = [RunSpec(r.run_id.replace("pid", "slow"), r.scenario_file, r.scenario, "slowmany:SlowMany", r.estimator,
                    r.seed, recording=False, timeout_s=1.5)
            for r in batch.plan_runs([sweep]) if r.controller == "pid"]
    try:
        statuses = batch.execute_group(runs, str(tmp_path / "out"))
    finally:
        sys.modules.pop("slowmany", None)
    calm, tilt = statuses
    assert tilt["status"] == "done" and tilt["result"]["outcome"] == "crashed"  # ended before the limit: kept
    assert (tmp_path / "out" / runs[1].run_id / "result.json").is_file()
    assert calm["status"] == "timeout" and "summed run timeouts of 3 s" in calm["error"]
    assert not (tmp_path / "out" / runs[0].run_id / "result.json").exists()
    assert 3.0 <= calm["elapsed_s"] < 10.0


class Planner(Executor):
    """An executor that flies nothing: each task is over at once, its runs `not flown`; `cancel` is the set of
    task numbers (1-based) it cancels instead, as a Dask scheduler may. Notes the size of every task."""

    def __init__(self, cancel: frozenset[int] = frozenset()) -> None:
        self.sizes: list[int] = []
        self.cancel = cancel

    def submit(self, fn, /, *args, **kwargs):
        runs = args[0] if fn is batch.execute_group else [args[0]]
        self.sizes.append(len(runs))
        fut: Future = Future()
        if len(self.sizes) in self.cancel:
            fut.cancel()
            fut.set_running_or_notify_cancel()
            return fut
        fut.set_running_or_notify_cancel()
        status = {"status": "error", "error": "not flown", "elapsed_s": 0.0}
        fut.set_result([status] * len(runs) if fn is batch.execute_group else status)
        return fut


def _runs(tmp_path: Path, n: int) -> list[RunSpec]:
    (tmp_path / "calm.yaml").write_text(yaml.safe_dump(BASE), encoding="utf-8")
    return batch.plan_runs([tmp_path / "calm.yaml"], seeds=n)


@pytest.mark.parametrize(("runs", "sizes"), [(12, [1] * 12), (40, [3] * 13 + [1]), (400, [16] * 25)])
def test_two_workers_get_tasks_enough_on_small_and_large_sweeps(tmp_path, runs, sizes):
    """`--workers 2` gives the batch three slots (open_executor): more than 4 tasks per worker (one run per
    task while there are at most 16 runs), groups of at most LOCKSTEP_DEFAULT."""
    planner = Planner()
    batch.run_batch(_runs(tmp_path, runs), tmp_path / "out", planner, max_in_flight=3, progress=Quiet())
    assert sorted(planner.sizes, reverse=True) == sizes
    assert max(sizes) <= LOCKSTEP_DEFAULT and len(sizes) > 2 * (TASKS_PER_WORKER // 2)


def test_a_group_the_executor_cancels_is_an_error_row_for_each_of_its_runs(tmp_path):
    runs = _runs(tmp_path, 24)  # groups of 3 on one worker
    planner = Planner(cancel=frozenset({2}))
    result = batch.run_batch(runs, tmp_path / "out", planner, max_in_flight=2, progress=Quiet())
    assert planner.sizes == [3] * 8
    errors = [r["error"] for r in result.rows]
    assert errors[3:6] == ["CancelledError: "] * 3 and all(e == "not flown" for e in errors[:3] + errors[6:])


def _parse(argv: list[str]) -> argparse.Namespace:
    return cli.build_parser().parse_args(argv)


@pytest.mark.parametrize("command", [["batch", "s.yaml"], ["compare", "s.yaml"], ["claims"], ["demo"]])
def test_every_command_that_flies_many_runs_groups_by_default_and_can_be_told_not_to(command, capsys):
    assert cli._lockstep(_parse(command)) == LOCKSTEP_DEFAULT == cli.LOCKSTEP_HELP_DEFAULT
    assert cli._lockstep(_parse([*command, "--lockstep", "4"])) == 4
    assert cli._lockstep(_parse([*command, "--no-lockstep"])) == 1
    with pytest.raises(cli.UsageError, match="--lockstep 0: allowed values are an integer >= 1"):
        cli._lockstep(_parse([*command, "--lockstep", "0"]))
    with pytest.raises(SystemExit) as exit_:
        _parse([*command, "--lockstep", "4", "--no-lockstep"])
    assert exit_.value.code == 2 and "not allowed with argument" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _parse([*command, "--help"])
    assert f"(default {LOCKSTEP_DEFAULT};" in " ".join(capsys.readouterr().out.split())


def test_the_docs_name_the_default_group_size():
    def text(path: Path) -> str:
        return " ".join(path.read_text(encoding="utf-8").split())

    assert f"lockstep groups of at most {LOCKSTEP_DEFAULT} by itself" in text(ROOT / "README.md")
    assert f"at most {LOCKSTEP_DEFAULT} per group" in text(ROOT / "docs" / "lockstep.md")
