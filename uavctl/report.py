"""`uavctl report DIR`: the paper's Figures 5-8 and sweep plots as PNGs, and report.md with the tables.

DIR is any directory of runs (a batch, a compare, a demo): every `result.json` below it is a run, and its
`flight.npz` (when present) the time series. Figures are drawn only from runs that have the data a figure
needs: Fig. 5/6 need interference windows and height measurements, Fig. 7 a moving altitude reference
with both the EKF and the complementary filter, Fig. 8 a pitch step. A batch's `summary.parquet` adds the
swept parameters (metric-versus-parameter plots, spread over seeds) and the failed runs.

Matplotlib is used through `Figure` objects on the Agg canvas (no pyplot, no global backend switch).
"""

from __future__ import annotations

import json
import math
import os
import re
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from uavctl import report_campaign
from uavctl.atomic import atomic_path, write_text
from uavctl.flightlog import FlightLog, Window
from uavctl.registry import ALTITUDE_ESTIMATORS, ATTITUDE_CONTROLLERS, TRUTH
from uavctl.report_table import KEY_METRICS, lookup, mean_std, number

FIGURES_DIR = "figures"
REPORT_FILE = "report.md"
WORST_PER_SCENARIO = 3
# What "worst" means for a scenario: the tracking error of the axis its setpoints step (a pitch step is
# judged by pitch, not by the altitude it holds meanwhile); without a step the first of WORST_BY it has.
STEP_AXES = ("pitch", "roll", "yaw", "altitude")
WORST_BY = ("metrics.altitude.rms_error", "metrics.estimate.height_rms_error_m", "metrics.pitch.rms_error")
SWEEP_METRICS_MAX = 6  # panels in one metric-versus-parameter figure
# Fig. 5/6 need interference on a height sensor that switches on during the flight (the paper's jammer at
# 12.5 s), not one that lasts the whole flight (that is a sensor configuration, as in Fig. 7's scenario)
HEIGHT_TARGETS = ("baro", "rtk", "ultrasonic")
REFERENCE_MOVES_M = 0.05  # Fig. 7 needs an altitude reference that moves at least this much
PREFERRED = {"estimator": (*ALTITUDE_ESTIMATORS.builtins(), TRUTH), "controller": ATTITUDE_CONTROLLERS.builtins()}
COLORS = {"truth": "black", "ekf": "tab:blue", "complementary": "tab:orange", "reference": "tab:green",
          "baro": "tab:gray", "range": "tab:purple", "gnss": "tab:green", "pid": "tab:red",
          "adrc": "tab:blue", "ladrc": "tab:green", "setpoint": "black"}
PLUGIN_COLORS = ("tab:pink", "tab:brown", "tab:olive", "gold", "teal", "navy")


def color_of(name: str) -> str:
    """A line's colour: the built-ins' own, and for a plug-in one picked by its name (stable across figures)."""
    return COLORS.get(name) or PLUGIN_COLORS[zlib.crc32(name.encode()) % len(PLUGIN_COLORS)]


@dataclass
class Run:
    """A run found under the report directory."""

    result: dict[str, Any]
    run_dir: Path
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def scenario(self) -> str:
        return str(self.result.get("scenario"))

    @property
    def npz(self) -> Path:
        return self.run_dir / ((self.result.get("files") or {}).get("timeseries") or "flight.npz")

    @property
    def recording(self) -> Path | None:
        name = (self.result.get("files") or {}).get("recording")
        return self.run_dir / name if name and (self.run_dir / name).is_file() else None

    def label(self) -> str:
        return f"{self.result.get('controller')}-{self.result.get('estimator')}-s{self.result.get('seed')}"


# --- finding runs -------------------------------------------------------------------------------------


def find_runs(root: Path) -> tuple[list[Run], list[str]]:
    """Every run under `root` (result.json files), with the swept parameters from batch manifests; and
    the files left out because they cannot be read (path: why), which the report lists."""
    params: dict[Path, dict[str, Any]] = {}
    skipped: list[str] = []
    for manifest in sorted(root.rglob("batch.json")):
        try:
            entries = json.loads(manifest.read_text(encoding="utf-8")).get("runs", [])
            params.update({(manifest.parent / e["run_id"]).resolve(): e.get("params") or {} for e in entries})
        except (OSError, ValueError, AttributeError, KeyError, TypeError) as exc:
            skipped.append(f"{manifest}: not a batch manifest ({type(exc).__name__}: {exc})")
    runs = []
    for path in sorted(root.rglob("result.json")):
        try:
            result = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            skipped.append(f"{path}: unreadable ({type(exc).__name__}: {exc})")
            continue
        if isinstance(result, dict) and "scenario" in result:
            runs.append(Run(result, path.parent, params.get(path.parent.resolve(), {})))
        else:
            skipped.append(f"{path}: not a run's result (no scenario)")
    return runs, skipped


