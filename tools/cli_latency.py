"""How long `uavctl --help` and `uavctl check` take to answer, each in a fresh process (issue 13).

Prints the minimum and the median wall time over --runs runs of each command, and the CPU they ran on.
Wall time on a shared machine swings; the minimum is the cost of the work itself, the median what a user
waits. Run it on an idle machine:

    python tools/cli_latency.py --runs 15
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

from machine import cpu_model  # tools/ is on sys.path when run

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {
    "--help": ["--help"],
    "check (one scenario)": ["check", "scenarios/paper_fig8_pitch_step.yaml"],
    "check (every scenario)": ["check", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "scenarios").glob("*.yaml"))],
}


def wall_times(argv: list[str], runs: int) -> list[float]:
    """Wall time (s) of `python -m uavctl.cli <argv>` in `runs` fresh processes; raises if one fails."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # a user's Python caches bytecode; so does this measurement
    times = []
    for _ in range(runs + 1):  # the first run writes the bytecode caches and is not counted
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "uavctl.cli", *argv], cwd=ROOT, env=env, check=True,
                       stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return times[1:]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="fresh processes per command (default 10)")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs: must be >= 1")
    print(f"CPU: {cpu_model()} ({os.cpu_count()} logical), Python {platform.python_version()}")
    for name, argv in COMMANDS.items():
        t = wall_times(argv, args.runs)
        print(f"uavctl {name:24s} min {min(t):.3f} s  median {statistics.median(t):.3f} s  ({args.runs} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
