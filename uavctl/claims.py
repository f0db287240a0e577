"""`uavctl claims`: fly each of the paper's claims on paired seeds and write docs/claims.md, its figures
and the README's verdict table, from the statistics (never typed).

Claims (paper figure -> scenario, what is compared):
- Fig. 5: the EKF keeps a usable height through the jamming; the raw data do not. paper_fig5_jamming_hold,
  flown with each height estimator closing the loop; the largest true-height error in the jamming window.
- Fig. 7: the EKF follows with less error and less lag than the complementary filter.
  paper_fig7_ekf_vs_complementary; both filters run side by side on the same measurements of each flight.
- Fig. 8: ADRC follows the 5° pitch step without overshoot under interference, where PID overshoots.
  paper_fig8_pitch_step with PID, Han's ADRC and Gao's linear ADRC, on the true attitude (the control law
  alone) and through the AHRS under the IMU jamming; overshoot within the transient window, against the
  truth and against the estimate, and the disturbance-kick peak.

A verdict holds only where the 95 % confidence interval of the paired difference excludes zero in the
claimed direction (uavctl.stats). Fig. 8 also needs PID to overshoot: a mean of at least
PID_OVERSHOOT_MIN_PCT with its interval above zero; otherwise the verdict says PID does not overshoot either.
docs/claims.json keeps the numbers; docs/claims.md and the README's block between `<!-- claims:start -->`
and `<!-- claims:end -->` are rendered from it, and a test checks that they agree.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uavctl import docblock
from uavctl.atomic import write_json, write_text
from uavctl.compare import fly_all
from uavctl.flightlog import FlightLog
from uavctl.lockstep.plan import LOCKSTEP_DEFAULT
from uavctl.report_table import lookup, number
from uavctl.scenario import load_scenario
from uavctl.stats import paired, summarize

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
DOCS = ROOT / "docs"
CLAIMS_JSON = DOCS / "claims.json"
CLAIMS_MD = DOCS / "claims.md"
README = ROOT / "README.md"
BLOCK = "claims"  # README.md's <!-- claims:start --> ... <!-- claims:end --> (uavctl.docblock)
SEEDS = 20
FIG8_CONTROLLERS = ("pid", "adrc", "ladrc")
FIG8_ESTIMATORS = ("truth", "ekf")
FIG5_ESTIMATORS = ("ekf", "complementary", "raw")
PID_OVERSHOOT_MIN_PCT = 1.0  # "PID overshoots" (Fig. 8): at least this much, on average over the seeds


def _pitch_after_kicks(run_dir: Path, t_from: float) -> float | None:
    """Largest |true pitch| (deg) from the first torque kick on, from the run's time series."""
    path = run_dir / "flight.npz"
    if not path.is_file():
        return None
    log = FlightLog.load_npz(path)
    rows = log.t_s >= t_from
    return number(float(np.degrees(np.abs(log.true_euler[rows, 1])).max())) if rows.any() else None


def _jam_deviation(run_dir: Path, start: float, end: float, z_sp: float) -> float | None:
    """Largest |true height − setpoint| (m) inside the jamming window."""
    log = FlightLog.load_npz(run_dir / "flight.npz")
    rows = (log.t_s >= start) & (log.t_s <= end) & np.isfinite(log.true_pos_w[:, 2])
    return number(float(np.abs(log.true_pos_w[rows, 2] - z_sp).max())) if rows.any() else None


def _values(results: list[dict], seeds: list[int], controller: str, estimator: str, key: str) -> list:
    """Per seed, the value `key` (a dotted path, or an extra number put into the result), None if missing;
    a flight that did not end "ok" keeps its numbers here (the claim's own metric says how bad it went)."""
    runs = {r["seed"]: r for r in results if r["controller"] == controller and r["estimator"] == estimator}
    return [number(lookup(runs[s], key)) if s in runs else None for s in seeds]


