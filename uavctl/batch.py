"""`uavctl batch`: scenarios x controllers x estimators x seeds x parameter overrides over an Executor.

One code path for a laptop and a cluster: runs are submitted to any `concurrent.futures.Executor` (a local
`ProcessPoolExecutor` by default, `dask.distributed.Client(address).get_executor()` with --scheduler).
Every run writes its own directory `<out>/<run id>/` through `runner.run_to_dir`; the batch keeps
`summary.parquet` and `summary.csv` (one row per finished run) up to date as runs finish, atomically.

- Everything is validated before the first run starts (uavctl.sweep): the sweep file, every scenario with every
  override set, every vehicle model.
- Compatible runs fly in lockstep groups (uavctl.lockstep: one task per group, each flight's result the same
  bytes as flown alone), at most plan.LOCKSTEP_DEFAULT per group unless told otherwise (`lockstep`; 1: every
  run on its own); the others, one task per run.
- A run that raises or exceeds its timeout becomes a row with its error; the batch goes on (a lockstep
  group's time limit is the sum of its runs').
- Resume: a run whose `result.json` exists and matches (scenario hash with overrides, controller,
  estimator, seed, recording) is not flown again; anything else is redone. Result files are written
  atomically, so a killed batch loses at most the runs that were in the air.
- Ctrl-C: pending runs are cancelled, the runs already flying finish (a second Ctrl-C abandons them),
  the summary of what finished is written, exit code 130.
With a remote cluster the output directory must be on a filesystem the workers share with the driver.
"""

from __future__ import annotations

import argparse
import ctypes
import fcntl
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TextIO

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from uavctl.atomic import WriteError, atomic_path, ensure_output_dir, write_json, write_text
from uavctl.lockstep.plan import LOCKSTEP_DEFAULT, plan_groups
from uavctl.registry import plugins_from
from uavctl.runner import ERROR_FILE, run_to_dir
from uavctl.sweep import RunSpec, SweepError, plan_runs

RunFn = Callable[..., dict[str, Any]]  # signature of runner.run_to_dir
SUMMARY_PARQUET = "summary.parquet"
SUMMARY_CSV = "summary.csv"
MANIFEST = "batch.json"
LOCK_FILE = ".lock"


class RunTimeout(BaseException):
    """Raised inside a run that exceeded its time limit.

    A BaseException (as KeyboardInterrupt): it is raised asynchronously in whatever code the run is in,
    and the flight's `except Exception` handlers (a plug-in's failure becomes the run's outcome `error`)
    must not take it for a failure of that code. Only execute_run and execute_group catch it.
    """


# --- one run, inside a worker ---------------------------------------------------------------------


@contextmanager
def _deadline(timeout_s: float | None) -> Iterator[None]:
    """Raise RunTimeout in this thread once `timeout_s` has passed.

    Works in any thread (a process-pool worker's main thread or a Dask worker's task thread) by
    asynchronously raising the exception in the running thread; it is delivered between two Python
    bytecodes, so a flight stuck inside one long C call is stopped when that call returns.
    """
    if timeout_s is None:
        yield
        return
    tid = threading.get_ident()
    lock = threading.Lock()
    state = {"done": False}

    def fire() -> None:
        with lock:
            if not state["done"]:
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(tid), ctypes.py_object(RunTimeout))

    timer = threading.Timer(timeout_s, fire)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        with lock:
            state["done"] = True
        timer.cancel()


def execute_run(run: RunSpec, out_root: str, run_fn: RunFn) -> dict[str, Any]:
    """Fly `run` into `<out_root>/<run id>` and return its status; never raises for a failed run."""
    start = time.perf_counter()
    status, error, tb, result = "done", "", "", None
    try:
        try:
            with plugins_from(run.plugin_dir), _deadline(run.timeout_s):
                result = run_fn(
                    run.scenario, Path(out_root) / run.run_id, run.controller, run.estimator, run.seed,
                    recording=run.recording, scenario_file=run.scenario_file,
                )
        except RunTimeout:
            status, error = "timeout", f"RunTimeout: exceeded the run timeout of {run.timeout_s:g} s"
    except Exception as exc:  # a failing run is a row, not a dead batch
        status, error, tb = "error", f"{type(exc).__name__}: {exc}", traceback.format_exc()
    return {"status": status, "error": error, "traceback": tb, "result": result,
            "elapsed_s": time.perf_counter() - start}


