"""Benchmark: real-time factor of raw `mj_step` vs the full uavctl stack, in one process.

The full stack is the default scenario machinery at 1 kHz physics: all sensors and interference, the
AHRS, the altitude EKF (plus the complementary and raw estimators it is compared with), ADRC attitude,
the height cascade, the mixer and logging. Prints min, median and max over repeats and the ratio. The
first flight of the process is flown untimed: it loads the numba kernels from the on-disk cache (or
compiles them, the first time on a machine).

    python tools/bench.py [--scenario scenarios/paper_fig5_jamming_hold.yaml] [--repeats 9] [--record]
    python tools/bench.py --lockstep [--record]

--record writes the numbers, the CPU model and the date to docs/performance.json and regenerates the
README's Performance block from it (tools/perf_doc.py; a test checks the two agree).

--lockstep measures lockstep groups instead (uavctl.lockstep): N = 1, 16, 64, 256 flights of the campaign's
hover phase (seeds 0..N-1, 4 s each) with 1 and 2 MuJoCo threads, each timed next to a raw `mj_step` run of
the same model; it prints the per-vehicle real-time factor (N x simulated time / wall time), its ratio to
raw `mj_step`, and where a group's time goes (batch physics, the fast kernel, the Python-visited stages);
then N = 64 as 2 groups of 32, one after the other in one process and at once in 2 worker processes
(as `uavctl batch --workers 2` does).
With --record it writes docs/lockstep.json and the README's lockstep block (tools/lockstep_doc.py).
"""

from __future__ import annotations

import argparse
import datetime
import multiprocessing
import os
import statistics
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import lockstep_doc  # tools/lockstep_doc.py
import perf_doc  # tools/perf_doc.py (this script's folder is on the path when it runs)
from machine import cpu_model

from uavctl.atomic import write_json
from uavctl.flight import Flight
from uavctl.lockstep import LockstepFlight, LockstepGroup
from uavctl.mujoco_env import mujoco
from uavctl.plant import Plant
from uavctl.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parent.parent


def raw_rtf(model_path: str, sim_s: float, clock: Callable[[], float] = time.perf_counter) -> float:
    """Raw `mj_step`'s real-time factor on the model over `sim_s` simulated seconds, timed by `clock`."""
    plant = Plant(model_path)
    n = round(sim_s * plant.physics_hz)
    m, d = plant.model, plant.data
    t0 = clock()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return sim_s / (clock() - t0)


def stack_rtf(scn: Scenario, controller: str) -> float:
    """The full stack's real-time factor on `scn`: one flight's `run()` (begin, fly, finish), built untimed,
    as a lockstep group's flights are (`lockstep_group`)."""
    flight = Flight(scn, controller, None, None)
    t0 = time.perf_counter()
    log = flight.run()
    return log.t_s[-1] / (time.perf_counter() - t0)


LOCKSTEP_SCENARIO = ROOT / "scenarios" / "campaigns" / "phases" / "hover.yaml"
LOCKSTEP_SIZES = (1, 16, 64, 256)
LOCKSTEP_THREADS = (1, 2)
LOCKSTEP_DURATION_S = 4.0


def lockstep_group(scenario: Path, controller: str, n: int, nthread: int) -> dict[str, float]:
    """Fly n seeds of `scenario` as one lockstep group; the per-vehicle real-time factor and the time split."""
    scn = load_scenario(scenario, {"duration_s": LOCKSTEP_DURATION_S})
    group = LockstepGroup([LockstepFlight(scn, controller, None, seed) for seed in range(n)], nthread)
    physics_s, kernel_s = [0.0], [0.0]
    step = group.physics.step

    def timed_step(ids, nstep):  # the batch physics, timed
        t = time.perf_counter()
        step(ids, nstep)
        physics_s[0] += time.perf_counter() - t

    group.physics.step = timed_step
    t0 = time.perf_counter()
    sim_s = []

    def done(i, log, exc):
        if exc is not None:
            raise exc
        sim_s.append(log.t_s[-1])

    # the fast kernel, timed: wrap the group's FastPath.tick once it exists (run() builds it)
    from uavctl.lockstep import fast as fast_mod

    tick = fast_mod.FastPath.tick

    def timed_tick(self, *args):
        t = time.perf_counter()
        out = tick(self, *args)
        kernel_s[0] += time.perf_counter() - t
        return out

    fast_mod.FastPath.tick = timed_tick
    try:
        group.run(done)
    finally:
        fast_mod.FastPath.tick = tick
    wall = time.perf_counter() - t0
    return {"n": n, "threads": nthread, "rtf_per_vehicle": sum(sim_s) / wall, "wall_s": wall,
            "physics_share": physics_s[0] / wall, "kernel_share": kernel_s[0] / wall,
            "kernel_visits": group.fast.kernel_visits if group.fast is not None else 0}