def _compare(name: str, a: list, b: list, unit: str) -> dict[str, Any]:
    """Summaries of a and b and the paired difference a − b."""
    return {"name": name, "unit": unit, "a": summarize(a).as_dict(), "b": summarize(b).as_dict(),
            "diff": paired(a, b).as_dict()}


def _outcomes(results: list[dict]) -> dict[str, int]:
    """Flights per "controller-estimator: outcome", in sorted order (runs finish in any order)."""
    out: dict[str, int] = {}
    for r in results:
        key = f"{r['controller']}-{r['estimator']}: {r['outcome']}"
        out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items()))


def fly_fig5(out: Path, seeds: int, workers: int, lockstep: int = LOCKSTEP_DEFAULT) -> dict[str, Any]:
    path = SCENARIOS / "paper_fig5_jamming_hold.yaml"
    scn = load_scenario(path)
    seed_list = [scn.seed + i for i in range(seeds)]
    c = scn.controller.attitude
    results = fly_all(scn, path, [c], list(FIG5_ESTIMATORS), seed_list, out, workers, recording=False,
                      lockstep=lockstep)
    jam = next(w for w in scn.interference if w.target == "rtk")
    z_sp = scn.setpoints.altitude[-1].z_m
    for r in results:
        r["jam_deviation_m"] = _jam_deviation(out / f"{c}-{r['estimator']}-s{r['seed']}", jam.start_s,
                                              jam.start_s + jam.duration_s, z_sp)
    v = {e: _values(results, seed_list, c, e, "jam_deviation_m") for e in FIG5_ESTIMATORS}
    return {
        "scenario": scn.name, "controller": c, "seeds": seed_list, "outcomes": _outcomes(results),
        "window_s": [jam.start_s, jam.start_s + jam.duration_s],
        "ekf_deviation_m": summarize(v["ekf"]).as_dict() | {"max": max(x for x in v["ekf"] if x is not None)},
        "raw_vs_ekf": _compare("largest height error in the jamming window, raw − EKF", v["raw"], v["ekf"], "m"),
        "cf_vs_ekf": _compare("largest height error in the jamming window, complementary − EKF",
                              v["complementary"], v["ekf"], "m"),
    }


def fly_fig7(out: Path, seeds: int, workers: int, lockstep: int = LOCKSTEP_DEFAULT) -> dict[str, Any]:
    path = SCENARIOS / "paper_fig7_ekf_vs_complementary.yaml"
    scn = load_scenario(path)
    seed_list = [scn.seed + i for i in range(seeds)]
    c = scn.controller.attitude
    results = fly_all(scn, path, [c], ["ekf"], seed_list, out, workers, recording=False, lockstep=lockstep)
    base = "metrics.estimate.estimators"
    v = {f"{f}_{k}": _values(results, seed_list, c, "ekf", f"{base}.{f}.{k}")
         for f in ("ekf", "complementary") for k in ("rms_error_m", "lag_s")}
    return {
        "scenario": scn.name, "controller": c, "seeds": seed_list, "outcomes": _outcomes(results),
        "rms": _compare("height RMS error, complementary − EKF", v["complementary_rms_error_m"], v["ekf_rms_error_m"],
                        "m"),
        "lag": _compare("height lag by cross-correlation, complementary − EKF", v["complementary_lag_s"],
                        v["ekf_lag_s"], "s"),
    }


FIG8_METRICS = {  # key -> (label, path in the result, unit)
    "overshoot": ("overshoot vs the true pitch", "metrics.pitch.overshoot_pct", "%"),
    "overshoot_est": ("overshoot vs the estimate", "metrics.pitch.vs_estimate.overshoot_pct", "%"),
    "rise": ("rise time (true pitch)", "metrics.pitch.rise_time_s", "s"),
    "wander": ("post-settle wander RMS (true pitch)", "metrics.pitch.wander_rms", "deg"),
    "kick": ("largest pitch magnitude after the torque kicks", "kick_peak_deg", "deg"),
    "jitter": ("torque total variation", "metrics.jitter.sum", "N·m/s"),
}


