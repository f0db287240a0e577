"""Benchmark of the stage glue: the Python time per simulated ms of each stage, solo and in a lockstep group.

One run measures, on the lockstep benchmark's hover phase (tools/bench.py: 4 s, seeds 0..N-1):
  - a solo flight (`Flight.run`) and a lockstep group of N flights (default 64, one MuJoCo thread);
  - for each, the time outside the physics (MuJoCo's step) and the altitude estimators' `step` (another
    module's work): the stages' glue, Python and the lockstep fast kernel (`FastPath.take`), in us per vehicle
    and simulated ms, and split by stage in a second, fully timed flight (each timed call adds ~0.5 us);
  - raw `mj_step`'s real-time factor next to each, and the ratio of the per-vehicle real-time factor to it.
Times are CPU time of the process (`time.process_time`), less disturbed than wall time on a shared machine, and
each number is the min over `--repeats` runs.

    python tools/stage_bench.py [--n 64] [--repeats 3] [--controller adrc]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from collections.abc import Callable
from contextlib import contextmanager

from bench import LOCKSTEP_DURATION_S, LOCKSTEP_SCENARIO, raw_rtf  # tools/bench.py
from machine import cpu_model

from uavctl.estimation import make_altitude_estimators
from uavctl.flight import Flight
from uavctl.lockstep import LockstepFlight, LockstepGroup
from uavctl.lockstep.fast import FastPath
from uavctl.lockstep.physics import BatchPhysics
from uavctl.plant import Plant
from uavctl.scenario import load_scenario
from uavctl.sensors import SensorSuite
from uavctl.stages import AttitudeControl, Guidance, HeightControl, Logger, Navigation

EXCLUDED = ["physics", "altitude estimators"]  # not the stages' glue
# (class, method, label) of every stage's timed call
STAGES = [
    (FastPath, "take", "fast kernel"),
    (SensorSuite, "poll", "sensors.poll"),
    (Navigation, "sense", "navigation.sense"),
    (Navigation, "estimate", "navigation.estimate (own)"),
    (Guidance, "step", "guidance"),
    (HeightControl, "step", "height control"),
    (AttitudeControl, "step", "attitude control"),
    (Logger, "write", "logger"),
    (FastPath, "sync", "lockstep sync"),
    (FastPath, "export", "lockstep export"),
]


CLOCK = time.process_time


@contextmanager
def timers(spent: Counter, stages: bool):
    """Time the physics and the altitude estimators (and, with `stages`, every stage and the fast kernel) into
    `spent` (s per label), by wrapping their classes' methods for the duration."""
    est_classes = {type(e) for e in make_altitude_estimators(load_scenario(LOCKSTEP_SCENARIO).estimator, 0.0).values()}
    wrapped = [(Plant, "step", "physics"), (BatchPhysics, "step", "physics")]
    wrapped += [(c, "step", "altitude estimators") for c in est_classes]
    if stages:
        wrapped += STAGES
    wrapped = [w for w in wrapped if w[1] in w[0].__dict__]  # (an older tree may lack one: to compare before/after)
    saved = [(cls, name, cls.__dict__[name]) for cls, name, _ in wrapped]
    clock = CLOCK

    def timed(fn: Callable, label: str) -> Callable:
        def call(*args):
            t0 = clock()
            out = fn(*args)
            spent[label] += clock() - t0
            return out
        return call

    for cls, name, label in wrapped:
        setattr(cls, name, timed(cls.__dict__[name], label))
    try:
        yield
    finally:
        for cls, name, fn in saved:
            setattr(cls, name, fn)


def fly(n: int, controller: str, stages: bool) -> tuple[float, float, Counter]:
    """(CPU s, vehicle-simulated s, timed s by label) of a solo flight (n = 0) or a lockstep group of n."""
    scn = load_scenario(LOCKSTEP_SCENARIO, {"duration_s": LOCKSTEP_DURATION_S})
    spent: Counter = Counter()
    sim = [0.0]

    def done(i, log, exc):
        if exc is not None:
            raise exc
        sim[0] += log.t_s[-1]

    if n == 0:
        flight = Flight(scn, controller, None, None)
    else:
        group = LockstepGroup([LockstepFlight(scn, controller, None, seed) for seed in range(n)], 1)
    with timers(spent, stages):
        t0 = CLOCK()
        if n == 0:
            sim[0] = flight.run().t_s[-1]
        else:
            group.run(done)
        cpu = CLOCK() - t0
    return cpu, sim[0], spent


def measure(n: int, controller: str, repeats: int) -> dict:
    """The min over repeats of the glue's us per vehicle and simulated ms, its split, and the ratio to raw."""
    model = load_scenario(LOCKSTEP_SCENARIO).vehicle.model
    best: dict = {}
    for _ in range(repeats):
        raw = raw_rtf(model, 2.0, CLOCK)
        cpu, sim, spent = fly(n, controller, False)
        raw = max(raw, raw_rtf(model, 2.0, CLOCK))
        per_ms = 1e6 / (sim * 1e3)  # s -> us per vehicle and simulated ms
        glue = (cpu - sum(spent[k] for k in EXCLUDED)) * per_ms
        ratio = sim / cpu / raw
        if not best or glue < best["glue"]:
            best.update(glue=glue, total=cpu * per_ms, ratio=ratio)
        _, sim_t, spent_t = fly(n, controller, True)
        split = {label: spent_t[label] * 1e6 / (sim_t * 1e3) for _, _, label in STAGES if spent_t[label]}
        split["navigation.estimate (own)"] -= spent_t["altitude estimators"] * 1e6 / (sim_t * 1e3)
        best_split = best.setdefault("split", {})
        for k, v in split.items():
            best_split[k] = min(v, best_split.get(k, v))
        best["best_ratio"] = max(ratio, best.get("best_ratio", 0.0))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64, help="flights in the lockstep group")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--controller", default="adrc")
    args = ap.parse_args()
    fly(0, args.controller, False)  # untimed: loads the kernels (solo, and the lockstep shapes)
    fly(2, args.controller, False)
    print(f"{cpu_model()}; {LOCKSTEP_SCENARIO.name}, {LOCKSTEP_DURATION_S:g} s, {args.controller}, "
          f"min of {args.repeats}")
    for label, n in (("solo", 0), (f"lockstep N={args.n}", args.n)):
        m = measure(n, args.controller, args.repeats)
        print(f"{label}: stage glue {m['glue']:.2f} us per vehicle-ms (total {m['total']:.2f}); "
              f"per-vehicle speed / raw mj_step {m['best_ratio']:.3f}")
        for k, v in sorted(m["split"].items(), key=lambda kv: -kv[1]):
            print(f"    {k:30s} {v:6.2f} us/ms")


if __name__ == "__main__":
    main()
