"""Wall time of the fault campaign and of the claims, per flight and in lockstep groups, on a fixed subset.

The subset: the fault campaign (scenarios/campaigns/faults.yaml: every case, phase, controller and estimator)
with one seed instead of ten, and the claims' three figures (uavctl.claims fly_fig8/fig5/fig7) with 4 paired
seeds instead of 20, into a temporary folder; each flown with --no-lockstep and then with the default lockstep
groups (at most plan.LOCKSTEP_DEFAULT) on 2 workers. The machine is shared: the two modes run back to back,
and the load average is recorded.

    python tools/lockstep_walltime.py [--record]    # --record: docs/lockstep_walltime.json and the README block
"""

from __future__ import annotations

import argparse
import datetime
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import lockstep_doc  # tools/lockstep_doc.py

from uavctl import claims
from uavctl.atomic import write_json
from uavctl.lockstep.plan import LOCKSTEP_DEFAULT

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", action="store_true")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    doc: dict = {"campaign_seeds": CAMPAIGN_SEEDS, "claims_seeds": CLAIMS_SEEDS, "workers": WORKERS,
                 "group_size": LOCKSTEP_DEFAULT}
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        claims_s(t / "warm", True)  # loads the kernels (compiles them once after a source change)
        for name, fn in (("claims", claims_s), ("campaign", campaign_s)):
            for mode in (False, True):
                key = f"{name}_{'lockstep' if mode else 'per_flight'}_s"
                doc[key] = fn(t / key, mode)
                print(f"{key}: {doc[key]:.1f} s", flush=True)
    doc["load_average"] = [round(load, 1), round(os.getloadavg()[0], 1)]
    doc["date"] = datetime.date.today().isoformat()
    if args.record:
        write_json(lockstep_doc.WALLTIME, doc)
        lockstep_doc.update_readme()
        print(f"wrote {lockstep_doc.WALLTIME} and the lockstep block of {lockstep_doc.README}")


if __name__ == "__main__":
    main()
