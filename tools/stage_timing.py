"""Where a flight's time goes: wall time of each stage of the flight loop, per call and per simulated ms.

Wraps the stages' methods (sensors, disturbances, estimators, controllers, mixer, plant) of one flight with
a timer and flies it once, after an untimed flight that loads the compiled kernels. Each call carries about
0.3 us of the wrapper's own overhead; what is not inside a wrapped call is the loop's own work ("glue").

    python -m tools.stage_timing [scenario.yaml] [--controller adrc]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from uavctl.flight import Flight
from uavctl.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def _wrap(obj: object, name: str, label: str, spent: Counter, calls: Counter) -> None:
    """Replace obj.name by a timed call that adds its wall time to spent[label]."""
    fn: Callable = getattr(obj, name)
    clock = time.perf_counter

    def timed(*args, **kwargs):
        t0 = clock()
        out = fn(*args, **kwargs)
        spent[label] += clock() - t0
        calls[label] += 1
        return out

    setattr(obj, name, timed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", type=Path, default=ROOT / "scenarios" / "paper_fig5_jamming_hold.yaml")
    ap.add_argument("--controller", default="adrc")
    args = ap.parse_args()
    scn = load_scenario(args.scenario)
    Flight(scn, args.controller, None, None).run()  # loads the kernels
    f = Flight(scn, args.controller, None, None)
    spent: Counter = Counter()
    calls: Counter = Counter()
    stages = [
        (f.sensors, "poll", "sensors"),
        (f.disturbances, "apply", "disturbances"),
        (f.attitude_ctrl, "update", "attitude control"),
        (f.height_ctrl, "update", "height control"),
        (f.position_ctrl, "update", "position control"),
        (f.mixer, "mix", "mixer"),
        (f.mixer, "mix_with_applied", "mixer"),
        (f.plant, "apply", "plant.apply"),
        (f.plant, "step", "plant.step (MuJoCo)"),
        (f.plant, "truth", "plant.truth"),
        (f.horizontal, "step", "horizontal estimator"),
    ]
    if f.ahrs is not None:
        stages.append((f.ahrs, "update", "AHRS"))
    if getattr(f.attitude_ctrl, "applied", None) is not None:
        stages.append((f.attitude_ctrl, "applied", "attitude control (applied torque)"))
    stages += [(est, "step", f"altitude {name}") for name, est in f.altitude.items()]
    for obj, name, label in stages:
        _wrap(obj, name, label, spent, calls)
    t0 = time.perf_counter()
    log = f.run()
    total = time.perf_counter() - t0
    sim_ms = log.t_s[-1] * 1e3
    print(f"{scn.name}, {args.controller}: {log.t_s[-1]:g} s simulated in {total:.3f} s "
          f"({log.t_s[-1] / total:.1f}x real time, with the timers), {total / sim_ms * 1e6:.2f} us per simulated ms")
    for label, s in spent.most_common():
        print(f"  {label:36s} {s * 1e3:8.1f} ms  {calls[label]:6d} calls  {s / calls[label] * 1e6:6.2f} us/call"
              f"  {s / sim_ms * 1e6:5.2f} us/ms")
    glue = total - sum(spent.values())
    print(f"  {'loop glue (not in a stage)':36s} {glue * 1e3:8.1f} ms  {'':19s}  {glue / sim_ms * 1e6:5.2f} us/ms")


if __name__ == "__main__":
    main()
