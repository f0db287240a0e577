"""The randomized fleet's numbers (docs/randomization.md, README): scenarios/sweeps/randomized_fleet.yaml flown.

    python tools/randomize_numbers.py --write [--workers N]   fly the sweep (80 flights), write
                                                              docs/randomization.json and both blocks
    python tools/randomize_numbers.py                         re-render the blocks from docs/randomization.json

Each flight's row keeps its outcome, its metrics and what its vehicle was (result.json's `physical`);
the blocks are computed from those rows: survival, mean ± sd, the paired difference ADRC − PID over
the seeds (same seed, same drawn vehicle; uavctl.stats: 95 % t interval, Wilcoxon p), and the rank
correlation of the height error with the drawn mass. tests/test_randomize_numbers.py fails when a block
drifts from the json, or when the json no longer matches the sweep's runs.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SWEEP = ROOT / "scenarios" / "sweeps" / "randomized_fleet.yaml"
DATA = ROOT / "docs" / "randomization.json"
DOC = ROOT / "docs" / "randomization.md"
README = ROOT / "README.md"
BLOCK = "randomize-numbers"  # <!-- randomize-numbers:start --> ... :end --> in README.md and docs/randomization.md
CONTROLLERS = ("pid", "adrc")
# (label, dotted path into result.json's metrics, format)
METRICS = (
    ("height RMS m", "altitude.rms_error", "{:.3f}"),
    ("climb rise s", "altitude.rise_time_s", "{:.2f}"),
    ("pitch RMS deg", "pitch.rms_error", "{:.2f}"),
)


def _fly(run: Any) -> dict[str, Any]:
    from uavctl.flight import Flight
    from uavctl.metrics import flight_metrics
    from uavctl.report_table import lookup
    from uavctl.runner import finite_or_none

    log = Flight(run.scenario, run.controller, run.estimator, run.seed).run()
    metrics = finite_or_none(flight_metrics(log))
    return {
        "run_id": run.run_id,
        "case": run.params.get("description", ""),
        "controller": run.controller,
        "seed": run.seed,
        "outcome": log.outcome,
        "outcome_cause": log.outcome_cause,
        "outcome_time_s": log.outcome_time_s,
        "metrics": {path: lookup(metrics, path) for _, path, _ in METRICS},
        "physical": log.physical,
    }


def run_ids() -> list[str]:
    """The run ids the sweep file gives now (no flying)."""
    from uavctl.sweep import expand_sweep

    return [r.run_id for r in expand_sweep(SWEEP, recording=False)]


def fly_fleet(workers: int) -> dict[str, Any]:
    from uavctl.sweep import expand_sweep

    runs = expand_sweep(SWEEP, recording=False)
    with ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(_fly, runs))
    return {"command": "python tools/randomize_numbers.py --write", "sweep": str(SWEEP.relative_to(ROOT)),
            "rows": rows}


# --- rendering -----------------------------------------------------------------------------------


def _mean_sd(xs: list[float], fmt: str) -> str:
    from uavctl.stats import summarize

    s = summarize(xs)
    if s.mean is None:
        return "-"
    return f"{fmt.format(s.mean)} ± {fmt.format(s.std)}" if s.std is not None else fmt.format(s.mean)


def _diff(a: list[float | None], b: list[float | None], fmt: str) -> str:
    from uavctl.stats import paired

    p = paired(a, b)
    if p.ci_low is None or p.ci_high is None or p.mean is None or p.p_value is None:
        return "-"
    signed = fmt.replace("{:", "{:+")
    return (f"{signed.format(p.mean)} [{signed.format(p.ci_low)}, {signed.format(p.ci_high)}], "
            f"p {p.p_value:.2g} (n {p.n})")


def _spearman(xs: list[float], ys: list[float | None]) -> str:
    from scipy.stats import spearmanr

    pairs = [(x, y) for x, y in zip(xs, ys, strict=True) if y is not None]
    if len(pairs) < 3:
        return "-"
    r = spearmanr([x for x, _ in pairs], [y for _, y in pairs])
    return f"{r.statistic:+.2f} (p {r.pvalue:.2g})"


def render(data: dict[str, Any], failures: bool = False) -> str:
    """The markdown block of README.md; with `failures` (docs/randomization.md), each flight not ok too."""
    rows = data["rows"]
    cases = list(dict.fromkeys(r["case"] for r in rows))
    seeds = sorted({r["seed"] for r in rows})
    lines = [
        f"`{data['command']}` flies `{data['sweep']}`: `scenarios/randomized_hover.yaml` (hover at 2 m, 1 m climb at "
        f"6 s, 12 s) over seeds {seeds[0]}..{seeds[-1]}, each seed a different drawn vehicle, flown by PID and ADRC "
        "(same seed, same vehicle). Mean ± sd over the flights that survived; ADRC − PID is the paired "
        "difference over the seeds both survived (95 % t interval, Wilcoxon p). ρ: Spearman rank correlation "
        "of the height RMS with the drawn mass.",
        "",
        "| spread | controller | survived | " + " | ".join(m[0] for m in METRICS) + " | ρ(height RMS, mass) |",
        "|---|---|---|" + "---|" * len(METRICS) + "---|",
    ]
    for case in cases:
        by_ctrl: dict[str, dict[int, dict]] = {c: {} for c in CONTROLLERS}
        for r in rows:
            if r["case"] == case:
                by_ctrl[r["controller"]][r["seed"]] = r
        label = case.removeprefix("spread ")
        for c in CONTROLLERS:
            flights = [by_ctrl[c][s] for s in seeds]
            ok = [f for f in flights if f["outcome"] == "ok"]
            cells = [_mean_sd([f["metrics"][path] for f in ok if f["metrics"][path] is not None], fmt)
                     for _, path, fmt in METRICS]
            rho = _spearman([f["physical"]["mass_kg"] for f in ok], [f["metrics"]["altitude.rms_error"] for f in ok])
            lines.append(f"| {label} | {c} | {len(ok)}/{len(flights)} | " + " | ".join(cells) + f" | {rho} |")
        diffs = []
        for _, path, fmt in METRICS:
            a = [_ok_metric(by_ctrl["adrc"][s], path) for s in seeds]
            b = [_ok_metric(by_ctrl["pid"][s], path) for s in seeds]
            diffs.append(_diff(a, b, fmt))
        lines.append(f"| {label} | ADRC − PID | | " + " | ".join(diffs) + " | |")
    if failures:
        lines += ["", "Flights not ok, with their drawn vehicle (mass; slowest motor τ; lowest thrust limit):", ""]
        bad = [r for r in rows if r["outcome"] != "ok"]
        for r in sorted(bad, key=lambda r: (r["case"], r["seed"], r["controller"])):
            p = r["physical"]
            lines.append(
                f"- {r['case']}, seed {r['seed']}, {r['controller']}: {r['outcome']} at {r['outcome_time_s']:.2f} s "
                f"({r['outcome_cause']}); mass {p['mass_kg']:.3f} kg, τ max {max(p['motor_tau_s']) * 1e3:.0f} ms, "
                f"thrust limit min {min(p['thrust_max_n']):.2f} N"
            )
        if not bad:
            lines.append("- none")
    return "\n".join(lines)


def _ok_metric(row: dict, path: str) -> float | None:
    return row["metrics"][path] if row["outcome"] == "ok" else None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="fly the sweep and write docs/randomization.json")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    from uavctl import docblock
    from uavctl.atomic import write_text

    if args.write:
        write_text(DATA, json.dumps(fly_fleet(args.workers), indent=1, sort_keys=True) + "\n")
    data = json.loads(DATA.read_text(encoding="utf-8"))
    for path, body in ((README, render(data)), (DOC, render(data, failures=True))):
        docblock.write(path, BLOCK, body)
    print(render(data, failures=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
