"""Wall time of the fault campaign and of the claims, per flight and in lockstep groups, on a fixed subset.

The subset: the fault campaign (scenarios/campaigns/faults.yaml: every case, phase, controller and estimator)
with one seed instead of ten, and the claims' three figures (uavctl.claims fly_fig8/fig5/fig7) with 4 paired
seeds instead of 20, into a temporary folder; each flown with --no-lockstep and then with the default lockstep
groups (at most plan.LOCKSTEP_DEFAULT) on 2 workers, in `--repeats` rounds whose order of the two modes
alternates (the medians are recorded, with every timing). The machine is shared: the load average is recorded.

    python tools/lockstep_walltime.py [--record]    # --record: docs/lockstep_walltime.json and the README block
"""

from __future__ import annotations

import argparse
import datetime
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import lockstep_doc  # tools/lockstep_doc.py

from uavctl import claims, compare
from uavctl.atomic import write_json
from uavctl.lockstep.plan import LOCKSTEP_DEFAULT, plan_groups
from uavctl.sweep import expand_sweep

ROOT = Path(__file__).resolve().parent.parent
CAMPAIGN = ROOT / "scenarios" / "campaigns" / "faults.yaml"
CAMPAIGN_SEEDS, CLAIMS_SEEDS, WORKERS = 1, 4, 2


def campaign_s(out: Path, lockstep: bool) -> float:
    """Wall time of `uavctl batch` on the campaign subset (`lockstep`: its default, else --no-lockstep)."""
    cmd = [sys.executable, "-m", "uavctl.cli", "batch", str(CAMPAIGN), "--seeds", str(CAMPAIGN_SEEDS), "--workers",
           str(WORKERS), "--out", str(out), "--quiet", "--no-recording"]
    t0 = time.perf_counter()
    mode = [] if lockstep else ["--no-lockstep"]
    subprocess.run([*cmd, *mode], check=True, cwd=ROOT, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def claims_s(out: Path, lockstep: bool) -> float:
    """Wall time of flying the claims' three figures (without writing docs)."""
    t0 = time.perf_counter()
    for fly in (claims.fly_fig8, claims.fly_fig5, claims.fly_fig7):
        fly(out / fly.__name__, CLAIMS_SEEDS, WORKERS, LOCKSTEP_DEFAULT if lockstep else 1)
    return time.perf_counter() - t0


def campaign_tasks() -> list[int]:
    """[runs, tasks] of the campaign subset as `uavctl batch` plans it with the default lockstep groups."""
    groups = plan_groups(expand_sweep(CAMPAIGN, seeds=CAMPAIGN_SEEDS, recording=False), LOCKSTEP_DEFAULT, WORKERS)
    return [sum(map(len, groups)), len(groups)]


def claims_tasks(out: Path) -> list[int]:
    """Fly the claims' subset once with the default groups (untimed); [runs, tasks] as compare.fly_all planned
    them."""
    sizes: list[int] = []
    plan = compare.plan_groups

    def counted(runs, size, workers=1):
        groups = plan(runs, size, workers)
        sizes.extend(len(g) for g in groups)
        return groups

    compare.plan_groups = counted
    try:
        claims_s(out, True)
    finally:
        compare.plan_groups = plan
    return [sum(sizes), len(sizes)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", action="store_true")
    ap.add_argument("--repeats", type=int, default=3, help="rounds, the two modes' order alternating (medians)")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    doc: dict = {"campaign_seeds": CAMPAIGN_SEEDS, "claims_seeds": CLAIMS_SEEDS, "workers": WORKERS,
                 "group_size": LOCKSTEP_DEFAULT, "repeats": args.repeats}
    times: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        # untimed: loads the kernels (compiles them once after a source change), and counts the claims' tasks
        doc["claims_tasks"] = claims_tasks(t / "warm")
        doc["campaign_tasks"] = campaign_tasks()
        for r in range(args.repeats):
            for name, fn in (("claims", claims_s), ("campaign", campaign_s)):
                for mode in ((False, True) if r % 2 == 0 else (True, False)):  # who goes first alternates
                    key = f"{name}_{'lockstep' if mode else 'per_flight'}_s"
                    times.setdefault(key, []).append(fn(t / f"{key}{r}", mode))
                    print(f"round {r + 1}/{args.repeats} {key}: {times[key][-1]:.1f} s", flush=True)
    for key, values in times.items():
        doc[key], doc[key.removesuffix("_s") + "_all_s"] = statistics.median(values), values
    doc["load_average"] = [round(load, 1), round(os.getloadavg()[0], 1)]
    doc["date"] = datetime.date.today().isoformat()
    if args.record:
        write_json(lockstep_doc.WALLTIME, doc)
        lockstep_doc.update_readme()
        print(f"wrote {lockstep_doc.WALLTIME} and the lockstep block of {lockstep_doc.README}")


if __name__ == "__main__":
    main()
