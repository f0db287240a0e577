"""The numbers of docs/gnss.md: the link-budget check, the J/S at which the fix states change, and (with
--campaign) the spoofer drag-off and roadside-jammer flights over seeds.

    python tools/gnss_numbers.py                      print the link tables
    python tools/gnss_numbers.py --campaign [--seeds N]   and the flight campaign (minutes of CPU)
    python tools/gnss_numbers.py --write [--campaign] rewrite the blocks in docs/gnss.md
tests/test_gnss_numbers.py fails when the link tables drift from the document (the campaign: a slow test).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from uavctl import docblock
from uavctl.gnss import link
from uavctl.gnss.receiver import ReceiverConfig

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "gnss.md"
LINK_BLOCK, CAMPAIGN_BLOCK = "gnss-link", "gnss-campaign"
SPOOF_SCENARIO = ROOT / "scenarios" / "spoofer_dragoff_cruise.yaml"
ROAD_SCENARIO = ROOT / "scenarios" / "roadside_jammer.yaml"
ERROR_BOUND_M = 1.0  # the stated bound: the drag-off must be detected before the estimate is this far off


def js_for_cn0(cn0_dbhz: float, q: float, nominal: float = link.CN0_NOMINAL_DBHZ) -> float:
    """The J/S (dB) that brings the nominal C/N0 down to cn0_dbhz: (C/N0)_eff inverted."""
    return 10.0 * math.log10((10.0 ** (-cn0_dbhz / 10.0) - 10.0 ** (-nominal / 10.0)) * q * link.CHIP_RATE_HZ)


def link_block() -> str:
    """The link-budget check and the J/S thresholds, as markdown."""
    d = 1000.0
    fspl = link.fspl_db(d)
    j = link.received_dbw(-20.0, d, link.antenna_gain_db(0.0), 3.0) + link.in_band_db(1e7)
    js = link.js_db(j)
    cn0 = link.cn0_eff_dbhz(link.CN0_NOMINAL_DBHZ, link.jamming_term(js, link.q_factor(1e7)))
    lines = [
        "Link-budget check (tests/test_gnss.py computes the same by hand): at 1 km,",
        f"FSPL = {fspl:.3f} dB; a 10 mW (−20 dBW) chirp jammer, 10 MHz wide, at the antenna's horizon "
        f"({link.antenna_gain_db(0.0):.0f} dBi), linearly polarised (3 dB), gives J/S = {js:.3f} dB and "
        f"C/N0 = {cn0:.3f} dB-Hz.",
        "",
        "The J/S (dB, in band) at which the fix state changes (default receiver, C/N0 45 dB-Hz in the clear):",
        "",
        "| change | C/N0 (dB-Hz) | J/S, wideband (Q = 2) | J/S, CW (Q = 1) |",
        "|---|---|---|---|",
    ]
    cfg = ReceiverConfig()
    rows = (
        ("RTK fixed → float (lost)", cfg.fixed_hold_dbhz),
        ("float → fixed (regained, after fixed_s)", cfg.fixed_acquire_dbhz),
        ("float → 3D (lost)", cfg.float_hold_dbhz),
        ("3D → float (regained, after float_s)", cfg.float_acquire_dbhz),
        ("3D → none (lost)", cfg.track_hold_dbhz),
        ("none → 3D (reacquired, after reacq_s)", cfg.acquire_dbhz),
    )
    for name, c in rows:
        lines.append(f"| {name} | {c:.0f} | {js_for_cn0(c, 2.0):.1f} | {js_for_cn0(c, 1.0):.1f} |")
    return "\n".join(lines)


def _spoof_run(scn, seed: int, estimator: str) -> dict:
    """One drag-off flight: capture (truth), detection, the estimate's error there and over the flight."""
    from uavctl.flight import Flight

    f = Flight(scn, None, estimator, seed)
    log = f.run()
    t = log.t_s
    err = np.hypot(*(log.est_pos_xy - log.true_pos_w[:, :2]).T)
    spoofed = np.flatnonzero(log.gnss_spoofed > 0.5)
    mon = f.horizontal.monitor
    det = mon.detected_at
    i = None if det is None else int(np.searchsorted(t, det))
    passed = np.flatnonzero(err > ERROR_BOUND_M)
    return {
        "outcome": log.outcome,
        "capture": float(t[spoofed[0]]) if spoofed.size else math.nan,
        "detected": math.nan if det is None else det,
        "reason": mon.reason or "-",
        "err_at_detection": math.nan if i is None else float(err[i]),
        "bound_passed": float(t[passed[0]]) if passed.size else math.nan,
        "max_err": float(err.max()),
    }