def _timed_group(controller: str, seeds: range) -> tuple[float, float, float]:
    """In a worker process: fly `seeds` as one lockstep group; (start, end) on the system-wide monotonic
    clock, and the simulated seconds flown."""
    scn = load_scenario(LOCKSTEP_SCENARIO, {"duration_s": LOCKSTEP_DURATION_S})
    group = LockstepGroup([LockstepFlight(scn, controller, None, seed) for seed in seeds], 1)
    sim_s = []
    t0 = time.monotonic()
    group.run(lambda i, log, exc: sim_s.append(float(log.t_s[-1])) if exc is None else None)
    return t0, time.monotonic(), sum(sim_s)


def _one_after_another(controller: str, chunks: list[range]) -> tuple[float, float, float]:
    """In a worker process: the groups `chunks` one after the other, timed as `_timed_group` times one."""
    spans = [_timed_group(controller, seeds) for seeds in chunks]
    return spans[0][0], spans[-1][1], sum(sim for *_, sim in spans)


def lockstep_processes(controller: str, n: int = 64, workers: int = 2) -> dict[str, float]:
    """n flights as `workers` lockstep groups of n/workers (one MuJoCo thread each), flown one after the other
    in one process, then at once in `workers` processes (as `uavctl batch --workers` does): the per-vehicle
    real-time factor of each, over its span, and the gain of the second."""
    chunks = [range(w, n, workers) for w in range(workers)]
    model = str(load_scenario(LOCKSTEP_SCENARIO).vehicle.model)
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(_timed_group, [controller] * workers, [range(2)] * workers))  # loads the kernels
        raw = raw_rtf(model, 5.0)
        t0, t1, sim = pool.submit(_one_after_another, controller, chunks).result()
        one = sim / (t1 - t0)
        spans = list(pool.map(_timed_group, [controller] * workers, chunks))
        raw_after = raw_rtf(model, 5.0)
    wall = max(e for _, e, _ in spans) - min(s for s, _, _ in spans)
    rtf = sum(sim for *_, sim in spans) / wall
    raw_mean = (raw + raw_after) / 2
    return {"n": n, "workers": workers, "one_process_rtf": one, "rtf_per_vehicle": rtf, "wall_s": wall,
            "raw_rtf": raw_mean, "ratio": rtf / raw_mean, "gain": rtf / one}