def fly_fig8(out: Path, seeds: int, workers: int, lockstep: int = LOCKSTEP_DEFAULT) -> dict[str, Any]:
    path = SCENARIOS / "paper_fig8_pitch_step.yaml"
    scn = load_scenario(path)
    seed_list = [scn.seed + i for i in range(seeds)]
    results = fly_all(scn, path, list(FIG8_CONTROLLERS), list(FIG8_ESTIMATORS), seed_list, out, workers,
                      recording=False, lockstep=lockstep)
    t_kick = min(p.start_s for p in scn.disturbances.pushes)
    for r in results:
        r["kick_peak_deg"] = _pitch_after_kicks(out / f"{r['controller']}-{r['estimator']}-s{r['seed']}", t_kick)
    groups: dict[str, Any] = {}
    for e in FIG8_ESTIMATORS:
        for key, (label, p, unit) in FIG8_METRICS.items():
            vals = {c: _values(results, seed_list, c, e, p) for c in FIG8_CONTROLLERS}
            entry = {"label": label, "unit": unit, **{c: summarize(vals[c]).as_dict() for c in FIG8_CONTROLLERS}}
            entry["pid_vs_zero"] = paired(vals["pid"], [0.0] * len(seed_list)).as_dict()
            for c in ("adrc", "ladrc"):
                entry[f"{c}_vs_pid"] = paired(vals[c], vals["pid"]).as_dict()
            groups[f"{e}.{key}"] = entry
    return {"scenario": scn.name, "seeds": seed_list, "outcomes": _outcomes(results), "metrics": groups}


# --- rendering -----------------------------------------------------------------------------------------


def _f(x: float | None, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}g}"


def _ci(d: dict, digits: int = 3) -> str:
    if d["ci_low"] is None:
        return f"{_f(d['mean'], digits)} (n = {d['n']})"
    return f"{_f(d['mean'], digits)} [{_f(d['ci_low'], digits)}, {_f(d['ci_high'], digits)}]"


def _ms(s: dict, digits: int = 3) -> str:
    extra = f", {s['missing']} missing" if s["missing"] else ""
    return f"{_f(s['mean'], digits)} ± {_f(s['std'], 2)}{extra}"


def _below(d: dict) -> bool:
    return d["ci_high"] is not None and d["ci_high"] < 0.0


def _above(d: dict) -> bool:
    return d["ci_low"] is not None and d["ci_low"] > 0.0