class NoRunsError(FileNotFoundError):
    """A folder without a single readable run (result.json) or batch summary to report on (exit 2)."""


def failed_rows(root: Path) -> tuple[list[dict[str, Any]], dict[Path, str]]:
    """Summary rows of runs that did not finish (errors, timeouts) from any batch under `root`; and the
    summaries that cannot be read (path -> why), which the report lists as it does unreadable results."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows, unreadable = [], {}
    for path in sorted(root.rglob("summary.parquet")):
        try:
            with open(path, "rb") as f:  # one handle: a running batch replaces its summary by a rename
                table = pq.read_table(f, columns=["run_id", "status", "error"]).to_pylist()
        except (OSError, ValueError, KeyError, pa.ArrowException) as exc:
            unreadable[path] = f"{path}: unreadable ({type(exc).__name__}: {exc})"
            continue
        rows += [r for r in table if r["status"] != "done"]
    return rows, unreadable


def _rank(run: Run) -> tuple:
    """Sort key for the run that represents its scenario: preferred estimator and controller, low seed."""
    def pref(kind: str) -> int:
        order = PREFERRED[kind]
        value = run.result.get(kind)
        return order.index(value) if value in order else len(order)

    return (bool(run.params), pref("estimator"), pref("controller"), run.result.get("seed") or 0,
            str(run.run_dir))


def _load(run: Run) -> FlightLog | None:
    return FlightLog.load_npz(run.npz) if run.npz.is_file() else None


# --- figures ------------------------------------------------------------------------------------------


def _save(fig: Figure, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    return path


def _shade(ax: Axes, windows: Sequence[Window]) -> None:
    """Interference windows: their union shaded once (overlaps do not darken), dropouts hatched on top."""
    spans: list[list[float]] = []
    for w in sorted(windows, key=lambda w: w.start_s):
        if spans and w.start_s <= spans[-1][1]:
            spans[-1][1] = max(spans[-1][1], w.end_s)
        else:
            spans.append([w.start_s, w.end_s])
    kinds = ", ".join(dict.fromkeys(f"{w.kind} {w.target}" for w in windows if w.kind != "dropout"))
    for i, (a, b) in enumerate(spans):
        ax.axvspan(a, b, color="tab:red", alpha=0.1, lw=0, label=f"interference ({kinds})" if i == 0 and kinds
                   else None)
    drop_targets = ", ".join(dict.fromkeys(w.target for w in windows if w.kind == "dropout"))
    for i, w in enumerate(w for w in windows if w.kind == "dropout"):
        ax.axvspan(w.start_s, w.end_s, facecolor="none", edgecolor="tab:red", alpha=0.5, hatch="//", lw=0,
                   label=f"dropout ({drop_targets})" if i == 0 else None)


def _finite(*arrays: np.ndarray) -> bool:
    return all(np.isfinite(a).any() for a in arrays)


def _title(run: Run, what: str) -> str:
    return f"{what}\n{run.scenario} · {run.label()}"


def fig_height(run: Run, log: FlightLog, path: Path) -> Path:
    """Fig. 5: raw height data vs the filtered estimate vs the truth, through the interference windows."""
    fig = Figure(figsize=(9, 4.5), layout="constrained")
    ax = fig.subplots()
    t = log.t_s
    _shade(ax, log.windows)
    for name, col in (("baro", "meas_baro_z"), ("range", "meas_range_z"), ("gnss", "meas_gnss_z")):
        z = getattr(log, col)
        if np.isfinite(z).any():
            ax.plot(t, z, ".", ms=2.5, color=COLORS[name], alpha=0.6, label=f"raw {name}")
    if np.isfinite(log.height_ekf).any():
        ax.plot(t, log.height_ekf, color=COLORS["ekf"], lw=1.4, label="EKF (filtered)")
    if log.estimator != "ekf":
        ax.plot(t, log.est_z, color=color_of(log.estimator), lw=1.2,
                label=f"{log.estimator} (flown)")
    ax.plot(t, log.true_pos_w[:, 2], color=COLORS["truth"], lw=1.0, ls="--", label="truth")
    # the raw data's spread is the point of the figure, but not its rare outliers (metres off)
    raw = np.concatenate([h[np.isfinite(h)] for h in (log.meas_baro_z, log.meas_range_z, log.meas_gnss_z)])
    spread = np.percentile(raw, [1.0, 99.0]) if raw.size else np.array([])
    _limit_to(ax, log.true_pos_w[:, 2], log.height_ekf, spread, margin=0.1)
    ax.set(xlabel="time (s)", ylabel="height (m)", title=_title(run, "Height before and after filtering"))
    ax.legend(loc="best", fontsize=8, ncols=2)
    return _save(fig, path)


def fig_vspeed(run: Run, log: FlightLog, path: Path) -> Path:
    """Fig. 6: vertical speed, the estimate (±2σ) vs the truth, and the differenced raw height."""
    fig = Figure(figsize=(9, 4.5), layout="constrained")
    ax = fig.subplots()
    t = log.t_s
    _shade(ax, log.windows)
    raw = log.height_raw
    ok = np.isfinite(raw)
    if ok.sum() > 2:
        # unfiltered: a finite difference of the raw height, as the paper's "before filtering" curve
        ax.plot(t[ok][1:], np.diff(raw[ok]) / np.diff(t[ok]), color=COLORS["baro"], lw=0.5, alpha=0.3,
                label="raw (differenced height)")
    vz, sd = log.est_vz, log.est_vz_std
    ax.fill_between(t, vz - 2 * sd, vz + 2 * sd, color=COLORS["ekf"], alpha=0.2, lw=0, label="±2σ")
    ax.plot(t, vz, color=COLORS["ekf"], lw=1.4, label=f"{log.estimator} estimate")
    ax.plot(t, log.true_vel_w[:, 2], color=COLORS["truth"], lw=1.0, ls="--", label="truth")
    _limit_to(ax, log.true_vel_w[:, 2], vz)
    ax.set(xlabel="time (s)", ylabel="vertical speed (m/s)",
           title=_title(run, "Vertical speed before and after filtering"))
    ax.legend(loc="best", fontsize=8, ncols=2)
    return _save(fig, path)


def fig_estimators(run: Run, log: FlightLog, path: Path) -> Path:
    """Fig. 7: EKF vs complementary filter vs the reference height vs the truth."""
    fig = Figure(figsize=(9, 4.5), layout="constrained")
    ax = fig.subplots()
    t = log.t_s
    _shade(ax, log.windows)
    ax.plot(t, log.sp_pos_w[:, 2], color=COLORS["reference"], lw=2.0, alpha=0.7, label="reference")
    ax.plot(t, log.height_complementary, color=COLORS["complementary"], lw=1.2, label="complementary")
    ax.plot(t, log.height_ekf, color=COLORS["ekf"], lw=1.2, label="EKF")
    for name in log.estimators:  # a plug-in flown beside them
        if not ALTITUDE_ESTIMATORS.is_builtin(name):
            ax.plot(t, log.height_of(name), color=color_of(name), lw=1.2, label=name)
    ax.plot(t, log.true_pos_w[:, 2], color=COLORS["truth"], lw=1.0, ls="--", label="truth")
    _limit_to(ax, log.true_pos_w[:, 2], log.sp_pos_w[:, 2])
    ax.set(xlabel="time (s)", ylabel="height (m)", title=_title(run, "EKF vs complementary filter"))
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


FIG8_BAND = "±1 std over seeds"


def _mean_band(logs: Sequence[FlightLog], column: str, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std over the logs of the pitch in `column` (deg), each resampled onto `t`."""
    rows = np.array([np.interp(t, lg.t_s, np.degrees(getattr(lg, column)[:, 1])) for lg in logs])
    return rows.mean(axis=0), rows.std(axis=0, ddof=1) if len(logs) > 1 else np.zeros(t.size)


