"""The README's replay numbers: `uavctl replay` on the bundled PX4 bench log, rendered as the README block.

    python tools/replay_numbers.py           print the block
    python tools/replay_numbers.py --write   replay the log and write the block into README.md

The block sits between <!-- replay:start --> and <!-- replay:end --> in README.md's section "The vehicle
and the sensors"; tests/test_replay.py replays the log and fails when the block differs from `render`.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
LOG = ROOT / "tests" / "data" / "px4_bench_fmuv4pro.ulg"
README = ROOT / "README.md"
BLOCK = "replay"
WIDTH = 110  # characters per README line, as the rest of the README
_NAMES = {
    "raw_baro": "raw barometer",
    "ekf": "our EKF, PX4 EKF2's sensor noise",
    "ekf_defaults": "our EKF, the flights' defaults",
    "complementary": "complementary filter",
    "px4_ekf2": "PX4 EKF2",
}


def _more_less(ratio: float) -> str:
    """'9 % more' / '14 % less' / 'as much' for a ratio of spreads."""
    pct = round(100.0 * (ratio - 1.0))
    return "as much" if pct == 0 else f"{abs(pct)} % {'more' if pct > 0 else 'less'}"


def half_stds(result, name: str) -> tuple[float, float]:
    """The height std of series `name` over the first and the second half of the compared stretch."""
    t, h = result.series[f"{name}/height"]
    t_from = result.log_start_s + result.compare_from_s
    mid = (t_from + t[-1]) / 2
    first, second = (t >= t_from) & (t < mid), t >= mid
    return float(np.std(h[first])), float(np.std(h[second]))


def render(result) -> str:
    """The README paragraph and table for a `uavctl.replay.ReplayResult` of the bench log."""
    from uavctl.replay import ESTIMATOR_RATE_HZ, spread_ratios

    s, noise, e = result.stats, result.noise, result.noise.ekf
    if noise.source != "px4 parameters" or not result.px4_settled:
        raise SystemExit(f"{result.log_path}: expected a settled PX4 estimate and PX4's noise parameters in the log")
    p = noise.px4_params
    t_from = result.log_start_s + result.compare_from_s
    t, b3 = result.series["ekf/accel_bias_std"]
    b3_from, b3_end = float(b3[min(int(np.searchsorted(t, t_from)), len(t) - 1)]), float(b3[-1])
    vz = {k: "—" if v.vz_std_mps is None else f"{v.vz_std_mps:.3f} m/s" for k, v in s.items()}
    rows = [f"| {_NAMES[k]} | {v.height_std_m:.3f} m | {vz[k]} |" for k, v in s.items()]
    r, rd = spread_ratios(result, "ekf"), spread_ratios(result, "ekf_defaults")
    assert r is not None and rd is not None
    wider = [name for q, name in (("height", "height"), ("vz", "vertical speed")) if r[q] > 1.0]
    verdict = (
        "so on this log our EKF's spread is at or below PX4 EKF2's."
        if not wider
        else f"so on this log our EKF's {' and '.join(wider)} spread is **not** at or below PX4 EKF2's."
    )
    ours, px4 = half_stds(result, "ekf"), half_stds(result, "px4_ekf2")
    halves = (
        "in the second half ours is the narrower one" if ours[1] <= px4[1] else "ours is wider in the second half too"
    )
    why = (
        " Where that comes from: our filter starts at the log's first sample, while PX4 EKF2 was already running "
        f"(the log starts {result.log_start_s:.1f} s after the board booted). With PX4's accelerometer noise our "
        f"1 s at-rest alignment learns the accelerometer bias only to σ = {b3_from:.3f} m/s² by the start of the "
        f"compared part, and it is still being learned there (σ = {b3_end:.3f} m/s² at the end of the log); a "
        "bias error of that size moves the height until the barometer corrects it. Taken over the compared "
        f"part's two halves, our height spreads {ours[0]:.3f} m then {ours[1]:.3f} m, PX4 EKF2's {px4[0]:.3f} m then "
        f"{px4[1]:.3f} m: {halves}."
        if "height" in wider
        else ""
    )
    lines = [
        f"On that real PX4 bench log ({result.duration_s:.1f} s, disarmed on a bench: the truth is constant, so a "
        "spread is an error), `uavctl replay` compares the spreads (std) of height and vertical speed only where "
        f"PX4 EKF2's own estimate has settled, from {result.compare_from_s:.1f} s. Our EKF is given the sensor "
        "noise PX4 EKF2 ran with, read from the log's parameters (EKF2_BARO_NOISE "
        f"{p['EKF2_BARO_NOISE']:g} m, EKF2_ACC_NOISE {p['EKF2_ACC_NOISE']:g} m/s², EKF2_ACC_B_NOISE "
        f"{p['EKF2_ACC_B_NOISE']:g} m/s³, converted to our filter: barometer σ {noise.baro_sigma_m:g} m, "
        f"accelerometer {e.accel_noise_mps2:.3f} m/s² per {1000 // ESTIMATOR_RATE_HZ} ms step, bias random walk "
        f"{e.accel_bias_rw:.2g} m/s³/√Hz; `px4_noise` in uavctl/replay.py gives the equations); the same EKF "
        "with the simulated flights' defaults runs beside it.",
        "",
        "| series | height std | vz std |",
        "|---|---:|---:|",
        *rows,
        "",
        f"With PX4's sensor noise our height spreads {_more_less(r['height'])} than PX4 EKF2's and our vertical "
        f"speed {_more_less(r['vz'])} (with the flights' defaults: {_more_less(rd['height'])}, "
        f"{_more_less(rd['vz'])}), {verdict}{why} `--out DIR` also draws replay.png (height and vertical speed: "
        "barometer, EKF ± 2σ, PX4 EKF2). Numbers: `python tools/replay_numbers.py --write`.",
    ]
    return "\n".join(line if line.startswith("|") else textwrap.fill(line, WIDTH) for line in lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write the block into README.md")
    args = ap.parse_args()
    from uavctl import docblock
    from uavctl.replay import run_replay

    body = render(run_replay(LOG))
    if args.write:
        docblock.write(README, BLOCK, body)
    print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
