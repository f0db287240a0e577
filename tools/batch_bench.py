"""Benchmark of `uavctl batch`: flights per minute on 1 and 2 local workers, and the Dask path's overhead.

1. Scaling: the same N flights (one short scenario over N seeds, no recordings) on a local process pool
   with 1 worker, then 2. Target: 2 workers >= 1.8x the flights per minute of 1.
2. Dask overhead: the same M flights on the local 2-worker pool and on a local Dask cluster with 2
   single-thread workers, through the same `batch.run_batch`. Target: Dask wall time <= 1.1x the pool's.
   Pools and workers are started and warmed up (uavctl imported) before the clock starts; their start-up
   time is printed separately.
The machine's load average is printed before and after: on a shared machine the numbers move with it.

    python tools/batch_bench.py [--scenario scenarios/paper_fig8_pitch_step.yaml] [--duration 3]
                                [--scaling-flights 40] [--dask-flights 100]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from concurrent.futures import Executor, ProcessPoolExecutor, wait
from pathlib import Path

from uavctl import batch
from uavctl.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def _warm() -> int:
    """Run in a worker before timing: import the flight stack, as a real run would."""
    import uavctl.runner  # noqa: F401

    return os.getpid()


def make_runs(scenario: Path, duration_s: float, n: int) -> list[batch.RunSpec]:
    scn = load_scenario(scenario, {"duration_s": duration_s})
    c, e = scn.controller.attitude, scn.estimator.kind
    return [batch.RunSpec(batch.run_id(scn.name, c, e, s, {}), str(scenario), scn, c, e, s, {}, False)
            for s in range(n)]


class _Silent:
    def start(self, total: int, skipped: int) -> None: ...
    def advance(self, row: dict) -> None: ...
    def note(self, text: str) -> None: ...
    def close(self) -> None: ...


def timed_batch(runs: list[batch.RunSpec], executor: Executor, slots: int) -> float:
    """Wall seconds for the batch, into a fresh directory (nothing to resume); every run must succeed."""
    out = Path(tempfile.mkdtemp(prefix="uavctl-bench-"))
    try:
        t0 = time.perf_counter()
        result = batch.run_batch(runs, out, executor, max_in_flight=slots, progress=_Silent())
        elapsed = time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)
    bad = [r["error"] for r in result.rows if r["status"] != "done"]
    if bad:
        raise RuntimeError(f"{len(bad)} runs failed, first: {bad[0]}")
    return elapsed


def local_pool(workers: int) -> tuple[ProcessPoolExecutor, float]:
    t0 = time.perf_counter()
    pool = ProcessPoolExecutor(workers, initializer=batch._worker_init, initargs=(os.getpid(),))
    wait([pool.submit(_warm) for _ in range(2 * workers)])
    return pool, time.perf_counter() - t0


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} CPUs"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper_fig8_pitch_step.yaml")
    ap.add_argument("--duration", type=float, default=3.0, help="flight duration, s")
    ap.add_argument("--scaling-flights", type=int, default=40)
    ap.add_argument("--dask-flights", type=int, default=100)
    ap.add_argument("--skip-dask", action="store_true")
    args = ap.parse_args()

    print(f"scenario {args.scenario.name}, {args.duration:g} s flights, no recordings")
    print(f"before: {load()}")
    runs = make_runs(args.scenario, args.duration, max(args.scaling_flights, args.dask_flights))
    fpm = {}
    for workers in (1, 2):
        pool, startup = local_pool(workers)
        with pool:
            elapsed = timed_batch(runs[: args.scaling_flights], pool, workers + 1)
        fpm[workers] = 60.0 * args.scaling_flights / elapsed
        print(f"local pool, {workers} worker(s): {args.scaling_flights} flights in {elapsed:.1f} s = "
              f"{fpm[workers]:.0f} flights/min (pool start-up {startup:.2f} s)")
    print(f"speed-up 2 vs 1 workers: {fpm[2] / fpm[1]:.2f}x (target >= 1.8x)")

    if not args.skip_dask:
        import distributed

        n = args.dask_flights
        pool, _ = local_pool(2)
        with pool:
            t_pool = timed_batch(runs[:n], pool, 3)
        t0 = time.perf_counter()
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                           dashboard_address=None)
        with cluster, distributed.Client(cluster) as client:
            client.run(_warm)
            startup = time.perf_counter() - t0
            t_dask = timed_batch(runs[:n], client.get_executor(pure=False), 4)
        print(f"{n} flights: local pool {t_pool:.1f} s, Dask {t_dask:.1f} s "
              f"(cluster start-up and warm-up {startup:.2f} s, not counted)")
        print(f"Dask overhead: {100.0 * (t_dask / t_pool - 1.0):+.1f}% (target <= +10%)")
    print(f"after: {load()}")


if __name__ == "__main__":
    main()