def execute_group(runs: Sequence[RunSpec], out_root: str, nthread: int = 1) -> list[dict[str, Any]]:
    """Fly `runs` in lockstep (uavctl.lockstep) and return their statuses, in order; never raises for a
    failed run. Each run's directory is written as soon as its flight ends; a flight that raises fails
    alone. The group's time limit is the sum of its runs' (on expiry the flights still in the air time out).
    """
    from uavctl.lockstep import FlightSpec, fly_lockstep
    from uavctl.runner import write_run

    start = time.perf_counter()
    statuses: list[dict[str, Any] | None] = [None] * len(runs)

    def done(i: int, log: Any, exc: BaseException | None) -> None:
        run = runs[i]
        status, error, tb, result = "done", "", "", None
        try:
            if exc is not None:
                raise exc
            result = write_run(run.scenario, log, Path(out_root) / run.run_id, run.recording, run.scenario_file)
        except Exception as err:  # as execute_run: a failing run is a row
            status, error = "error", f"{type(err).__name__}: {err}"
            tb = "".join(traceback.format_exception(err))
        statuses[i] = {"status": status, "error": error, "traceback": tb, "result": result,
                       "elapsed_s": time.perf_counter() - start}

    limits = [r.timeout_s for r in runs]
    timeout = None if None in limits else sum(t for t in limits if t is not None)
    specs = [FlightSpec(r.scenario, r.controller, r.estimator, r.seed) for r in runs]
    try:
        try:
            with plugins_from(runs[0].plugin_dir), _deadline(timeout):
                fly_lockstep(specs, done, group_size=len(runs), nthread=nthread)
        except RunTimeout:
            for i in range(len(runs)):
                if statuses[i] is None:
                    statuses[i] = {"status": "timeout", "elapsed_s": time.perf_counter() - start,
                                   "error": f"RunTimeout: its lockstep group of {len(runs)} runs exceeded "
                                            f"their summed run timeouts of {timeout:g} s"}
    except Exception as exc:  # the group itself failed (not one flight): every run without a result fails
        for i in range(len(runs)):
            if statuses[i] is None:
                statuses[i] = {"status": "error", "error": f"{type(exc).__name__}: {exc}",
                               "traceback": traceback.format_exc(), "elapsed_s": time.perf_counter() - start}
    return [s if s is not None else {"status": "error", "error": "the lockstep group did not fly this run"}
            for s in statuses]


