"""Cost of one step of each altitude estimator (EKF with its FDI, complementary, raw), in µs.

Flies a scenario once and records what every altitude estimator was given (its reset height, each
`step(t, accel_up, heights)` and the EKF's `set_accel_stuck` calls), then replays that stream into a fresh
estimator of the same settings `--repeats` times and prints the min CPU time (process time: a busy machine
preempting the process does not count) per step, with the CPU model (speed is
comparable only on one machine, at one load). The digest of the replayed estimates (and of the EKF's track,
innovations and events) is printed too: a refactor that must not change numbers keeps it.

    python tools/estimator_bench.py [scenario.yaml ...] [--repeats 7]
"""

from __future__ import annotations

import argparse
import hashlib
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

from machine import cpu_model

from uavctl.flight import Flight
from uavctl.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SCENARIOS = ("campaigns/phases/hover", "rtk_spoof_baro_stuck", "paper_fig5_jamming_hold")

Call = tuple[str, tuple]  # ("step", (t, accel_up, heights)) or ("stuck", (flag,))


def record(path: Path) -> dict[str, tuple[type, object, float, list[Call]]]:
    """Fly the scenario; per estimator name: its class, settings, reset height and the calls it got."""
    flight = Flight(load_scenario(path), None, None, None)
    out = {}
    for name, est in flight.altitude.items():
        calls: list[Call] = []
        out[name] = (type(est), est.config, est.estimate().z_m, calls)

        def step(t, acc, heights, _step=est.step, _calls=calls):
            _calls.append(("step", (t, acc, list(heights))))
            return _step(t, acc, heights)

        est.step = step
        if hasattr(est, "set_accel_stuck"):

            def stuck(flag, _stuck=est.set_accel_stuck, _calls=calls):
                _calls.append(("stuck", (flag,)))
                _stuck(flag)

            est.set_accel_stuck = stuck
    flight.run()
    return out


def replay(cls: type, config: object, z0: float, calls: list[Call]) -> tuple[float, str]:
    """Feed the calls into a fresh estimator: (seconds spent in them, digest of what it returned)."""
    est = cls(params=config)
    est.reset(z0)
    step: Callable = est.step
    stuck = getattr(est, "set_accel_stuck", None)
    results = []
    t0 = time.process_time()
    for kind, args in calls:
        if kind == "step":
            results.append(step(*args))
        else:
            stuck(*args)
    elapsed = time.process_time() - t0
    h = hashlib.sha256(repr([(*r[:7], sorted(r.health.items())) for r in results]).encode())
    if hasattr(est, "record_into"):
        log = SimpleNamespace()  # what record_into fills
        est.record_into(log)
        h.update(log.ekf_track.tobytes())
        h.update(log.ekf_nis.tobytes())
        h.update(repr(log.health_events).encode())
    return elapsed, h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", type=Path)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    paths = args.scenarios or [ROOT / "scenarios" / f"{s}.yaml" for s in DEFAULT_SCENARIOS]
    print(f"CPU: {cpu_model()}; min of {args.repeats} replays")
    for path in paths:
        for name, (cls, config, z0, calls) in record(path).items():
            n = sum(kind == "step" for kind, _ in calls)
            runs = [replay(cls, config, z0, calls) for _ in range(args.repeats)]
            digests = {d for _, d in runs}
            assert len(digests) == 1, f"{path.stem} {name}: replays differ"
            best = min(s for s, _ in runs)
            print(f"{path.stem:28s} {name:14s} steps={n:5d} {best / n * 1e6:7.2f} us/step  digest {digests.pop()}")


if __name__ == "__main__":
    main()
