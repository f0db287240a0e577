"""The README's lockstep block, generated from docs/lockstep.json (written by `tools/bench.py --lockstep --record`)
and docs/lockstep_walltime.json (written by `tools/lockstep_walltime.py --record`).

Nothing heavy is imported (the standard library and uavctl.docblock), so that the test comparing the README
with the record times nothing.

    python tools/lockstep_doc.py      # rewrite the README block from docs/lockstep.json
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

from uavctl import docblock

ROOT = Path(__file__).resolve().parent.parent
RECORD = ROOT / "docs" / "lockstep.json"
WALLTIME = ROOT / "docs" / "lockstep_walltime.json"
README = ROOT / "README.md"
BLOCK = "lockstep"  # README.md's <!-- lockstep:start --> ... :end --> (uavctl.docblock)
TARGET_RATIO, TARGET_THREADS = 0.5, 1.8  # issue 17: at N = 64, one core; and 2 threads over 1


def _row(doc: dict[str, Any], n: int, threads: int) -> dict[str, Any]:
    return next(r for r in doc["rows"] if r["n"] == n and r["threads"] == threads)


def _rounds(doc: dict[str, Any]) -> str:
    """How many runs each number is the median of."""
    n = doc["repeats"]
    if n == 1:
        return "One run each: noisy (the machine's speed swings by 2× within an hour)."
    return (f"Each row: the medians of {n} rounds, each of which flew every row once (so that a slow spell "
            "falls on all of them), with the range of the ratio over the rounds.")


def _timings(repeats: int) -> str:
    """How the wall times were taken."""
    return "one timing each" if repeats == 1 else f"medians of {repeats} rounds, the modes' order alternating"


def _spread(values: list[float]) -> str:
    """', range a-b over the rounds' for a median of several rounds, else nothing."""
    return "" if len(values) < 2 else f", range {min(values):.2f}-{max(values):.2f} over the rounds"


def render(doc: dict[str, Any], wall: dict[str, Any] | None = None) -> str:
    """The markdown of the lockstep block for a record of the sweep (and of the wall times, if any)."""
    lines = [
        f"Lockstep groups of the `{doc['scenario']}` flight ({doc['duration_s']:g} s, {doc['controller']}, seeds "
        f"0..N-1) on {doc['cpu']} ({doc['cpus']} CPUs, shared: load average {doc['load_average'][0]:g} before, "
        f"{doc['load_average'][1]:g} after; {doc['date']}). Per-vehicle real-time factor = N × simulated time / "
        "wall time; its ratio to raw `mj_step` timed in the same run (before and after each group). "
        f"{_rounds(doc)}",
        "",
        "| N | MuJoCo threads | per vehicle (× real time) | ratio to raw `mj_step` | its range | batch physics "
        "| fast kernel | Python stages and loop |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in doc["rows"]:
        py = 1.0 - r["physics_share"] - r["kernel_share"]
        ratios = [x["ratio"] for x in r["rounds"]]
        lines.append(f"| {r['n']} | {r['threads']} | {r['rtf_per_vehicle']:.1f} | {r['ratio']:.3f} | "
                     f"{min(ratios):.3f}-{max(ratios):.3f} | {r['physics_share']:.0%} | {r['kernel_share']:.0%} | "
                     f"{py:.0%} |")
    one = _row(doc, 64, 1)
    gain = statistics.median(doc["thread_gains_64"])
    ok1 = "reached" if one["ratio"] >= TARGET_RATIO else "not reached"
    ok2 = "reached" if gain >= TARGET_THREADS else "not reached"
    procs = doc["processes"]
    on_two = (
        f" {procs['workers']} groups of {procs['n'] // procs['workers']} flights ran at "
        f"{procs['one_process_rtf']:.1f}× real time per vehicle one after the other in one process, and at "
        f"{procs['rtf_per_vehicle']:.1f}× at once in {procs['workers']} worker processes (as `uavctl batch "
        f"--workers {procs['workers']}` does): {procs['gain']:.2f}×{_spread(procs['gains'])}. "
        "A second core pays through processes, not "
        "through MuJoCo's threads, while the stages run in Python under its global lock.")
    lines += [
        "",
        f"A solo flight (`uavctl run`) of the same scenario ran at {doc['solo_ratio']:.3f} of raw `mj_step` "
        "(median of 3, each next to its own raw run, after an untimed first flight). "
        f"Target at N = 64 on one core: {TARGET_RATIO} of raw `mj_step`, {ok1} ({one['ratio']:.3f}); 2 threads "
        f"over 1 at N = 64: {TARGET_THREADS}×, {ok2} ({gain:.2f}×{_spread(doc['thread_gains_64'])}). "
        "The Python column is where the time goes: "
        "the 100 Hz stages (EKF with FDI, the other estimators, guidance, height control, logging) still run "
        "per vehicle in Python (docs/lockstep.md). `python tools/bench.py --lockstep --record` measures again "
        f"and rewrites this block.{on_two}",
    ]
    if wall is not None:
        group = wall["group_size"]

        def both(name: str) -> str:
            a, b = wall[f"{name}_per_flight_s"], wall[f"{name}_lockstep_s"]
            # a few per cent either way is this machine's run-to-run noise, not a result
            how = "faster" if a > 1.05 * b else "slower" if b > 1.05 * a else "the same within the noise"
            spans = "".join(
                f", {label} {min(v):.1f}-{max(v):.1f} s" for label, v in
                (("per flight", wall[f"{name}_per_flight_all_s"]), ("lockstep", wall[f"{name}_lockstep_all_s"]))
                if len(v) > 1
            )
            runs, tasks = wall[f"{name}_tasks"]  # the runs, and the tasks the default groups made of them
            planned = f": {runs} runs in {tasks} tasks"
            return (f"{a:.0f} s per flight, {b:.0f} s in lockstep groups of at most {group}{planned} ({a / b:.2f}×: "
                    f"{how}{spans})")

        lines += [
            "",
            f"Wall time on {wall['workers']} workers, on a fixed subset ({wall['date']}, "
            f"{_timings(wall['repeats'])}, load average "
            f"{wall['load_average'][0]:g} before, {wall['load_average'][1]:g} after): the fault campaign "
            f"(scenarios/campaigns/faults.yaml, every cell, {wall['campaign_seeds']} seed) {both('campaign')}; "
            f"the claims' three figures ({wall['claims_seeds']} paired seeds) {both('claims')}. "
            f"Lockstep groups of at most {group} are the default of `uavctl batch`, `compare`, `claims` and `demo` "
            "(the result files are the same bytes either way); `--no-lockstep` flies every run on its own. "
            "`python tools/lockstep_walltime.py --record` measures again.",
        ]
    return "\n".join(lines)


def records() -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The sweep's record and the wall times' (None if not measured yet)."""
    doc = json.loads(RECORD.read_text(encoding="utf-8"))
    wall = json.loads(WALLTIME.read_text(encoding="utf-8")) if WALLTIME.exists() else None
    return doc, wall


def update_readme(readme: Path = README) -> None:
    """Rewrite the README's block from the records on disk."""
    docblock.write(readme, BLOCK, render(*records()))


def main() -> None:
    update_readme()
    print(f"rewrote the lockstep block of {README} from {RECORD}")


if __name__ == "__main__":
    main()