def _worker_init(parent_pid: int) -> None:
    """Process-pool worker set-up: leave Ctrl-C to the driver, exit if the driver is killed, one BLAS thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_when_orphaned, args=(parent_pid,), daemon=True).start()
    single_threaded_blas()


# setters of the global thread count: standard OpenBLAS, numpy's and scipy's bundled (renamed) builds
_BLAS_SETTERS = ("openblas_set_num_threads", "scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads")


def single_threaded_blas() -> int:
    """Tell every OpenBLAS loaded in this process to use one thread; returns how many were told.

    A flight's matrices are 6x6, so BLAS threads never help it, and OpenBLAS's idle threads spin: two
    pool workers with a BLAS thread pool each oversubscribe two cores (measured on 2 CPUs: 2 workers
    gave 1.3x the flights/min of 1 worker; with one BLAS thread 1.8-1.9x, the machine's own ceiling).
    OPENBLAS_NUM_THREADS is read only when numpy loads, and a forked worker inherits numpy loaded, so
    the libraries are told directly, as threadpoolctl does; Linux lists them in /proc/self/maps
    (elsewhere only the variable is set, which helps workers that start fresh). Dask's nanny already
    sets the variable for its workers.
    """
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        maps = Path("/proc/self/maps").read_text(encoding="utf-8")
    except OSError:
        return 0
    paths = {line.split()[-1] for line in maps.splitlines() if "openblas" in line.lower()}
    told = 0
    for path in sorted(p for p in paths if p.startswith("/")):
        lib = ctypes.CDLL(path)
        setter = next((getattr(lib, n) for n in _BLAS_SETTERS if hasattr(lib, n)), None)
        if setter is not None:
            setter(1)
            told += 1
    return told


def _exit_when_orphaned(parent_pid: int) -> None:
    # A killed driver cannot shut its pool down; without this its workers would wait for work forever.
    while os.getppid() == parent_pid:
        time.sleep(0.5)
    os._exit(1)


# --- resume ---------------------------------------------------------------------------------------


def finished_result(run_dir: Path, run: RunSpec) -> dict[str, Any] | None:
    """The run's result.json if it exists and was made by the same run (else None: fly it again)."""
    try:
        result = json.loads((run_dir / "result.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(result, dict):
        return None
    same = (
        (result.get("provenance") or {}).get("scenario_sha256") == run.scenario.source_hash
        and result.get("controller") == run.controller
        and result.get("estimator") == run.estimator
        and result.get("seed") == run.seed
        and (not run.recording or bool((result.get("files") or {}).get("recording")))
    )
    return result if same else None


# --- summary --------------------------------------------------------------------------------------

LEAD_COLUMNS = ("run_id", "scenario", "scenario_file", "controller", "estimator", "seed", "status",
                "outcome", "outcome_time_s", "outcome_cause", "error", "elapsed_s", "resumed", "run_dir")


def flatten(prefix: str, node: Any, out: dict[str, Any]) -> None:
    """Nested dicts (and lists of dicts) -> dotted columns: metrics.pitch.overshoot_pct, ...windows[0]..."""
    if isinstance(node, dict):
        for k, v in node.items():
            flatten(f"{prefix}.{k}", v, out)
    elif isinstance(node, list) and node and all(isinstance(v, dict) for v in node):
        for i, v in enumerate(node):
            flatten(f"{prefix}[{i}]", v, out)
    elif isinstance(node, list | tuple):
        out[prefix] = json.dumps(node)
    else:
        out[prefix] = node


def summary_row(run: RunSpec, status: dict[str, Any], run_dir: Path, resumed: bool) -> dict[str, Any]:
    """One summary row: the run's parameters, how it ended, its flattened metrics (and drawn vehicle)."""
    result = status.get("result") or {}
    row: dict[str, Any] = {
        "run_id": run.run_id, "scenario": run.scenario.name, "scenario_file": run.scenario_file,
        "controller": run.controller, "estimator": run.estimator, "seed": run.seed,
        "status": status["status"], "outcome": result.get("outcome"),
        "outcome_time_s": result.get("outcome_time_s"), "outcome_cause": result.get("outcome_cause"),
        "error": status.get("error", ""), "elapsed_s": status.get("elapsed_s"), "resumed": resumed,
        "run_dir": str(run_dir),
    }
    for key, value in run.params.items():
        flatten(f"param.{key}", value, row)
    flatten("metrics", result.get("metrics") or {}, row)
    flatten("physical", result.get("physical") or {}, row)  # a randomized flight's vehicle (uavctl/randomize.py)
    return row


def _arrow_column(values: list[Any]) -> pa.Array:
    """A typed column: bool, int64, float64 or string (anything else as JSON text); None is null."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, pa.bool_())
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.array(values, pa.int64())
    if present and all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    return pa.array([v if v is None or isinstance(v, str) else json.dumps(v) for v in values], pa.string())


def summary_columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Lead columns, then param.* and metrics.* (sorted)."""
    rest = sorted({k for r in rows for k in r} - set(LEAD_COLUMNS))
    params = [k for k in rest if k.startswith("param.")]
    return [*LEAD_COLUMNS, *params, *(k for k in rest if k not in params)]


def write_summary(out_dir: Path, rows: Sequence[dict[str, Any]]) -> None:
    """summary.parquet and summary.csv, each written atomically."""
    cols = summary_columns(rows)
    table = pa.table({c: _arrow_column([r.get(c) for r in rows]) for c in cols})
    with atomic_path(out_dir / SUMMARY_PARQUET) as tmp:
        pq.write_table(table, tmp)
    with atomic_path(out_dir / SUMMARY_CSV) as tmp:
        pa_csv.write_csv(table, tmp)


def read_summary(out_dir: Path) -> list[dict[str, Any]]:
    """The rows of a batch's summary.parquet ([] if there is none, or it cannot be read)."""
    path = Path(out_dir) / SUMMARY_PARQUET
    try:
        # One open handle: the summary is replaced by a rename, and reading by path looks it up twice.
        with open(path, "rb") as f:
            return pq.read_table(f).to_pylist()
    except (OSError, pa.ArrowException):
        return []


def _manifest_runs(out_dir: Path) -> list[dict[str, Any]]:
    """The runs listed in an earlier batch.json of the folder ([] if none)."""
    try:
        runs = json.loads((Path(out_dir) / MANIFEST).read_text(encoding="utf-8")).get("runs")
    except (OSError, ValueError, AttributeError):
        return []
    return [r for r in runs if isinstance(r, dict) and "run_id" in r] if isinstance(runs, list) else []


# --- progress -------------------------------------------------------------------------------------


class Progress(Protocol):
    """What the batch reports while it runs."""

    def start(self, total: int, skipped: int) -> None: ...
    def advance(self, row: dict[str, Any]) -> None: ...
    def note(self, text: str) -> None: ...
    def close(self) -> None: ...


class BarProgress:
    """A tqdm bar on `stream`: runs done, failures, ETA."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.bar: Any = None
        self.failed = 0

    def start(self, total: int, skipped: int) -> None:
        from tqdm import tqdm

        desc = f"batch ({skipped} already done)" if skipped else "batch"
        self.bar = tqdm(total=total, desc=desc, unit="run", file=self.stream, dynamic_ncols=True)
        self.bar.set_postfix(failed=0)

    def advance(self, row: dict[str, Any]) -> None:
        self.failed += row["status"] != "done"
        self.bar.set_postfix(failed=self.failed, refresh=False)
        self.bar.update(1)

    def note(self, text: str) -> None:
        self.bar.write(text, file=self.stream)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class LineProgress:
    """One plain line per finished run on `stream` (--quiet, logs, CI)."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.total = self.done = 0

    def start(self, total: int, skipped: int) -> None:
        self.total = total
        self.note(f"batch: {total} runs to do" + (f", {skipped} already done" if skipped else ""))

    def advance(self, row: dict[str, Any]) -> None:
        self.done += 1
        what = row["outcome"] if row["status"] == "done" else f"{row['status']}: {row['error']}"
        self.note(f"[{self.done}/{self.total}] {row['run_id']} {what} ({row['elapsed_s']:.1f} s)")

    def note(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        pass


# --- the batch --------------------------------------------------------------------------------------


@dataclass
class BatchResult:
    """What a batch did: one row per finished run (in plan order), and whether it was interrupted."""

    rows: list[dict[str, Any]]
    planned: int
    skipped: int
    interrupted: bool = False
    abandoned: int = 0  # runs still flying when a second Ctrl-C gave up on them

    @property
    def failed(self) -> int:
        return sum(r["status"] != "done" for r in self.rows)


class _Summary:
    """The batch's rows, written to disk as runs finish (and on `flush`).

    Writes are at least `every_s` apart, and at least 50 times as far apart as the last write took: a
    large summary is rewritten less often, so that the driver never takes more than ~2% of a CPU from
    the workers it shares the machine with. `every_s` 0 writes after every run.
    """

    def __init__(self, out_dir: Path, order: list[str], every_s: float) -> None:
        self.out_dir, self.every_s = out_dir, every_s
        self.rank = {rid: i for i, rid in enumerate(order)}
        self.rows: dict[str, dict[str, Any]] = {}
        self.last = -math.inf
        self.cost_s = 0.0

    def keep_earlier(self, rows: Sequence[dict[str, Any]]) -> None:
        """Keep the rows of earlier batches into the same folder whose runs this batch does not fly (a
        later, smaller batch must not drop them from the summary); they go after this batch's rows."""
        for row in rows:
            rid = row.get("run_id")
            if isinstance(rid, str) and rid not in self.rank:
                self.rank[rid] = len(self.rank)
                self.rows[rid] = row

    def add(self, row: dict[str, Any]) -> None:
        """Keep `row`, and write the summary if it is due; a write that fails (a full disk) is tried again
        at the next run, and the batch goes on (each run's own directory holds its result)."""
        self.rows[row["run_id"]] = row
        interval = max(self.every_s, 50.0 * self.cost_s) if self.every_s > 0 else 0.0
        if time.monotonic() - self.last >= interval:
            try:
                self.flush()
            except OSError:
                self.last = time.monotonic()

    def ordered(self) -> list[dict[str, Any]]:
        return sorted(self.rows.values(), key=lambda r: self.rank[r["run_id"]])

    def flush(self) -> None:
        """Write summary.parquet and summary.csv; WriteError naming the folder if they cannot be."""
        start = time.monotonic()
        try:
            write_summary(self.out_dir, self.ordered())
        except OSError as exc:
            raise WriteError(f"{self.out_dir}: cannot write the batch summary ({exc.strerror or exc})") from exc
        self.last = time.monotonic()
        self.cost_s = self.last - start


def _prepare(run_dir: Path) -> None:
    """Remove what a previous, unfinished or different attempt left that could be mistaken for a result."""
    for name in ("result.json", ERROR_FILE):
        (run_dir / name).unlink(missing_ok=True)


def run_batch(
    runs: Sequence[RunSpec],
    out_dir: str | Path,
    executor: Executor,
    *,
    run_fn: RunFn = run_to_dir,
    max_in_flight: int = 4,
    progress: Progress | None = None,
    summary_every_s: float = 1.0,
    lockstep: int = LOCKSTEP_DEFAULT,
    lockstep_threads: int = 1,
) -> BatchResult:
    """Fly `runs` on `executor` into `out_dir`, skipping those already finished there.

    At most `max_in_flight` tasks are submitted at a time (a little more than the executor's workers),
    so that Ctrl-C has little to cancel and the summary follows the runs. `run_fn` has the signature of
    `runner.run_to_dir` and must be picklable (a module-level function) for process and Dask executors.
    With the default `run_fn`, compatible runs fly in lockstep groups of at most `lockstep` runs (1: each
    on its own), one task per group (uavctl.lockstep.plan), each on `lockstep_threads` MuJoCo threads.
    Another `run_fn` flies every run on its own.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with _locked(out):
        return _run_locked(runs, out, executor, run_fn, max_in_flight, progress, summary_every_s,
                           lockstep if run_fn is run_to_dir else 1, lockstep_threads)


@contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on `<out>/.lock` (fcntl.flock, released when the process ends, however it
    ends): two batches writing into one folder would fly the same runs twice and overwrite each other's
    summary. Raises SweepError naming --out if another batch holds it."""
    with open(out / LOCK_FILE, "a+", encoding="utf-8") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "another process"
            raise SweepError(f"--out {out}: another batch is writing into this folder ({holder}); "
                             "wait for it to finish, or choose another --out") from None
        f.seek(0)
        f.truncate()
        f.write(f"pid {os.getpid()}\n")
        f.flush()
        try:
            yield
        finally:
            f.truncate(0)
            fcntl.flock(f, fcntl.LOCK_UN)


@contextmanager
def _ctrl_c_held() -> Iterator[None]:
    """Hold a Ctrl-C (SIGINT) until the block is done, then raise it: a Ctrl-C between submitting a task and
    noting it in flight would leave a run flying that the batch neither waits for nor records (its
    result.json then has no summary row). Off the main thread (no signal handlers there) the block just runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught and previous is not signal.SIG_IGN:
        if callable(previous):
            previous(signal.SIGINT, None)  # Python's default handler raises KeyboardInterrupt
        else:
            raise KeyboardInterrupt


def _runs_in(in_flight: dict[Future, tuple[list[RunSpec], float]]) -> int:
    """How many runs the tasks in flight hold."""
    return sum(len(task) for task, _ in in_flight.values())


def _run_locked(runs: Sequence[RunSpec], out: Path, executor: Executor, run_fn: RunFn, max_in_flight: int,
                progress: Progress | None, summary_every_s: float, lockstep: int,
                lockstep_threads: int) -> BatchResult:
    """run_batch, once the folder is locked."""
    summary = _Summary(out, [r.run_id for r in runs], summary_every_s)
    summary.keep_earlier(read_summary(out))
    todo: list[RunSpec] = []
    for run in runs:
        prior = finished_result(out / run.run_id, run)
        if prior is None:
            todo.append(run)
        else:
            summary.rows[run.run_id] = summary_row(run, {"status": "done", "result": prior}, out / run.run_id,
                                                   resumed=True)
    planned = [{"run_id": r.run_id, "scenario": r.scenario.name, "scenario_file": r.scenario_file,
                "controller": r.controller, "estimator": r.estimator, "seed": r.seed, "params": r.params}
               for r in runs]
    ours = {r.run_id for r in runs}
    write_json(out / MANIFEST, {"runs": [*planned, *(m for m in _manifest_runs(out) if m["run_id"] not in ours)]})
    summary.flush()
    progress = progress or LineProgress(sys.stderr)
    progress.start(len(todo), len(runs) - len(todo))
    outcome = BatchResult([], len(runs), len(runs) - len(todo))
    in_flight: dict[Future, tuple[list[RunSpec], float]] = {}  # each task's runs and when it was submitted
    recorded: set[str] = set()  # runs with a summary row from this batch (a group's may come before its end)

    def finish(fut: Future) -> None:
        """Record the runs of the done task `fut`, then forget the task. (The tasks a Ctrl-C cancels are
        dropped where it cancels them; a task cancelled by the executor is an error of its runs.)"""
        task, _ = in_flight[fut]
        try:
            statuses = fut.result()
            statuses = [statuses] if isinstance(statuses, dict) else statuses
        except KeyboardInterrupt:  # a Ctrl-C that Python raises while the result is read is the batch's
            raise
        except BaseException as exc:  # the executor failed (a worker died, a cancelled Dask task, ...)
            statuses = [{"status": "error", "error": f"{type(exc).__name__}: {exc}", "elapsed_s": None,
                         "traceback": "".join(traceback.format_exception(exc))}] * len(task)
        for run, status in zip(task, statuses, strict=True):
            if run.run_id not in recorded:  # finish may be called again after a Ctrl-C in the middle of it
                record(run, status)
        del in_flight[fut]  # last: a Ctrl-C in the middle leaves the task to be finished again

    def look_in_groups() -> None:
        """Record the runs of flying groups that have written their result.json (a group reports to the
        driver only when all its runs are over; the summary follows the runs meanwhile)."""
        for task, t_submitted in in_flight.values():
            if len(task) > 1:
                for run in task:
                    if run.run_id not in recorded:
                        result = finished_result(out / run.run_id, run)
                        if result is not None:
                            record(run, {"status": "done", "result": result,
                                         "elapsed_s": time.monotonic() - t_submitted})

    def record(run: RunSpec, status: dict[str, Any]) -> None:
        """The run's summary row; marked recorded only once the row is kept (a Ctrl-C in between would leave
        a run marked but not in the summary; keeping a row twice is harmless, it is keyed by run_id)."""
        row = summary_row(run, status, out / run.run_id, resumed=False)
        if status.get("traceback"):
            try:
                (out / run.run_id).mkdir(parents=True, exist_ok=True)
                write_text(out / run.run_id / ERROR_FILE, status["traceback"])
            except OSError as exc:  # a full disk: the row still has the error; the batch goes on
                progress.note(f"{run.run_id}: cannot write {ERROR_FILE} ({exc.strerror or exc})")
        summary.add(row)
        recorded.add(run.run_id)
        progress.advance(row)

    workers = max(1, max_in_flight - 1)  # run_batch's callers give a slot or so more than the workers
    tasks = plan_groups(todo, lockstep, workers) if lockstep > 1 else [[run] for run in todo]
    try:
        try:
            for task in tasks:
                while len(in_flight) >= max_in_flight:
                    done, _ = wait(in_flight, timeout=1.0, return_when=FIRST_COMPLETED)
                    for fut in done:
                        finish(fut)
                    look_in_groups()
                for run in task:
                    _prepare(out / run.run_id)
                try:
                    with _ctrl_c_held():  # a task submitted is a task in flight: waited for and recorded
                        if len(task) == 1:
                            fut = executor.submit(execute_run, task[0], str(out), run_fn)
                        else:
                            fut = executor.submit(execute_group, task, str(out), lockstep_threads)
                        in_flight[fut] = (task, time.monotonic())
                except Exception as exc:  # a broken pool refuses work: the run fails, the others get a try
                    for run in task:
                        record(run, {"status": "error", "error": f"{type(exc).__name__}: {exc}"})
            while in_flight:
                done, _ = wait(in_flight, timeout=1.0, return_when=FIRST_COMPLETED)
                for fut in done:
                    finish(fut)
                look_in_groups()
        except KeyboardInterrupt:
            outcome.interrupted = True
            for fut in list(in_flight):
                if fut.cancel():
                    del in_flight[fut]
            if in_flight:
                progress.note(f"interrupted: waiting for {_runs_in(in_flight)} runs in the air "
                              "(Ctrl-C again to abandon them)")
            try:
                while in_flight:
                    done, _ = wait(in_flight, timeout=1.0, return_when=FIRST_COMPLETED)
                    for fut in done:
                        finish(fut)
            except KeyboardInterrupt:
                outcome.abandoned = _runs_in(in_flight)
    finally:
        summary.flush()
        progress.close()
    ours = {r.run_id for r in runs}
    outcome.rows = [r for r in summary.ordered() if r["run_id"] in ours]
    return outcome


# --- the command --------------------------------------------------------------------------------------


def check_models(runs: Sequence[RunSpec]) -> None:
    """Every distinct vehicle model compiles (raises plant.ModelError naming the scenario file)."""
    from uavctl.plant import ModelError, load_model

    for model, scenario_file in {r.scenario.vehicle.model: r.scenario_file for r in runs}.items():
        try:
            load_model(model)
        except ModelError as exc:
            raise ModelError(f"{scenario_file}: vehicle.model: {exc}") from None


def check_plugins(runs: Sequence[RunSpec]) -> None:
    """Every plug-in controller and estimator of the batch builds and takes its dry call (PluginError if not)."""
    from uavctl.plugins import check_parts

    for (controller, estimator), run in {(r.controller, r.estimator): r for r in runs}.items():
        check_parts(run.scenario, controller, estimator)


@contextmanager
def open_executor(scheduler: str | None, workers: int | None, runs: int) -> Iterator[tuple[Executor, int]]:
    """(executor, slots): a local process pool, or a Dask cluster's executor when `scheduler` is given."""
    if scheduler:
        from distributed import Client

        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:  # the scheduler cannot be reached
            raise SweepError(f"--scheduler {scheduler}: {exc}") from None
        with client:
            slots = workers or max(1, sum(client.nthreads().values()))
            yield client.get_executor(pure=False), 2 * slots
        return
    n = max(1, min(workers or len(os.sched_getaffinity(0)), runs))
    pool = ProcessPoolExecutor(max_workers=n, initializer=_worker_init, initargs=(os.getpid(),))
    try:
        # Start the workers now, before the progress bar starts its thread: forking is safest single-threaded.
        wait([pool.submit(os.getpid) for _ in range(n)])
        yield pool, n + 1
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """SIGTERM stops the batch as Ctrl-C does (summary written, exit 130), instead of killing the driver
    between two summary writes."""

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _stop_local_workers() -> None:
    """Terminate this process's pool workers (after a second Ctrl-C abandoned their runs)."""
    for child in multiprocessing.active_children():
        child.terminate()


def main_batch(args: argparse.Namespace, lockstep: int = LOCKSTEP_DEFAULT) -> int:
    """The `uavctl batch` command, with lockstep groups of at most `lockstep` runs (1: every run on its own):
    0 all runs finished, 1 some failed, 130 interrupted (2: bad input)."""
    if args.workers is not None and args.workers < 1:
        raise SweepError(f"--workers {args.workers}: must be at least 1")
    if args.seeds is not None and args.seeds < 1:
        raise SweepError(f"--seeds {args.seeds}: must be at least 1")
    if args.run_timeout is not None and not args.run_timeout > 0:
        raise SweepError(f"--run-timeout {args.run_timeout}: must be > 0 seconds")
    threads = getattr(args, "lockstep_threads", 1)
    if threads < 1:
        raise SweepError(f"--lockstep-threads {threads}: must be at least 1")
    out = ensure_output_dir(args.out, "--out", create=False)  # created once the plan is valid
    runs = plan_runs(args.spec, seeds=args.seeds, recording=not args.no_recording,
                     run_timeout_s=args.run_timeout)
    check_models(runs)
    check_plugins(runs)
    progress: Progress = LineProgress(sys.stderr) if args.quiet else BarProgress(sys.stderr)
    with _sigterm_interrupts(), open_executor(args.scheduler, args.workers, len(runs)) as (executor, slots):
        result = run_batch(runs, out, executor, max_in_flight=slots, progress=progress, lockstep=lockstep,
                           lockstep_threads=threads)
        if result.abandoned and not args.scheduler:
            _stop_local_workers()
    outcomes = [r["outcome"] for r in result.rows if r["status"] == "done"]
    counts = ", ".join(f"{outcomes.count(o)} {o}" for o in dict.fromkeys(outcomes))
    print(f"{len(result.rows)}/{result.planned} runs finished ({result.skipped} from before): "
          f"{counts or 'no completed flights'}; {result.failed} failed")
    print(f"wrote {out / SUMMARY_PARQUET} and {out / SUMMARY_CSV}")
    if result.interrupted:
        return 130
    return 1 if result.failed else 0