def fig_pitch_step(panels: Sequence[tuple[str, Sequence[tuple[Run, FlightLog]]]], path: Path) -> Path:
    """Fig. 8: the pitch step, one panel per set of runs (e.g. true attitude / through the AHRS).

    Per controller (each its own colour) the true pitch is the mean over the seeds (solid) with a ±1 std
    band; where the controllers flew on an estimate, the estimate they saw is drawn dashed (its mean), so
    an estimator's bias or wander is not read as the controller's overshoot. Zoomed on the first step.
    """
    fig = Figure(figsize=(9, 4.0 * len(panels) + 0.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(panels), 1, squeeze=False)).ravel()
    for ax, (title, runs) in zip(axes, panels, strict=True):
        first = runs[0][1]
        step = next(s for s in first.steps if s.channel == "pitch")
        t = np.arange(step.t_s - 0.5, min(first.t_s[-1], step.t_s + 3.0), 1.0 / first.log_hz)
        ax.plot(t, np.interp(t, first.t_s, np.degrees(first.sp_euler[:, 1])), color=COLORS["setpoint"], lw=1.2,
                ls=":", label="setpoint")
        by_controller: dict[str, list[FlightLog]] = {}
        for run, log in runs:
            by_controller.setdefault(str(run.result.get("controller")), []).append(log)
        for name, logs in sorted(by_controller.items(), key=lambda kv: _controller_order(kv[0])):
            color = color_of(name)
            label = name.upper() if ATTITUDE_CONTROLLERS.is_builtin(name) else name
            mean, std = _mean_band(logs, "true_euler", t)
            ax.fill_between(t, mean - std, mean + std, color=color, alpha=0.18, lw=0)
            ax.plot(t, mean, color=color, lw=1.6, label=f"{label} true pitch (mean of {len(logs)} seeds)")
            if logs[0].estimator != "truth":
                est, _ = _mean_band(logs, "est_euler", t)
                ax.plot(t, est, color=color, lw=1.1, ls="--", label=f"{label} AHRS estimate (mean)")
        ax.set(xlabel="time (s)", ylabel="pitch (deg)",
               title=f"{title}: pitch step {math.degrees(step.before):g}° → {math.degrees(step.after):g}°, "
                     f"band {FIG8_BAND}")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=7, ncols=2)
    return _save(fig, path)


