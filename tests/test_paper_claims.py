"""The paper's claims, flown on its scenarios with the fairly tuned gains, asserted as they come out.

Where a claim does not hold, the test asserts what does (and README.md says so):
- Fig. 8 (ADRC follows a 5° pitch step without overshoot under interference, where PID overshoots):
  NOT reproduced. At the same 0.2 s rise time, Han's ADRC overshoots ~3% with the true attitude and
  cascade PID does not; through the AHRS under IMU jamming all three controllers overshoot a few percent,
  ADRC not less than PID. PID also rejects the torque kicks best (its rate loop reads the gyro directly).
- Fig. 5 (the EKF keeps a usable height through jamming; the raw data do not): reproduced.
- Fig. 7 (the EKF follows with less lag and less noise than the complementary filter): less error,
  reproduced; less lag, only by a few tens of ms at the complementary filter's default time constant.
"""

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from uavctl.flight import fly
from uavctl.metrics import flight_metrics
from uavctl.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
FIG8_SEEDS = (8, 9, 10)


@cache
def _fig8(controller: str, estimator: str, seed: int) -> tuple[dict, float]:
    """Pitch metrics of the first (5°) step, and the largest |pitch| after the torque kicks (deg)."""
    log = fly(load_scenario(SCENARIOS / "paper_fig8_pitch_step.yaml"), controller, estimator, seed)
    assert log.outcome == "ok", (controller, seed, log.outcome_cause)
    kicked = log.t_s >= 6.0
    return flight_metrics(log)["pitch"], float(np.degrees(np.abs(log.true_euler[kicked, 1])).max())


def _mean(controller: str, estimator: str, key: str) -> float:
    return float(np.mean([_fig8(controller, estimator, s)[0][key] for s in FIG8_SEEDS]))


def test_fig8_fair_tuning_gives_the_same_rise_time():
    """The comparison is fair: with the attitude isolated from estimation, all rise in ~0.2 s."""
    for c in ("adrc", "ladrc", "pid"):
        assert _fig8(c, "truth", 8)[0]["rise_time_s"] == pytest.approx(0.2, abs=0.02), c


def test_fig8_isolated_controllers_adrc_overshoots_where_pid_does_not():
    adrc, _ = _fig8("adrc", "truth", 8)
    pid, _ = _fig8("pid", "truth", 8)
    ladrc, _ = _fig8("ladrc", "truth", 8)
    assert pid["overshoot_pct"] < 1.0
    assert ladrc["overshoot_pct"] < 1.0
    assert adrc["overshoot_pct"] > pid["overshoot_pct"] + 1.0  # the paper's claim, refuted


def test_fig8_under_interference_adrc_does_not_beat_pid():
    adrc, pid = _mean("adrc", "ekf", "overshoot_pct"), _mean("pid", "ekf", "overshoot_pct")
    # The paper: ADRC below PID and below 2%. Measured over three seeds: neither holds.
    assert not (adrc < pid and adrc < 2.0), (adrc, pid)
    assert adrc < 10.0 and pid < 10.0  # both still follow the step well


def test_fig8_pid_rejects_torque_kicks_best():
    for est in ("truth", "ekf"):
        kick = {c: np.mean([_fig8(c, est, s)[1] for s in FIG8_SEEDS]) for c in ("adrc", "ladrc", "pid")}
        assert kick["pid"] < kick["adrc"] < kick["ladrc"], (est, kick)


@cache
def _fig5(estimator: str, seed: int):
    log = fly(load_scenario(SCENARIOS / "paper_fig5_jamming_hold.yaml"), "adrc", estimator, seed)
    jam = (log.t_s >= 12.5) & (log.t_s <= 22.5)
    deviation = float(np.abs(log.true_pos_w[jam, 2] - 6.0).max()) if jam.any() else np.inf
    return log, deviation


@pytest.mark.parametrize("seed", [5, 6])
def test_fig5_ekf_holds_altitude_through_the_jamming(seed):
    log, deviation = _fig5("ekf", seed)
    assert log.outcome == "ok"
    assert deviation < 0.6  # m, through 10 s without RTK and with a flooded barometer


@pytest.mark.parametrize("seed", [5, 6])
def test_fig5_raw_height_data_do_far_worse(seed):
    _, ekf = _fig5("ekf", seed)
    log, raw = _fig5("raw", seed)
    assert log.outcome != "ok" or raw > 10.0 * ekf  # runs away (or crashes) on the raw data
    _, cf = _fig5("complementary", seed)
    assert ekf < cf  # the ungated complementary filter follows the spikes more


@pytest.mark.parametrize("seed", [7, 8])
def test_fig7_ekf_follows_the_profile_with_less_error_and_no_more_lag(seed):
    log = fly(load_scenario(SCENARIOS / "paper_fig7_ekf_vs_complementary.yaml"), "adrc", "ekf", seed)
    est = flight_metrics(log)["estimate"]["estimators"]
    ekf, cf = est["ekf"], est["complementary"]
    assert ekf["rms_error_m"] < 0.6 * cf["rms_error_m"]
    assert ekf["lag_s"] <= cf["lag_s"] + 0.01  # at most one 10 ms estimator step more
    assert est["raw"]["rms_error_m"] > 2.0 * ekf["rms_error_m"]
