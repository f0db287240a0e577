"""Benchmark of `uavctl batch`: flights per minute on 1 and 2 local workers, and the Dask path's overhead.

1. Scaling: the same N flights (one short scenario over N seeds, no recordings) on a local process pool
   with 1 worker, then 2. Target: 2 workers >= 1.8x the flights per minute of 1.
2. Dask overhead: the same M flights on the local 2-worker pool and on a local Dask cluster with 2
   single-thread workers, through the same `batch.run_batch`. Target: Dask wall time <= 1.1x the pool's.
   Pools and workers are started and warmed up (uavctl imported) before the clock starts; their start-up
   time is printed separately.
On a shared machine the numbers move with the load: each phase prints how many CPUs other processes kept
busy meanwhile (machine busy time minus this process tree's), and the load average before and after.

    python tools/batch_bench.py [--scenario scenarios/paper_fig8_pitch_step.yaml] [--duration 3]
                                [--scaling-flights 40] [--dask-flights 100]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path

import psutil  # a dependency of dask.distributed

from uavctl import batch, sweep
from uavctl.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def _warm() -> int:
    """Run in a worker before timing: import the flight stack, as a real run would."""
    import uavctl.runner  # noqa: F401

    return os.getpid()


def make_runs(scenario: Path, duration_s: float, n: int) -> list[batch.RunSpec]:
    scn = load_scenario(scenario, {"duration_s": duration_s})
    c, e = scn.controller.attitude, scn.estimator.kind
    return [batch.RunSpec(sweep.run_id(scn.name, c, e, s, {}), str(scenario), scn, c, e, s, {}, False)
            for s in range(n)]


class _Silent:
    def start(self, total: int, skipped: int) -> None: ...
    def advance(self, row: dict) -> None: ...
    def note(self, text: str) -> None: ...
    def close(self) -> None: ...


def _busy_s() -> float:
    """CPU seconds the whole machine has been busy (all CPUs)."""
    t = psutil.cpu_times()
    return t.user + t.nice + t.system + t.irq + t.softirq + t.steal


def _tree_s() -> float:
    """CPU seconds used by this process and its live descendants (pool or Dask workers)."""
    me = psutil.Process()
    total = 0.0
    for p in [me, *me.children(recursive=True)]:
        try:
            c = p.cpu_times()
            total += c.user + c.system
        except psutil.NoSuchProcess:
            pass
    return total


def _own_s() -> float:
    c = psutil.Process().cpu_times()
    return c.user + c.system


def timed_batch(runs: list[batch.RunSpec], executor: Executor, slots: int) -> tuple[float, float, float]:
    """(wall s, CPUs other processes kept busy, CPUs the driver used) for the batch, into a fresh dir."""
    out = Path(tempfile.mkdtemp(prefix="uavctl-bench-"))
    try:
        busy0, tree0, own0, t0 = _busy_s(), _tree_s(), _own_s(), time.perf_counter()
        result = batch.run_batch(runs, out, executor, max_in_flight=slots, progress=_Silent())
        elapsed = time.perf_counter() - t0
        others = max(0.0, (_busy_s() - busy0) - (_tree_s() - tree0)) / elapsed
        driver = (_own_s() - own0) / elapsed
    finally:
        shutil.rmtree(out, ignore_errors=True)
    bad = [r["error"] for r in result.rows if r["status"] != "done"]
    if bad:
        raise RuntimeError(f"{len(bad)} runs failed, first: {bad[0]}")
    return elapsed, others, driver


def _spin(n: int) -> int:
    """Pure-Python CPU work: the machine's own scaling ceiling for comparison."""
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def timed_spin(executor: Executor, tasks: int, n: int = 1_000_000) -> tuple[float, float, float]:
    busy0, tree0, t0 = _busy_s(), _tree_s(), time.perf_counter()
    list(executor.map(_spin, [n] * tasks))
    elapsed = time.perf_counter() - t0
    return elapsed, max(0.0, (_busy_s() - busy0) - (_tree_s() - tree0)) / elapsed, 0.0


def local_pool(workers: int) -> tuple[ProcessPoolExecutor, float]:
    t0 = time.perf_counter()
    pool = ProcessPoolExecutor(workers, initializer=batch._worker_init, initargs=(os.getpid(),))
    wait([pool.submit(_warm) for _ in range(2 * workers)])
    return pool, time.perf_counter() - t0


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} CPUs"


# Worker settings for long pure-Python tasks: Dask's statistical profiler samples the task thread every
# 10 ms and the event loop ticks every 20 ms; both take the GIL from the flight. Measured on the 2-CPU
# development machine, quiet: 100 flights 17-26% slower than on the process pool with Dask's defaults,
# 11-19% with these (the scheduler and the nannies still share the two CPUs with the workers).
CPU_BOUND_DASK = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s"}