def _controller_order(name: str) -> int:
    order = PREFERRED["controller"]
    return order.index(name) if name in order else len(order)


def _limit_to(ax: Axes, *series: np.ndarray, margin: float = 0.5) -> None:
    """Y limits around the given series (so raw data spikes do not squash the curves that matter)."""
    vals = np.concatenate([s[np.isfinite(s)] for s in series])
    if vals.size:
        lo, hi = float(vals.min()), float(vals.max())
        pad = max(margin * (hi - lo), 0.2)
        ax.set_ylim(lo - pad, hi + pad)


# --- sweep plots ---------------------------------------------------------------------------------------


def swept_params(runs: Sequence[Run]) -> list[str]:
    """Parameters (override key paths) that take more than one value among the runs."""
    keys = sorted({k for r in runs for k in r.params})
    return [k for k in keys if len({json.dumps(r.params.get(k), default=str) for r in runs}) > 1]


def sweep_metrics(runs: Sequence[Run]) -> list[tuple[str, str]]:
    """(title, path) of the key metrics with numbers in these runs (at most SWEEP_METRICS_MAX)."""
    cols = [(t, p) for t, p in KEY_METRICS if any(number(lookup(r.result, p)) is not None for r in runs)]
    return cols[:SWEEP_METRICS_MAX]


UNIT_SUFFIXES = {"_s": "s", "_m": "m", "_mps": "m/s", "_mps2": "m/s²", "_deg": "deg", "_nm": "N·m", "_n": "N",
                 "_hz": "Hz", "_kg": "kg", "_rad": "rad", "_rps": "rad/s"}
FIELD_LABELS = {"factor": ("noise factor", "× nominal σ"), "probability": ("spike probability", "per sample"),
                "size": ("spike size", "sensor units"), "start_s": ("start", "s"), "duration_s": ("duration", "s")}
_INDEXED = re.compile(r"^(\w+)\[(\d+)\]\.(\w+)$")


