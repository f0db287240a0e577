"""Bit-identity check: fly scenarios and print a SHA-256 of every FlightLog column.

Run before and after a refactor that must not change numbers (same seed -> same bits); the printed
digests (per scenario and overall) must match exactly. Columns are hashed as raw float64 bytes, so
any difference, even in the last bit, shows.

    python tools/flight_hash.py [scenario.yaml ...] [--controller adrc] [--seed N] [--per-column]
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

import numpy as np

from uavctl.flight import fly
from uavctl.flightlog import FlightLog
from uavctl.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def log_digests(log: FlightLog) -> dict[str, str]:
    """SHA-256 of each trimmed column, of the health matrix and of the outcome metadata."""
    out = {}
    for name, col in sorted(log.series.items()):
        out[name] = hashlib.sha256(np.ascontiguousarray(col[: log.n]).tobytes()).hexdigest()
    out["health"] = hashlib.sha256(np.ascontiguousarray(log.health[: log.n]).tobytes()).hexdigest()
    meta = repr((log.n, log.outcome, log.outcome_time_s, log.outcome_cause, log.windows, log.steps))
    out["meta"] = hashlib.sha256(meta.encode()).hexdigest()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", type=Path)
    ap.add_argument("--controller", action="append", help="repeatable; default: the scenario's")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--per-column", action="store_true")
    args = ap.parse_args()
    paths = args.scenarios or sorted((ROOT / "scenarios").glob("*.yaml"))
    total = hashlib.sha256()
    for path in paths:
        scn = load_scenario(path)
        for ctrl in args.controller or [None]:
            log = fly(scn, ctrl, None, args.seed)
            d = log_digests(log)
            h = hashlib.sha256("".join(f"{k}={v}" for k, v in d.items()).encode()).hexdigest()
            total.update(h.encode())
            print(f"{path.stem:36s} {ctrl or scn.controller.attitude:6s} n={log.n:5d} {log.outcome:8s} {h[:16]}")
            if args.per_column:
                for k, v in d.items():
                    print(f"    {k:22s} {v[:16]}")
    print(f"overall {total.hexdigest()}")


if __name__ == "__main__":
    main()
