"""The fault campaign's report: survival matrix (kind × sensor, EKF beside complementary) and detection latency.

A campaign is a batch whose runs carry a `description` override "case <kind>/<sensor>"
(scenarios/campaigns/faults.yaml). `summarize(batch_dir)` reduces its summary.parquet to a small JSON-ready
dict (per cell: flights ok / flown per estimator, detection counts and latencies of the EKF, the no-fault
flights' false alarms and NEES); `fig_survival` draws the matrix; `markdown` renders the tables that
`uavctl report` appends and that tools/campaign_readme.py writes into README.md and docs/campaign.md.
"""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

CASE_PREFIX = "case "
# Cells no height estimator can be blamed for, and why (the README lists them with their numbers). None since
# the IMU gap and the frozen accelerometer are flown through (uavctl/stages/control.py, uavctl/control/height.py).
EXCLUDED: dict[str, str] = {}
NO_FAULT = "none/none"
# The no-fault cells: kind "none", on the nominal vehicle (none/none) or on vehicles drawn per flight
# (none/randomized: mass, inertia, motor lag, thrust limits, sensor biases, wind; uavctl/randomize.py).
NO_FAULT_KIND = "none"
SENSORS = ("accel", "imu", "baro", "rtk", "ultrasonic")
LATENCY = "metrics.fdi.windows[0].detection_latency_s"


def is_campaign(rows: list[dict[str, Any]]) -> bool:
    """True if the batch's rows are campaign runs (a `case ...` description override)."""
    return any(str(r.get("param.description") or "").startswith(CASE_PREFIX) for r in rows)


def read_rows(batch_dir: Path) -> list[dict[str, Any]]:
    """The finished runs of a batch (summary.parquet), [] if it has none."""
    path = Path(batch_dir) / "summary.parquet"
    if not path.is_file():
        return []
    return [r for r in pq.read_table(path).to_pylist() if r.get("status") == "done"]


def _cell(row: dict[str, Any]) -> str:
    return str(row["param.description"]).removeprefix(CASE_PREFIX)


def summarize(batch_dir: Path) -> dict[str, Any]:
    """Per cell "kind/sensor": {"survival": {estimator: [ok, flown]}, "detection": {...}}; and "no_fault"."""
    rows = [r for r in read_rows(batch_dir) if str(r.get("param.description") or "").startswith(CASE_PREFIX)]
    cells: dict[str, dict[str, Any]] = {}
    for r in rows:
        cell = cells.setdefault(_cell(r), {"survival": {}, "latencies": [], "ekf_flights": 0, "failed": []})
        ok_n = cell["survival"].setdefault(r["estimator"], [0, 0])
        ok_n[0] += r.get("outcome") == "ok"
        ok_n[1] += 1
        if r.get("outcome") != "ok":
            cell["failed"].append(f"{r['scenario']}/{r['controller']}-{r['estimator']}-s{r['seed']}")
        if r["estimator"] == "ekf" and "metrics.fdi.false_alarms" in r:
            cell["ekf_flights"] += 1
            if r.get(LATENCY) is not None:
                cell["latencies"].append(float(r[LATENCY]))
    out: dict[str, Any] = {"flights": len(rows), "cells": {}}
    for name, c in sorted(cells.items()):
        lat = c["latencies"]
        out["cells"][name] = {
            "survival": dict(sorted(c["survival"].items())),
            "detection": {
                "detected": len(lat),
                "flights": c["ekf_flights"],
                "median_s": round(statistics.median(lat), 3) if lat else None,
                "max_s": round(max(lat), 3) if lat else None,
            },
            "not_ok": sorted(c["failed"])[:12],
        }
    quiet = [r for r in rows if _is_no_fault(_cell(r)) and r["estimator"] == "ekf" and "metrics.fdi.false_alarms" in r]
    nees = [r["metrics.fdi.nees_inside_95"] for r in quiet if r.get("metrics.fdi.nees_inside_95") is not None]
    out["no_fault"] = {
        "cells": sorted({_cell(r) for r in quiet}),
        "flights": len(quiet),
        "false_alarms": int(sum(r.get("metrics.fdi.false_alarms") or 0 for r in quiet)),
        "nees_inside_95_mean": round(float(np.mean(nees)), 3) if nees else None,
        "nees_inside_95_min": round(float(np.min(nees)), 3) if nees else None,
        "nees_inside_95_below_0_9": int(sum(x < 0.9 for x in nees)),
    }
    return out


def _is_no_fault(cell: str) -> bool:
    return cell.split("/")[0] == NO_FAULT_KIND


def _rows(cells: dict[str, Any]) -> list[tuple[str, dict[str, str]]]:
    """The matrix's rows: (label, {sensor: cell}); a kind per row, and each no-fault cell a row of its own
    with its count in the first column (it has no sensor)."""
    kinds = sorted({c.split("/")[0] for c in cells if not _is_no_fault(c)})
    rows = [(c if c != NO_FAULT else NO_FAULT_KIND, {SENSORS[0]: c}) for c in sorted(cells) if _is_no_fault(c)]
    return rows + [(k, {s: f"{k}/{s}" for s in SENSORS}) for k in kinds]