def param_label(param: str, runs: Sequence[Run]) -> str:
    """An axis label with a unit for a swept key path: `interference[1].factor` becomes "baro noise
    factor (× nominal σ)" from the scenario's event 1; other paths their last part with the unit of
    its suffix (`duration_s` -> "(s)")."""
    m = _INDEXED.match(param)
    if m and m.group(1) == "interference":
        event = _scenario_item(runs, "interference", int(m.group(2)))
        what, unit = FIELD_LABELS.get(m.group(3), (m.group(3).replace("_", " "), ""))
        prefix = f"{event.get('target')} " if event and event.get("target") else ""
        if m.group(3) == "size" and event and event.get("target") in HEIGHT_TARGETS:
            unit = "m"
        return f"{prefix}{what} ({unit})" if unit else f"{prefix}{what}"
    last = param.rsplit(".", 1)[-1]
    for suffix, unit in sorted(UNIT_SUFFIXES.items(), key=lambda kv: -len(kv[0])):
        if last.endswith(suffix):
            return f"{last.removesuffix(suffix).replace('_', ' ')} ({unit})"
    return last.replace("_", " ")


def _scenario_item(runs: Sequence[Run], key: str, index: int) -> dict[str, Any] | None:
    """Item `index` of list `key` in the first run's scenario file (None if it cannot be read)."""
    import yaml

    for r in runs:
        name = r.result.get("scenario_file")
        if not name:
            continue
        try:
            doc = yaml.safe_load(Path(name).read_text(encoding="utf-8"))
            return doc[key][index]
        except (OSError, ValueError, KeyError, IndexError, TypeError, yaml.YAMLError):
            return None
    return None


