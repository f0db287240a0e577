"""`uavctl compare`: one scenario flown with several controllers and estimators over seeds, side by side."""

from __future__ import annotations

import csv
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from uavctl.atomic import atomic_path, write_json
from uavctl.report_table import format_rows, summarize
from uavctl.runner import run_to_dir
from uavctl.scenario import Scenario


def _one(args: tuple[Scenario, Path, str, str, int, str]) -> dict[str, Any]:
    scn, out, controller, estimator, seed, scenario_file = args
    return run_to_dir(scn, out, controller, estimator, seed, recording=True, scenario_file=scenario_file)


def compare(
    scn: Scenario,
    scenario_file: Path,
    controllers: list[str],
    estimators: list[str] | None,
    seeds: int,
    out: Path,
    workers: int = 1,
) -> str:
    """Fly every (controller, estimator, seed), write compare.csv/json in `out`, return the text table."""
    estimators = estimators or [scn.estimator.kind]
    jobs = [
        (scn, out / f"{c}-{e}-s{scn.seed + i}", c, e, scn.seed + i, str(scenario_file))
        for c in controllers
        for e in estimators
        for i in range(seeds)
    ]
    out.mkdir(parents=True, exist_ok=True)
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(_one, jobs))
    else:
        results = [_one(j) for j in jobs]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["controller"], r["estimator"]), []).append(r)
    rows = summarize(groups)
    write_json(out / "compare.json", {"scenario": scn.name, "rows": rows, "runs": results})
    with atomic_path(out / "compare.csv") as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return format_rows(rows)
