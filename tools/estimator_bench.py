"""Cost of one step of each altitude estimator (EKF with its FDI, complementary, raw), in µs.

Flies a scenario once and records what every altitude estimator was given (its reset height, each
`step(t, accel_up, heights)` and the EKF's `set_accel_stuck` calls), then replays that stream into a fresh
estimator of the same settings `--repeats` times and prints the min CPU time (process time: a busy machine
preempting the process does not count) per step, with the CPU model (speed is
comparable only on one machine, at one load). The digest of the replayed estimates (and of the EKF's track,
innovations and events) is printed too, and each replay must reproduce the flight's: a refactor that must not
change numbers keeps it.

    python tools/estimator_bench.py [scenario.yaml ...] [--repeats 7]
"""

from __future__ import annotations

import argparse
import hashlib
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import NamedTuple

from machine import cpu_model

from uavctl.flight import Flight
from uavctl.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SCENARIOS = ("campaigns/phases/hover", "rtk_spoof_baro_stuck", "paper_fig5_jamming_hold")

Call = tuple[str, tuple]  # ("step", (t, accel_up, heights)) or ("stuck", (flag,))


class Recording(NamedTuple):
    """What one estimator of a flight was given, and its digest in the flight."""

    cls: type
    config: object
    z0: float  # m, its reset height
    calls: list[Call]
    digest: str  # of what it returned in the flight (`digest`)


def record(path: Path) -> dict[str, Recording]:
    """Fly the scenario; per estimator name, what it was given (`Recording`)."""
    flight = Flight(load_scenario(path), None, None, None)
    out = {}
    for name, est in flight.altitude.items():
        calls: list[Call] = []
        results: list = []
        out[name] = (type(est), est.config, est.estimate().z_m, calls, results)

        def step(t, acc, heights, _step=est.step, _calls=calls, _results=results):
            _calls.append(("step", (t, acc, list(heights))))
            _results.append(_step(t, acc, heights))
            return _results[-1]

        est.step = step
        if hasattr(est, "set_accel_stuck"):

            def stuck(flag, _stuck=est.set_accel_stuck, _calls=calls):
                _calls.append(("stuck", (flag,)))
                _stuck(flag)

            est.set_accel_stuck = stuck
    flight.run()
    return {
        name: Recording(cls, config, z0, calls, digest(results, flight.altitude[name]))
        for name, (cls, config, z0, calls, results) in out.items()
    }


def digest(results: list, est: object) -> str:
    """SHA-256 (16 hex digits) of the estimates an estimator returned and of the EKF's track, innovations and
    sensor state changes (repr of floats: exact)."""
    h = hashlib.sha256(repr([(*r[:7], sorted(r.health.items())) for r in results]).encode())
    if hasattr(est, "record_into"):
        log = SimpleNamespace()  # what record_into fills
        est.record_into(log)
        h.update(log.ekf_track.tobytes())
        h.update(log.ekf_nis.tobytes())
        h.update(repr(log.health_events).encode())
    return h.hexdigest()[:16]


def replay(rec: Recording) -> tuple[float, str]:
    """Feed the calls into a fresh estimator: (CPU seconds spent in them, `digest` of what it returned)."""
    est = rec.cls(params=rec.config)
    est.reset(rec.z0)
    step: Callable = est.step
    stuck = getattr(est, "set_accel_stuck", None)
    results = []
    t0 = time.process_time()
    for kind, args in rec.calls:
        if kind == "step":
            results.append(step(*args))
        else:
            stuck(*args)
    elapsed = time.process_time() - t0
    return elapsed, digest(results, est)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", type=Path)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    paths = args.scenarios or [ROOT / "scenarios" / f"{s}.yaml" for s in DEFAULT_SCENARIOS]
    print(f"CPU: {cpu_model()}; min of {args.repeats} replays")
    for path in paths:
        for name, rec in record(path).items():
            n = sum(kind == "step" for kind, _ in rec.calls)
            runs = [replay(rec) for _ in range(args.repeats)]
            assert {d for _, d in runs} == {rec.digest}, f"{path.stem} {name}: a replay differs from the flight"
            best = min(s for s, _ in runs)
            print(f"{path.stem:28s} {name:14s} steps={n:5d} {best / n * 1e6:7.2f} us/step  digest {rec.digest}")


if __name__ == "__main__":
    main()