def fig_sweep(runs: Sequence[Run], param: str, metrics: Sequence[tuple[str, str]], path: Path) -> Path:
    """Metric versus one swept parameter: mean ± std over seeds, one line per other-settings group."""
    xs_all = sorted({json.dumps(r.params.get(param), default=str) for r in runs})
    numeric = all(number(json.loads(x)) is not None for x in xs_all)
    position = {x: (float(json.loads(x)) if numeric else i) for i, x in enumerate(xs_all)}
    groups: dict[str, dict[str, list[Run]]] = {}
    for r in runs:
        others = {k: v for k, v in r.params.items() if k != param}
        key = f"{r.scenario} {r.result.get('controller')}-{r.result.get('estimator')}"
        key += f" {json.dumps(others, sort_keys=True)}" if others else ""
        groups.setdefault(key, {}).setdefault(json.dumps(r.params.get(param), default=str), []).append(r)
    # a small sideways offset per group, so that error bars at the same x do not hide each other
    span = (max(position.values()) - min(position.values())) or 1.0
    shift = {key: (gi - (len(groups) - 1) / 2) * 0.012 * span for gi, key in enumerate(sorted(groups))}
    xlabel = param_label(param, runs)
    ncols = min(3, len(metrics))
    nrows = math.ceil(len(metrics) / ncols)
    fig = Figure(figsize=(4.2 * ncols, 3.4 * nrows + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax, (title, mpath) in zip(axes, metrics, strict=False):
        for gi, (key, by_x) in enumerate(sorted(groups.items())):
            pts = []
            for x, rs in by_x.items():
                vals = [v for v in (number(lookup(r.result, mpath)) for r in rs) if v is not None]
                if vals:
                    pts.append((position[x], float(np.mean(vals)), float(np.std(vals, ddof=1))
                                if len(vals) > 1 else 0.0))
            if pts:
                pts.sort()
                px, pm, ps = (np.array(c) for c in zip(*pts, strict=True))
                ax.errorbar(px + shift[key], pm, yerr=ps, marker="o", ms=4, capsize=3, lw=1.2,
                            color=f"C{gi % 10}", label=key if ax is axes[0] else None)
        ax.set(xlabel=xlabel, ylabel=title, title=title)
        if not numeric:
            ax.set_xticks(range(len(xs_all)), [json.loads(x) if len(x) < 12 else x[:10] + "…"
                                               for x in xs_all], rotation=30)
        ax.grid(alpha=0.3)
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    fig.legend(loc="outside lower center", fontsize=7, ncols=2)
    fig.suptitle(f"Sweep over the {xlabel} (mean ± std over seeds)")
    return _save(fig, path)


# --- tables --------------------------------------------------------------------------------------------


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    def cell(x: str) -> str:
        return x.replace("|", "\\|")

    out = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    return out + ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]


def _params_label(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={json.dumps(v, default=str)}" for k, v in sorted(params.items())) or "-"


def group_table(runs: Sequence[Run]) -> list[str]:
    """Markdown rows: one per (controller, estimator, parameters), mean ± std of the key metrics."""
    cols = [(t, p) for t, p in KEY_METRICS if any(lookup(r.result, p) is not None for r in runs)]
    groups: dict[tuple[str, str, str], list[Run]] = {}
    for r in runs:
        key = (str(r.result.get("controller")), str(r.result.get("estimator")), _params_label(r.params))
        groups.setdefault(key, []).append(r)
    rows = []
    for (controller, estimator, params), rs in sorted(groups.items()):
        not_ok = sum(r.result.get("outcome") != "ok" for r in rs)
        rows.append([controller, estimator, params, str(len(rs)), str(not_ok),
                     *(mean_std([lookup(r.result, p) for r in rs]) for _, p in cols)])
    return _md_table(["controller", "estimator", "parameters", "runs", "not ok", *(t for t, _ in cols)], rows)


def worst_runs(runs: Sequence[Run], n: int = WORST_PER_SCENARIO) -> tuple[str | None, list[Run]]:
    """The `n` worst runs of one scenario: not-ok outcomes first, then the largest `scenario_metric`."""
    metric = scenario_metric(runs)

    def badness(r: Run) -> tuple[bool, float]:
        v = number(lookup(r.result, metric)) if metric else None
        return (r.result.get("outcome") == "ok", -(v if v is not None else -math.inf))

    return metric, sorted(runs, key=badness)[:n]


def scenario_metric(runs: Sequence[Run]) -> str | None:
    """The metric a scenario is judged by: the RMS error of the axis its setpoints step (STEP_AXES order),
    else the first of WORST_BY that its runs have; None if they have none."""
    stepped = [f"metrics.{a}.rms_error" for a in STEP_AXES
               if any(lookup(r.result, f"metrics.{a}.step") for r in runs)]
    return next((p for p in (*stepped, *WORST_BY) if any(number(lookup(r.result, p)) is not None for r in runs)),
                None)


GNSS_FIX_NAMES = ("none", "3D", "RTK float", "RTK fixed")


def fig_gnss(run: Run, log: FlightLog, path: Path) -> Path:
    """The GNSS receiver along the flight: C/N0 and the link's J/S, fix state and hAcc, the position error."""
    fig = Figure(figsize=(9, 7.5), layout="constrained")
    ax_link, ax_fix, ax_err = fig.subplots(3, 1, sharex=True)
    t = log.t_s
    spoofed = log.gnss_spoofed > 0.5
    for ax in (ax_link, ax_fix, ax_err):
        if spoofed.any():
            ax.fill_between(t, 0, 1, where=spoofed, transform=ax.get_xaxis_transform(), color="tab:purple",
                            alpha=0.12, lw=0, label="spoofer holds the receiver (truth)" if ax is ax_err else None)
    ax_link.plot(t, log.gnss_cn0, color="tab:green", lw=1.0, label="C/N0 reported (dB-Hz)")
    if np.isfinite(log.gnss_js).any():
        ax_link.plot(t, log.gnss_js, color="tab:red", lw=1.2, label="jammers' J/S (dB, truth)")
    if np.isfinite(log.gnss_ssr).any():
        ax_link.plot(t, log.gnss_ssr, color="tab:purple", lw=1.2, label="spoofer over authentic (dB, truth)")
    ax_link.plot(t, log.gnss_agc, color="tab:blue", lw=0.8, label="AGC gain reduction (dB)")
    ax_link.set(ylabel="dB / dB-Hz", title=_title(run, "GNSS link, fix and position error"))
    ax_link.legend(loc="best", fontsize=7, ncols=2)
    ax_fix.step(t, log.gnss_fix_state, where="post", color="black", lw=1.2, label="fix state")
    ax_fix.set(yticks=range(4), yticklabels=GNSS_FIX_NAMES, ylim=(-0.3, 3.3))
    ax_acc = ax_fix.twinx()
    ax_acc.semilogy(t, log.gnss_hacc, color="tab:orange", lw=1.0, label="hAcc (m)")
    ax_acc.semilogy(t, log.gnss_vacc, color="gold", lw=0.8, label="vAcc (m)")
    ax_acc.set(ylabel="stated accuracy (m)")
    ax_acc.legend(loc="lower right", fontsize=7)
    err = np.hypot(*(log.est_pos_xy - log.true_pos_w[:, :2]).T)
    rx_err = np.hypot(*(log.meas_gnss_xy - log.true_pos_w[:, :2]).T)
    ax_err.semilogy(t, rx_err, ".", ms=1.5, color="tab:olive", alpha=0.5,
                    label="receiver's position (as delivered, late) − truth")
    ax_err.semilogy(t, err, color="tab:blue", lw=1.2, label="horizontal estimate − truth")
    held = np.flatnonzero(log.est_gnss_use == 3)
    if held.size:
        ax_err.axvline(t[held[0]], color="tab:red", ls="--", lw=1.0, label=f"spoofing detected ({t[held[0]]:.2f} s)")
    ax_err.set(xlabel="time (s)", ylabel="error (m)", ylim=(1e-3, None))
    ax_err.legend(loc="best", fontsize=7)
    return _save(fig, path)


def _rel(path: Path, start: Path) -> str:
    return Path(os.path.relpath(path.resolve(), start.resolve())).as_posix()


# --- the report ----------------------------------------------------------------------------------------


@dataclass
class _Figures:
    """Figures written so far: (section, caption, path)."""

    root: Path
    items: list[tuple[str, str, Path]] = field(default_factory=list)

    def add(self, section: str, caption: str, make: Callable[[Path], Path], name: str) -> None:
        self.items.append((section, caption, make(self.root / FIGURES_DIR / name)))


def _scenario_figures(scenario: str, runs: list[Run], figs: _Figures) -> None:
    """Figs. 5-8 for one scenario, from its representative run (and one run per controller for Fig. 8)."""
    best = sorted(runs, key=_rank)
    rep = best[0]
    log = _load(rep)
    if log is None:
        return
    heights = (log.meas_baro_z, log.meas_range_z, log.meas_gnss_z)
    jammed = [w for w in log.windows if w.target in HEIGHT_TARGETS and w.start_s > 0.0]
    if jammed and any(np.isfinite(h).any() for h in heights):
        figs.add("Fig. 5: height through interference", f"{scenario} ({rep.label()})",
                 lambda p: fig_height(rep, log, p), f"fig5_height_{scenario}.png")
        figs.add("Fig. 6: vertical speed", f"{scenario} ({rep.label()})",
                 lambda p: fig_vspeed(rep, log, p), f"fig6_vspeed_{scenario}.png")
    sp_z = log.sp_pos_w[:, 2]
    moves = np.isfinite(sp_z).any() and np.nanmax(sp_z) - np.nanmin(sp_z) >= REFERENCE_MOVES_M
    if moves and _finite(log.height_ekf, log.height_complementary):
        figs.add("Fig. 7: EKF vs complementary filter", f"{scenario} ({rep.label()})",
                 lambda p: fig_estimators(rep, log, p), f"fig7_estimators_{scenario}.png")
    if "gnss_cn0" in log.series and log.emitters:
        figs.add("GNSS jamming and spoofing", f"{scenario} ({rep.label()})",
                 lambda p: fig_gnss(rep, log, p), f"gnss_{scenario}.png")
    if any(s.channel == "pitch" for s in log.steps):
        panels = []
        for estimator in dict.fromkeys(str(r.result.get("estimator")) for r in best):
            same = [r for r in best if r.result.get("estimator") == estimator and r.params == rep.params]
            loaded = [(r, rlog) for r in same if (rlog := _load(r)) is not None]
            if loaded:
                panels.append((f"estimator {estimator}", loaded))
        figs.add("Fig. 8: pitch step, PID vs ADRC", f"{scenario} (mean ± std over seeds)",
                 lambda p: fig_pitch_step(panels, p), f"fig8_pitch_{scenario}.png")


def build_report(root: Path) -> Path:
    """Write figures/*.png and report.md into `root` from the runs below it; returns report.md's path."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such directory")
    runs, skipped = find_runs(root)
    failures, bad_summaries = failed_rows(root)
    skipped += bad_summaries.values()
    if not runs and not failures:
        left_out = f"; files left out: {'; '.join(skipped)}" if skipped else ""
        raise NoRunsError(f"{root}: no runs found (no readable result.json or batch summary.parquet below it; "
                          f"a batch, compare or demo output folder){left_out}")
    (root / FIGURES_DIR).mkdir(exist_ok=True)
    for old in (root / FIGURES_DIR).glob("*.png"):  # the report's own figures from an earlier build
        old.unlink()
    figs = _Figures(root)
    by_scenario: dict[str, list[Run]] = {}
    for r in runs:
        by_scenario.setdefault(r.scenario, []).append(r)
    for scenario, rs in sorted(by_scenario.items()):
        _scenario_figures(scenario, rs, figs)
    for scenario, rs in sorted(by_scenario.items()):
        metrics = sweep_metrics(rs)
        for param in swept_params(rs) if metrics else []:
            figs.add("Sweeps", f"{scenario}: {param}", partial(fig_sweep, rs, param, metrics),
                     f"sweep_{scenario}_{_slug(param)}.png")
    readable = (root / "summary.parquet") not in bad_summaries
    campaign = (report_campaign.summarize(root)
                if readable and report_campaign.is_campaign(report_campaign.read_rows(root)) else None)
    if campaign:  # a fault campaign (scenarios/campaigns/faults.yaml): survival matrix and detection table
        panels = {est: {"summary": campaign, "estimator": est} for est in ("ekf", "complementary")}
        figs.add("Fault campaign", "survival by fault kind and sensor",
                 partial(report_campaign.fig_survival, panels), "campaign_survival.png")
    text = _markdown(root, runs, by_scenario, failures, figs)
    if skipped:
        text += "\n## Files left out (unreadable)\n\n" + "\n".join(f"- {s}" for s in skipped) + "\n"
    if campaign:
        text += "\n## Fault campaign\n\n" + "\n".join(report_campaign.markdown(campaign)) + "\n"
    write_text(root / REPORT_FILE, text)
    return root / REPORT_FILE


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text)


def _markdown(root: Path, runs: list[Run], by_scenario: dict[str, list[Run]],
              failures: list[dict[str, Any]], figs: _Figures) -> str:
    outcomes = [str(r.result.get("outcome")) for r in runs]
    counts = ", ".join(f"{outcomes.count(o)} {o}" for o in dict.fromkeys(outcomes)) or "no runs"
    lines = [f"# uavctl report: {root.name}", "",
             f"{len(runs)} finished runs ({counts}), {len(failures)} failed runs, from `{root}`.", ""]
    if any(r.result.get("estimator_is_truth") for r in runs):
        lines += ["Runs marked estimator `truth` fly on the true state (controller isolation only).", ""]
    lines += ["## Figures", ""]
    if not figs.items:
        lines += ["No run has the data for a figure (time series with interference, a moving altitude "
                  "reference, a pitch step, or a parameter sweep).", ""]
    section = None
    order = list(dict.fromkeys(sec for sec, _, _ in figs.items))
    for sec, caption, path in sorted(figs.items, key=lambda item: order.index(item[0])):
        if sec != section:
            lines += [f"### {sec}", ""]
            section = sec
        lines += [f"![{caption}]({_rel(path, root)})", "", f"*{caption}*", ""]
    lines += ["## Results (mean ± std over seeds)", ""]
    for scenario, rs in sorted(by_scenario.items()):
        lines += [f"### {scenario}", "", *group_table(rs), ""]
    lines += ["## Worst runs", "",
              "Not-ok outcomes first, then the largest error in the scenario's own metric (the RMS error of "
              "the axis its setpoints step, else of the altitude). Open a recording with "
              "`uavctl view <run directory>` (or `rerun <file>.rrd`).", ""]
    rows = []
    for scenario, rs in sorted(by_scenario.items()):
        metric, worst = worst_runs(rs)
        for r in worst:
            value = number(lookup(r.result, metric)) if metric else None
            rec = f"[flight.rrd]({_rel(r.recording, root)})" if r.recording else "no recording"
            rows.append([scenario, f"[{_rel(r.run_dir, root)}]({_rel(r.run_dir / 'result.json', root)})",
                         str(r.result.get("outcome")), f"{metric.removeprefix('metrics.')} = {value:.3g}"
                         if metric and value is not None else "-", rec])
    lines += [*_md_table(["scenario", "run", "outcome", "by", "recording"], rows), ""]
    if failures:
        lines += ["## Failed runs", "", *_md_table(["run", "status", "error"], [
            [f["run_id"], f["status"], (f["error"] or "").splitlines()[0][:200] if f["error"] else ""]
            for f in failures]), ""]
    return "\n".join(lines)