@contextmanager
def dask_config(settings: dict) -> Iterator[None]:
    import dask

    with dask.config.set(settings):
        yield


def dask_vs_pool(label: str, runs: list[batch.RunSpec], pool: Executor, repeats: int) -> None:
    """The same flights on the 2-worker pool and on a fresh 2-worker LocalCluster, interleaved."""
    import dask
    import distributed

    t0 = time.perf_counter()
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                       dashboard_address=None)
    samples: dict[str, list] = {"pool": [], "dask": []}
    with cluster, distributed.Client(cluster) as client:
        client.run(_warm)
        seen = client.run(lambda: (dask.config.get("distributed.worker.profile.enabled"),
                                   dask.config.get("distributed.admin.tick.interval")))
        profiler, tick = next(iter(seen.values()))
        print(f"{label} (workers: profiler {'on' if profiler else 'off'}, tick {tick}); "
              f"cluster start-up and warm-up {time.perf_counter() - t0:.2f} s (not counted)")
        executor = client.get_executor(pure=False)
        for _ in range(repeats):
            samples["pool"].append(timed_batch(runs, pool, 3))
            samples["dask"].append(timed_batch(runs, executor, 4))
    t_pool = _report("local pool", len(runs), samples["pool"])
    t_dask = _report("Dask      ", len(runs), samples["dask"])
    print(f"  Dask overhead: {100.0 * (t_dask / t_pool - 1.0):+.1f}% (target <= +10%)")


def _report(name: str, flights: int, samples: list[tuple[float, float, float]], unit: str = "flights") -> float:
    """Print min and median wall time of the repeats, others' and the driver's CPU load; return the min."""
    walls = sorted(w for w, _, _ in samples)
    others = ", ".join(f"{o:.2f}" for _, o, _ in samples)
    driver = max(d for _, _, d in samples)
    print(f"  {name}: {flights} {unit}, best {walls[0]:.2f} s = {60.0 * flights / walls[0]:.0f} {unit}/min, "
          f"median {statistics.median(walls):.2f} s (CPUs used by other processes per repeat: {others}"
          + (f"; driver at most {driver:.2f} CPU)" if driver else ")"))
    return walls[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper_fig8_pitch_step.yaml")
    ap.add_argument("--duration", type=float, default=3.0, help="flight duration, s")
    ap.add_argument("--scaling-flights", type=int, default=40)
    ap.add_argument("--dask-flights", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3, help="interleaved repeats; the best one is compared")
    ap.add_argument("--only", choices=("scaling", "dask"), help="run one of the two measurements")
    args = ap.parse_args()

    print(f"scenario {args.scenario.name}, {args.duration:g} s flights, no recordings, {args.repeats} repeats")
    print(f"before: {load()}")
    runs = make_runs(args.scenario, args.duration, max(args.scaling_flights, args.dask_flights))
    (pool1, start1), (pool2, start2) = local_pool(1), local_pool(2)
    print(f"pool start-up and warm-up: 1 worker {start1:.2f} s, 2 workers {start2:.2f} s")
    samples: dict[str, list] = {k: [] for k in ("spin1", "spin2", "pool1", "pool2", "pool2_dask_n", "dask")}
    with pool1, pool2:
        for _ in range(args.repeats if args.only != "dask" else 0):  # interleaved: load bursts hit all alike
            samples["spin1"].append(timed_spin(pool1, 8))
            samples["spin2"].append(timed_spin(pool2, 8))
            samples["pool1"].append(timed_batch(runs[: args.scaling_flights], pool1, 2))
            samples["pool2"].append(timed_batch(runs[: args.scaling_flights], pool2, 3))
        if args.only != "dask":
            print("machine ceiling (a pure-Python loop, no uavctl):")
            spin1 = _report("1 process  ", 8, samples["spin1"], "tasks")
            spin2 = _report("2 processes", 8, samples["spin2"], "tasks")
            print(f"  speed-up 2 vs 1: {spin1 / spin2:.2f}x")
            print("scaling (local process pool):")
            best1 = _report("1 worker ", args.scaling_flights, samples["pool1"])
            best2 = _report("2 workers", args.scaling_flights, samples["pool2"])
            print(f"  speed-up 2 vs 1 workers: {best1 / best2:.2f}x (target >= 1.8x)")
        if args.only == "scaling":
            return
        for label, config in (("Dask defaults", {}), ("Dask tuned for CPU-bound tasks", CPU_BOUND_DASK)):
            with dask_config(config):
                dask_vs_pool(label, runs[: args.dask_flights], pool2, args.repeats)
    print(f"after: {load()}")


if __name__ == "__main__":
    main()