def verdicts(data: dict[str, Any]) -> list[list[str]]:
    """Rows (claim, verdict, evidence) of the verdict table, from the numbers only."""
    rows = []
    f5 = data["fig5"]
    raw, cf = f5["raw_vs_ekf"], f5["cf_vs_ekf"]
    holds = _above(raw["diff"]) and f5["ekf_deviation_m"]["missing"] == 0
    rows.append([
        "EKF keeps a usable height through jamming; the raw data do not (Fig. 5/6)",
        "**holds**" if holds else "**not shown**",
        f"`{f5['scenario']}`, {len(f5['seeds'])} seeds: largest height error in the jamming window EKF "
        f"{_ms(f5['ekf_deviation_m'])} m (worst {_f(f5['ekf_deviation_m']['max'])} m); raw − EKF "
        f"{_ci(raw['diff'])} m, complementary − EKF {_ci(cf['diff'])} m (mean [95 % CI], paired by seed; "
        f"Wilcoxon p {_f(raw['diff']['p_value'], 2)}, {_f(cf['diff']['p_value'], 2)}). Outcomes: "
        f"{', '.join(f'{k} ×{v}' for k, v in sorted(f5['outcomes'].items()))} (a crashed flight's error counts up to "
        "the crash).",
    ])
    f7 = data["fig7"]
    rms, lag = f7["rms"]["diff"], f7["lag"]["diff"]
    less_error, less_lag = _above(rms), _above(lag)
    verdict = {(True, True): "**holds**", (True, False): "**less error: holds; less lag: not shown**",
               (False, True): "**less lag: holds; less error: not shown**", (False, False): "**not shown**"}
    rows.append([
        "EKF lags less and is less noisy than the complementary filter (Fig. 7)",
        verdict[(less_error, less_lag)],
        f"`{f7['scenario']}`, {len(f7['seeds'])} seeds, both filters on the same measurements: height RMS error "
        f"EKF {_ms(f7['rms']['b'])} m, complementary {_ms(f7['rms']['a'])} m, difference {_ci(rms)} m; lag EKF "
        f"{_ms(f7['lag']['b'])} s, complementary {_ms(f7['lag']['a'])} s, difference {_ci(lag)} s.",
    ])
    m = data["fig8"]["metrics"]
    ov, ov_t, ov_e = m["ekf.overshoot"], m["truth.overshoot"], m["ekf.overshoot_est"]
    d = ov["adrc_vs_pid"]
    pid_overshoots = _above(ov["pid_vs_zero"]) and (ov["pid"]["mean"] or 0.0) >= PID_OVERSHOOT_MIN_PCT
    if _below(d) and pid_overshoots:
        v8 = "**holds**"
    elif not pid_overshoots:
        v8 = "**does not hold: PID does not overshoot either**"
    elif _above(d):
        v8 = "**does not hold: ADRC overshoots more than PID**"
    else:
        v8 = "**not shown: no difference within the CI**"
    k = m["ekf.kick"]
    rows.append([
        "ADRC follows a 5° pitch step without overshoot under interference, where PID overshoots (Fig. 8)",
        v8,
        f"`{data['fig8']['scenario']}`, {len(data['fig8']['seeds'])} seeds, overshoot within 1 s of the step. "
        f"Through the AHRS under IMU jamming (true pitch): PID {_ms(ov['pid'])} %, ADRC {_ms(ov['adrc'])} %, "
        f"LADRC {_ms(ov['ladrc'])} %; ADRC − PID {_ci(d)} % (p {_f(d['p_value'], 2)}), LADRC − PID "
        f"{_ci(ov['ladrc_vs_pid'])} %. Against the estimate: PID {_ms(ov_e['pid'])} %, ADRC {_ms(ov_e['adrc'])} %. "
        f"On the true attitude: PID {_ms(ov_t['pid'])} %, ADRC {_ms(ov_t['adrc'])} %, LADRC {_ms(ov_t['ladrc'])} %. "
        f"Largest pitch after the torque kicks (AHRS): PID {_ms(k['pid'])}°, ADRC {_ms(k['adrc'])}°, LADRC "
        f"{_ms(k['ladrc'])}°; ADRC − PID {_ci(k['adrc_vs_pid'])}°.",
    ])
    return rows


def verdict_table(data: dict[str, Any]) -> str:
    lines = ["| claim | verdict | what was measured |", "|---|---|---|"]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in verdicts(data)]
    return "\n".join(lines)


def _fig8_table(data: dict[str, Any]) -> list[str]:
    m = data["fig8"]["metrics"]
    lines = ["| estimator | metric | PID | ADRC | LADRC | ADRC − PID [95 % CI] (p) | LADRC − PID [95 % CI] (p) |",
             "|---|---|---|---|---|---|---|"]
    # the estimators' and metrics' own order (the json is written with sorted keys)
    for est, name in ((est, name) for est in FIG8_ESTIMATORS for name in FIG8_METRICS if f"{est}.{name}" in m):
        e = m[f"{est}.{name}"]
        label, _, unit = FIG8_METRICS[name]
        lines.append(
            f"| {est} | {label} ({unit}) | {_ms(e['pid'])} | {_ms(e['adrc'])} | {_ms(e['ladrc'])} | "
            f"{_ci(e['adrc_vs_pid'])} ({_f(e['adrc_vs_pid']['p_value'], 2)}) | "
            f"{_ci(e['ladrc_vs_pid'])} ({_f(e['ladrc_vs_pid']['p_value'], 2)}) |"
        )
    return lines