def lockstep_sweep(controller: str, repeats: int = 3) -> dict:
    """Every (N, threads) of the sweep, each next to a raw mj_step run, in `repeats` rounds (each round flies
    every configuration once, so that a slow spell of the machine falls on all of them); the medians, the
    range of the ratios, the 2-thread gain at N = 64 paired within each round; the solo full stack for
    reference."""
    scn = load_scenario(LOCKSTEP_SCENARIO, {"duration_s": LOCKSTEP_DURATION_S})
    for n in (1, 2):  # untimed: loads the kernels (a batch of one has other array layouts: its own compile)
        lockstep_group(LOCKSTEP_SCENARIO, controller, n, 1)
    configs = [(n, nthread) for n in LOCKSTEP_SIZES for nthread in LOCKSTEP_THREADS]
    runs: dict[tuple[int, int], list[dict[str, float]]] = {c: [] for c in configs}
    for r in range(repeats):
        for n, nthread in configs:
            raw = raw_rtf(scn.vehicle.model, 5.0)
            row = lockstep_group(LOCKSTEP_SCENARIO, controller, n, nthread)
            raw_after = raw_rtf(scn.vehicle.model, 5.0)
            row["raw_rtf"] = (raw + raw_after) / 2
            row["ratio"] = row["rtf_per_vehicle"] / row["raw_rtf"]
            runs[(n, nthread)].append(row)
            print(f"round {r + 1}/{repeats} N={n:4d} threads={nthread}: per vehicle {row['rtf_per_vehicle']:6.1f}x "
                  f"real time, raw mj_step {row['raw_rtf']:6.0f}x, ratio {row['ratio']:.3f}; physics "
                  f"{row['physics_share']:.0%}, fast kernel {row['kernel_share']:.0%}, Python stages and loop "
                  f"{1 - row['physics_share'] - row['kernel_share']:.0%} of the wall time", flush=True)
    med = statistics.median
    rows = [{"n": n, "threads": nthread,
             "rounds": [{k: x[k] for k in ("rtf_per_vehicle", "raw_rtf", "ratio")} for x in runs[(n, nthread)]],
             **{k: med(x[k] for x in runs[(n, nthread)])
                for k in ("rtf_per_vehicle", "wall_s", "physics_share", "kernel_share", "raw_rtf", "ratio")}}
            for n, nthread in configs]
    gains = [b["rtf_per_vehicle"] / a["rtf_per_vehicle"] for a, b in zip(runs[(64, 1)], runs[(64, 2)], strict=True)]
    procs = [lockstep_processes(controller) for _ in range(repeats)]
    for p in procs:
        print(f"N={p['n']:4d} as {p['workers']} groups: one after the other {p['one_process_rtf']:6.1f}x, at once "
              f"in {p['workers']} processes {p['rtf_per_vehicle']:6.1f}x real time per vehicle ({p['gain']:.2f}x)",
              flush=True)
    p = {**{k: med(x[k] for x in procs) for k in ("one_process_rtf", "rtf_per_vehicle", "gain", "ratio")},
         "n": procs[0]["n"], "workers": procs[0]["workers"], "gains": [x["gain"] for x in procs]}
    stack_rtf(scn, controller)  # untimed: the solo path's first flight in a process loads its kernels
    solo = statistics.median(stack_rtf(scn, controller) / raw_rtf(scn.vehicle.model, 5.0) for _ in range(3))
    return {"scenario": scn.name, "duration_s": LOCKSTEP_DURATION_S, "controller": controller,
            "physics_hz": scn.rates_hz.physics, "repeats": repeats, "rows": rows, "thread_gains_64": gains,
            "processes": p, "solo_ratio": solo,
            "cpu": cpu_model(), "cpus": len(os.sched_getaffinity(0)), "date": datetime.date.today().isoformat()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper_fig5_jamming_hold.yaml")
    ap.add_argument("--controller", default="adrc")
    ap.add_argument("--repeats", type=int, default=9)  # as the README block (docs/performance.json)
    ap.add_argument("--record", action="store_true", help="write docs/performance.json and the README block")
    ap.add_argument("--lockstep", action="store_true", help="measure lockstep groups (N = 1, 16, 64, 256)")
    ap.add_argument("--lockstep-repeats", type=int, default=3, help="rounds of the lockstep sweep (medians)")
    args = ap.parse_args()
    if args.lockstep:
        load_before = os.getloadavg()[0]
        doc = lockstep_sweep(args.controller, args.lockstep_repeats)
        doc["load_average"] = [round(load_before, 1), round(os.getloadavg()[0], 1)]
        print(lockstep_doc.render(doc))
        if args.record:
            write_json(lockstep_doc.RECORD, doc)
            lockstep_doc.update_readme()
            print(f"wrote {lockstep_doc.RECORD} and the lockstep block of {lockstep_doc.README}")
        return
    scn = load_scenario(args.scenario)
    # One untimed flight first: the process loads (or, the first time ever, compiles) the numba kernels.
    warm_up = stack_rtf(scn, args.controller)
    # Raw and full runs alternate, so that a change in the machine's speed (it is shared) hits both alike.
    load_before = os.getloadavg()[0]
    raw, full = [], []
    for _ in range(args.repeats):
        raw.append(raw_rtf(scn.vehicle.model, 10.0))
        full.append(stack_rtf(scn, args.controller))
    ratios = [f / r for f, r in zip(full, raw, strict=True)]
    print(f"scenario {scn.name} ({scn.duration_s:g} s simulated), controller {args.controller}, "
          f"physics {scn.rates_hz.physics} Hz, {args.repeats} repeats")
    for name, v in (("raw mj_step", raw), ("full stack", full)):
        med = statistics.median(v)
        print(f"{name:13s} real-time factor: min {min(v):7.1f}x  median {med:7.1f}x  max {max(v):7.1f}x")
    print(f"ratio full/raw (median of the pairs): {statistics.median(ratios):.3f}")
    print(f"(first flight in this process, untimed above: {warm_up:.1f}x, including loading the compiled kernels)")
    if args.record:
        doc = {"scenario": scn.name, "controller": args.controller, "physics_hz": scn.rates_hz.physics,
               "repeats": args.repeats, "raw_rtf": raw, "full_rtf": full, "ratios": ratios,
               "cpu": cpu_model(), "cpus": len(os.sched_getaffinity(0)),
               "load_average": [round(load_before, 1), round(os.getloadavg()[0], 1)],
               "date": datetime.date.today().isoformat()}
        write_json(perf_doc.RECORD, doc)
        perf_doc.update_readme(doc)
        print(f"wrote {perf_doc.RECORD} and the Performance block of {perf_doc.README}")

if __name__ == "__main__":
    main()