def _stats(xs: list[float]) -> str:
    a = np.array(xs, dtype=float)
    a = a[np.isfinite(a)]
    if not a.size:
        return "-"
    return f"{a.mean():.2f} [{a.min():.2f}, {a.max():.2f}]"


def campaign_block(seeds: int) -> str:
    """The drag-off over seeds (EKF and complementary, with and without the C/N0 check) and the roadside jammer."""
    from uavctl.flight import fly
    from uavctl.scenario import load_scenario

    lines = [
        f"Spoofer drag-off (`scenarios/spoofer_dragoff_cruise.yaml`), seeds 0..{seeds - 1}; mean [min, max]. "
        f"Times in s, errors in m (horizontal estimate − truth); the stated bound is {ERROR_BOUND_M:g} m.",
        "",
        "| altitude estimator | monitor | ok | capture | detected (by) | error at detection | bound passed at "
        "| max error |",
        "|---|---|---|---|---|---|---|---|",
    ]
    variants = (
        ("ekf", "C/N0 + velocity", {}),
        ("complementary", "C/N0 + velocity", {}),
        ("ekf", "velocity only", {"estimator.horizontal.cn0_jump_db": None}),
    )
    for estimator, monitor, overrides in variants:
        scn = load_scenario(SPOOF_SCENARIO, overrides)
        runs = [_spoof_run(scn, s, estimator) for s in range(seeds)]
        ok = sum(r["outcome"] == "ok" for r in runs)
        reasons = ", ".join(sorted({r["reason"] for r in runs}))
        never = sum(not math.isfinite(r["bound_passed"]) for r in runs)
        lines.append(
            f"| {estimator} | {monitor} | {ok}/{seeds} | {_stats([r['capture'] for r in runs])} | "
            f"{_stats([r['detected'] for r in runs])} ({reasons}) | {_stats([r['err_at_detection'] for r in runs])} | "
            f"{_stats([r['bound_passed'] for r in runs])} (never: {never}) | {_stats([r['max_err'] for r in runs])} |"
        )
    lines += ["", f"Roadside jammer (`scenarios/roadside_jammer.yaml`), seeds 0..{seeds - 1}:", ""]
    lines += [
        "| altitude estimator | ok | fix states seen | max horizontal error | max height error |",
        "|---|---|---|---|---|",
    ]

    road = load_scenario(ROAD_SCENARIO)
    names = ("none", "3d", "rtk_float", "rtk_fixed")
    for estimator in ("ekf", "complementary"):
        ok, seen, herr, zerr = 0, set(), [], []
        for s in range(seeds):
            log = fly(road, None, estimator, s)
            ok += log.outcome == "ok"
            seen |= {names[int(c)] for c in log.gnss_fix_state[np.isfinite(log.gnss_fix_state)]}
            herr.append(float(np.hypot(*(log.est_pos_xy - log.true_pos_w[:, :2]).T).max()))
            zerr.append(float(np.abs(log.est_z - log.true_pos_w[:, 2]).max()))
        lines.append(
            f"| {estimator} | {ok}/{seeds} | {', '.join(n for n in names if n in seen)} | {_stats(herr)} | "
            f"{_stats(zerr)} |"
        )
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", action="store_true", help="fly the scenarios over seeds too")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--write", action="store_true", help=f"rewrite the blocks in {DOC.relative_to(ROOT)}")
    args = ap.parse_args()
    blocks = {LINK_BLOCK: link_block()}
    if args.campaign:
        blocks[CAMPAIGN_BLOCK] = campaign_block(args.seeds)
    for body in blocks.values():
        print(body, end="\n\n")
    if args.write:
        for name, body in blocks.items():
            docblock.write(DOC, name, body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