def _operating_points(data: dict[str, Any]) -> list[str]:
    tuned = yaml.safe_load((ROOT / "uavctl" / "control" / "tuned_gains.yaml").read_text(encoding="utf-8"))
    m = data["fig8"]["metrics"]
    lines = ["| controller | tuned (single-axis model) | rise s | overshoot % | ITAE rad·s² | kick peak deg | "
             "flight rise s (truth) | flight overshoot % (truth) |", "|---|---|---|---|---|---|---|---|"]
    for c in FIG8_CONTROLLERS:
        b = tuned[c]
        a = b.get("achieved", {})
        gains = ", ".join(f"{k} {v:.4g}" for k, v in b.get("tuned", {}).items())
        lines.append(f"| {c.upper()} | {gains} | {_f(a.get('rise_time_s'), 4)} | {_f(a.get('overshoot_pct'), 3)} | "
                     f"{_f(a.get('itae_rad_s2'), 4)} | {_f(a.get('kick_peak_deg'), 3)} | "
                     f"{_ms(m['truth.rise'][c], 4)} | {_ms(m['truth.overshoot'][c])} |")
    return lines


def render_md(data: dict[str, Any]) -> str:
    f8 = data["fig8"]
    lines = [
        "# What the paper's claims came to",
        "",
        f"Generated by `uavctl claims` (`make claims`) on {data['date']} in {data['wall_s']:.0f} s; never edited "
        "by hand. Every comparison is paired by seed (the same seed gives every controller or estimator the same "
        "noise, wind and spikes); intervals are 95 % t intervals of the mean paired difference, p-values Wilcoxon "
        "signed-rank (`uavctl/stats.py`). A claim holds only where the interval excludes zero in the claimed "
        f"direction; Fig. 8 also needs PID to overshoot (a mean of at least {PID_OVERSHOOT_MIN_PCT:g} % with its "
        "interval above zero). The numbers are in [claims.json](claims.json).",
        "",
        "## Verdicts",
        "",
        verdict_table(data),
        "",
        "## Fig. 8 in numbers",
        "",
        f"`{f8['scenario']}`, seeds {f8['seeds'][0]}-{f8['seeds'][-1]}; mean ± std over the seeds. The overshoot "
        "is taken within 1 s of the step (`uavctl/metrics.py`, TRANSIENT_S), the wander after it; \"truth\" "
        "flies on the true attitude (the control law alone), \"ekf\" through the AHRS under the IMU jamming.",
        "",
        *_fig8_table(data),
        "",
        f"Outcomes: {', '.join(f'{k} ×{v}' for k, v in sorted(f8['outcomes'].items()))}.",
        "",
        "## Operating points",
        "",
        "Each controller is tuned over its own standard parameters by `uavctl tune` for one objective under one "
        "set of guards (`uavctl/control/tuned_gains.yaml` records them): rise time 0.20 s on the undisturbed "
        "5° step, least sum of the step's ITAE and the ITAE under a 0.1 N·m load torque, overshoot ≤ 0.5 %, "
        "and a torque-noise limit with the sensing noise each controller really reads in the Fig. 8 scenario "
        "(AHRS angle error; PID's rate loop also the gyro's, spikes included). The speed gain is then rescaled "
        "so that the flight's true-attitude rise time is 0.200 s as well. The table gives the single-axis "
        "model's numbers at the operating point and the flight's on the true attitude (mean ± std over the "
        "Fig. 8 seeds).",
        "",
        *_operating_points(data),
        "",
        "![Pareto fronts](figures/tuning_fronts.png)",
        "",
        "*Pareto fronts on the single-axis model (`uavctl tune --front`, [CSV](tuning_fronts.csv)): overshoot "
        "against ITAE, the kick peak and the torque's total variation under the jammed sensing, at rise times "
        "0.15, 0.20 and 0.30 s; the star is the operating point.*",
        "",
        "## Figures",
        "",
        "![Fig. 8](figures/fig8_pitch.png)",
        "",
        "*Fig. 8: mean true pitch (solid) with a ±1 std band over the seeds, and the mean AHRS estimate "
        "(dashed) that the controllers saw.*",
        "",
        "![Fig. 5](figures/fig5_height.png)",
        "",
        "![Fig. 6](figures/fig6_vspeed.png)",
        "",
        "![Fig. 7](figures/fig7_estimators.png)",
        "",
        f"*Figs. 5-7: seed {data['fig5']['seeds'][0]} (Fig. 5/6) and {data['fig7']['seeds'][0]} (Fig. 7), "
        "flown with the EKF.*",
        "",
    ]
    return "\n".join(lines)


