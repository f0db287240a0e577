"""`uavctl compare`: one scenario flown with several controllers and estimators over paired seeds.

Every (controller, estimator) flies the same seeds. Per metric (report_table.KEY_METRICS) each group gets
n, the number of seeds missing the metric, mean and std; every controller but the baseline also gets the
paired difference to the baseline flown with the same estimator (uavctl.stats: 95 % t interval and
Wilcoxon p-value). compare.csv has one row per (controller, estimator, metric) with the numbers in their
own columns; compare.json holds the same rows and every run's result.
"""

from __future__ import annotations

import csv
import itertools
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from uavctl.atomic import atomic_path, write_json
from uavctl.batch import RunSpec, execute_group, execute_run
from uavctl.lockstep.plan import LOCKSTEP_DEFAULT, plan_groups
from uavctl.report_table import KEY_METRICS, lookup, number
from uavctl.runner import run_to_dir
from uavctl.scenario import Scenario
from uavctl.stats import paired, summarize

COLUMNS = ("controller", "estimator", "metric", "path", "n", "missing", "mean", "std", "baseline", "diff_n",
           "diff_mean", "diff_ci_low", "diff_ci_high", "diff_p_wilcoxon")


def _task(group: list[RunSpec], out: str) -> list[dict[str, Any]]:
    """Fly one planned group, a run alone or a lockstep group, into `out` as `uavctl batch` does; their
    results. A run that fails raises: a comparison needs every seed."""
    statuses = [execute_run(group[0], out, run_to_dir)] if len(group) == 1 else execute_group(group, out)
    for run, status in zip(group, statuses, strict=True):
        if status["status"] != "done":
            raise RuntimeError(f"{Path(out) / run.run_id}: {status['error']}\n{status.get('traceback', '')}")
    return [status["result"] for status in statuses]


def fly_all(scn: Scenario, scenario_file: Path, controllers: list[str], estimators: list[str], seeds: list[int],
            out: Path, workers: int = 1, recording: bool = True,
            lockstep: int = LOCKSTEP_DEFAULT) -> list[dict[str, Any]]:
    """Fly every (controller, estimator, seed) into out/<controller>-<estimator>-s<seed>; their results.

    Compatible runs fly in lockstep groups of at most `lockstep` (uavctl.lockstep.plan, as `uavctl batch`
    does), the same result files as one by one; 1: each run on its own.
    """
    jobs = [
        RunSpec(f"{c}-{e}-s{s}", str(scenario_file), scn, c, e, s, recording=recording)
        for c in controllers
        for e in estimators
        for s in seeds
    ]
    out.mkdir(parents=True, exist_ok=True)
    groups = plan_groups(jobs, lockstep, workers) if lockstep > 1 else [[j] for j in jobs]
    order = {id(j): i for i, j in enumerate(jobs)}
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            done = list(pool.map(_task, groups, itertools.repeat(str(out))))
    else:
        done = [_task(g, str(out)) for g in groups]
    by_job = {order[id(j)]: r for g, rs in zip(groups, done, strict=True) for j, r in zip(g, rs, strict=True)}
    return [by_job[i] for i in range(len(jobs))]


def by_seed(results: list[dict[str, Any]], controller: str, estimator: str, path: str,
            seeds: list[int]) -> list[float | None]:
    """The metric at `path` of each seed's run (None where missing or not a number; a run that did not
    finish "ok" counts as missing too)."""
    runs = {r["seed"]: r for r in results if r["controller"] == controller and r["estimator"] == estimator}
    return [number(lookup(runs[s], path)) if s in runs and runs[s]["outcome"] == "ok" else None for s in seeds]


def table_rows(results: list[dict[str, Any]], seeds: list[int], baseline: str,
               metrics: tuple[tuple[str, str], ...] = KEY_METRICS) -> list[dict[str, Any]]:
    """One row per (controller, estimator, metric) that any run has: summary and paired difference."""
    groups = list(dict.fromkeys((r["controller"], r["estimator"]) for r in results))
    rows = []
    for title, path in metrics:
        if not any(number(lookup(r, path)) is not None for r in results):
            continue
        for c, e in groups:
            vals = by_seed(results, c, e, path, seeds)
            s = summarize(vals)
            row: dict[str, Any] = {"controller": c, "estimator": e, "metric": title, "path": path, "n": s.n,
                                   "missing": s.missing, "mean": s.mean, "std": s.std, "baseline": None}
            if c != baseline and (baseline, e) in groups:
                d = paired(vals, by_seed(results, baseline, e, path, seeds))
                row.update(baseline=baseline, diff_n=d.n, diff_mean=d.mean, diff_ci_low=d.ci_low,
                           diff_ci_high=d.ci_high, diff_p_wilcoxon=d.p_value)
            rows.append({k: row.get(k) for k in COLUMNS})
    return rows


def _g(v: Any) -> str:
    return "" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))


def format_table(rows: list[dict[str, Any]]) -> str:
    """The rows as aligned text: mean ± std (n, missing) and the paired difference with its CI and p."""
    head = ["metric", "controller", "estimator", "n", "missing", "mean", "std", "Δ vs baseline", "95% CI", "p"]
    lines = [head]
    for r in rows:
        ci = f"[{_g(r['diff_ci_low'])}, {_g(r['diff_ci_high'])}]" if r["diff_ci_low"] is not None else ""
        delta = f"{_g(r['diff_mean'])} vs {r['baseline']}" if r["baseline"] else ""
        lines.append([r["metric"], r["controller"], r["estimator"], str(r["n"]), str(r["missing"]),
                      _g(r["mean"]), _g(r["std"]), delta, ci, _g(r["diff_p_wilcoxon"])])
    widths = [max(len(line[i]) for line in lines) for i in range(len(head))]
    out = ["  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip() for line in lines]
    out.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(out)


def write_rows(out: Path, rows: list[dict[str, Any]], payload: dict[str, Any]) -> None:
    """compare.json (payload + rows) and compare.csv (rows, numbers in their own columns; empty = none)."""
    write_json(out / "compare.json", {**payload, "rows": rows})
    with atomic_path(out / "compare.csv") as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(COLUMNS))
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)


def compare(
    scn: Scenario,
    scenario_file: Path,
    controllers: list[str],
    estimators: list[str] | None,
    seeds: int,
    out: Path,
    workers: int = 1,
    baseline: str | None = None,
    recording: bool = True,
    lockstep: int = LOCKSTEP_DEFAULT,
) -> str:
    """Fly every (controller, estimator, seed), write compare.csv/json in `out`, return the text table.

    Seeds are the scenario's seed and the next `seeds − 1`; baseline defaults to the first controller;
    `lockstep` as in fly_all.
    """
    estimators = estimators or [scn.estimator.kind]
    seed_list = [scn.seed + i for i in range(seeds)]
    baseline = baseline or controllers[0]
    results = fly_all(scn, scenario_file, controllers, estimators, seed_list, out, workers, recording, lockstep)
    rows = table_rows(results, seed_list, baseline)
    not_ok = {f"{r['controller']}-{r['estimator']}-s{r['seed']}": r["outcome"] for r in results if r["outcome"] != "ok"}
    payload = {"scenario": scn.name, "seeds": seed_list, "baseline": baseline, "not_ok": not_ok, "runs": results}
    write_rows(out, rows, payload)
    text = format_table(rows)
    if not_ok:
        text += "\nruns not ok (their metrics count as missing): " + ", ".join(f"{k} {v}" for k, v in not_ok.items())
    return text