def _fraction(ok_n: list[int] | None) -> float:
    return ok_n[0] / ok_n[1] if ok_n and ok_n[1] else float("nan")


def fig_survival(panels: dict[str, dict[str, Any]], path: Path) -> Path:
    """Survival matrices side by side: panels {title: (summary, estimator)}, colour = fraction of flights ok."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavctl.atomic import atomic_path

    rows = _rows({c: None for p in panels.values() for c in p["summary"]["cells"]})
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 0.45 * len(rows) + 1.6), squeeze=False)
    for ax, (title, p) in zip(axes[0], panels.items(), strict=True):
        cells = p["summary"]["cells"]
        m = np.full((len(rows), len(SENSORS)), np.nan)
        for i, (_, names) in enumerate(rows):
            for j, s in enumerate(SENSORS):
                cell = cells.get(names.get(s, ""))
                if cell:
                    m[i, j] = _fraction(cell["survival"].get(p["estimator"]))
                    n = cell["survival"].get(p["estimator"], [0, 0])
                    if n[1]:
                        ax.text(j, i, f"{n[0]}/{n[1]}", ha="center", va="center", fontsize=7)
        ax.imshow(m, vmin=0.0, vmax=1.0, cmap="RdYlGn", aspect="auto")
        ax.set_xticks(range(len(SENSORS)), SENSORS, rotation=30, fontsize=8)
        ax.set_yticks(range(len(rows)), [label for label, _ in rows], fontsize=8)
        ax.set_title(title, fontsize=9)
    fig.suptitle("Fault campaign: flights ok / flown (colour: fraction ok)", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def _ok(ok_n: list[int] | None) -> str:
    return f"{ok_n[0]}/{ok_n[1]}" if ok_n else "-"


def markdown(after: dict[str, Any], before: dict[str, Any] | None = None) -> list[str]:
    """The survival and detection tables (and, with `before`, main's EKF before the FDI beside them)."""
    head = ["cell (kind/sensor)", *(["EKF before"] if before else []), "EKF", "complementary",
            "EKF isolated the sensor", "latency median / max (s)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, c in after["cells"].items():
        s, d = c["survival"], c["detection"]
        prior = [_ok((before or {}).get("cells", {}).get(name, {}).get("survival", {}).get("ekf"))] if before else []
        lat = f"{d['median_s']:.2f} / {d['max_s']:.2f}" if d["median_s"] is not None else "-"
        row = [name, *prior, _ok(s.get("ekf")), _ok(s.get("complementary")), f"{d['detected']}/{d['flights']}", lat]
        lines.append("| " + " | ".join(row) + " |")
    nf = after["no_fault"]
    lines += ["", f"No-fault flights (EKF, cells {', '.join(nf.get('cells', [NO_FAULT]))}): {nf['flights']}, "
              f"false alarms (isolations): {nf['false_alarms']}; "
              f"fraction of steps with the (z, vz) NEES inside the 95 % χ²(2) band: mean {nf['nees_inside_95_mean']}, "
              f"lowest flight {nf['nees_inside_95_min']}, {nf.get('nees_inside_95_below_0_9', '-')} flights below 0.9 "
              "(the per-flight fraction of a filter consistent by construction scatters as widely: "
              "python tools/nees_reference.py)."]
    losses = [name for name, c in after["cells"].items()
              if _fraction(c["survival"].get("ekf")) < _fraction(c["survival"].get("complementary"))]
    short = [name for name, c in after["cells"].items() if _fraction(c["survival"].get("ekf")) < 1.0]
    lines += ["", "Where the EKF loses to the complementary filter: " + (", ".join(losses) or "nowhere") + ".",
              "Cells where some EKF flight did not end ok: " + (", ".join(short) or "none") + "."]
    return lines


BLOCK = "campaign"  # README.md's <!-- campaign:start --> ... <!-- campaign:end --> (uavctl.docblock)


def readme_block(data: dict[str, Any]) -> str:
    """The body of the README's campaign block, rendered from docs/campaign.json ({"command", "before", "after"})."""
    lines = ["",
             f"Generated by `{data['command']}` from the committed docs/campaign.json; "
             f"{data['after']['flights']} flights after, {data['before']['flights']} before (main's EKF without the "
             "FDI). Figure: [docs/campaign_survival.png](docs/campaign_survival.png); every "
             "flight not ok: [docs/campaign.md](docs/campaign.md). " + data.get("note", ""), "",
             *markdown(data["after"], data["before"]), "",
             "Cells excluded from \"the EKF survives every flight the vehicle can survive\": "
             + ("; ".join(f"{cell}: {why}" for cell, why in EXCLUDED.items()) or "none") + ".", ""]
    return "\n".join(lines)