def readme_block(data: dict[str, Any]) -> str:
    """The body of the README's claims block."""
    return (f"_Generated by `make claims` ({len(data['fig8']['seeds'])} paired seeds per claim; "
            f"details in [docs/claims.md](docs/claims.md))._\n\n{verdict_table(data)}")


def write_figures(root: Path) -> None:
    """Figs. 5-8 into docs/figures from the claims' runs."""
    from uavctl.report import Run, fig_estimators, fig_height, fig_pitch_step, fig_vspeed

    def run_of(d: Path) -> tuple[Run, FlightLog]:
        return Run(json.loads((d / "result.json").read_text(encoding="utf-8")), d), FlightLog.load_npz(
            d / "flight.npz")

    figs = DOCS / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    fig5 = sorted((root / "fig5").glob("*-ekf-s*"), key=lambda p: int(p.name.rsplit("-s", 1)[1]))[0]
    r, log = run_of(fig5)
    fig_height(r, log, figs / "fig5_height.png")
    fig_vspeed(r, log, figs / "fig6_vspeed.png")
    fig7 = sorted((root / "fig7").glob("*-ekf-s*"), key=lambda p: int(p.name.rsplit("-s", 1)[1]))[0]
    r, log = run_of(fig7)
    fig_estimators(r, log, figs / "fig7_estimators.png")
    panels = []
    for e, title in (("truth", "On the true attitude"), ("ekf", "Through the AHRS under IMU jamming")):
        dirs = [d for c in FIG8_CONTROLLERS for d in sorted((root / "fig8").glob(f"{c}-{e}-s*"))]
        panels.append((title, [run_of(d) for d in dirs]))
    fig_pitch_step(panels, figs / "fig8_pitch.png")


def run_claims(out: Path, seeds: int = SEEDS, workers: int = 2, lockstep: int = LOCKSTEP_DEFAULT) -> dict[str, Any]:
    """Fly the claims into `out` (compatible runs in lockstep groups of at most `lockstep`, compare.fly_all),
    write docs/claims.json, docs/claims.md, the figures and the README block."""
    import datetime as dt

    t0 = time.monotonic()
    data: dict[str, Any] = {}
    for name, fly in (("fig8", fly_fig8), ("fig5", fly_fig5), ("fig7", fly_fig7)):
        print(f"claims: flying {name} ({seeds} seeds)", file=sys.stderr, flush=True)
        data[name] = fly(out / name, seeds, workers, lockstep)
    write_figures(out)
    data["date"] = dt.date.today().isoformat()
    data["wall_s"] = time.monotonic() - t0
    write_json(CLAIMS_JSON, data)
    render(data)
    return data


def render(data: dict[str, Any]) -> None:
    """docs/claims.md and the README block from the numbers (`python -m uavctl.claims` re-renders
    docs/claims.json without flying, e.g. after a wording change)."""
    write_text(CLAIMS_MD, render_md(data))
    docblock.write(README, BLOCK, readme_block(data))


def main_claims(args: argparse.Namespace, lockstep: int = LOCKSTEP_DEFAULT) -> int:
    if args.seeds < 2:
        raise ValueError("claims: --seeds must be at least 2 for a confidence interval")
    data = run_claims(Path(args.out), args.seeds, args.workers, lockstep)
    print(verdict_table(data))
    print(f"wrote {CLAIMS_MD}, {CLAIMS_JSON}, docs/figures and the README's claims block in {data['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    render(json.loads(CLAIMS_JSON.read_text(encoding="utf-8")))
