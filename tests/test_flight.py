"""The flight loop: hold phase, outcomes, determinism, and the testbed rule (controllers never see truth)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavctl.disturbances import DisturbancesConfig, PushConfig, WindConfig
from uavctl.flight import Flight, fly
from uavctl.mujoco_env import MujocoWarning
from uavctl.scenario import Scenario, scenario_from_dict

SHORT = {
    "name": "short_step",
    "duration_s": 3.0,
    "seed": 4,
    "vehicle": {"start_pos_m": [0.0, 0.0, 3.0]},
    "setpoints": {"altitude": [{"t_s": 0.0, "z_m": 3.0}], "attitude": [{"t_s": 1.5, "pitch_deg": 5.0}]},
    "interference": [{"kind": "noise", "target": "gyro", "start_s": 1.5, "duration_s": 1.0, "factor": 3.0}],
}


def test_vehicle_is_held_still_while_the_estimators_align():
    log = fly(scenario_from_dict(SHORT))
    held = log.t_s <= 1.0
    assert np.abs(log.true_pos_w[held] - [0.0, 0.0, 3.0]).max() < 1e-9
    assert np.abs(log.true_vel_w[held]).max() == 0.0
    assert np.isnan(log.cmd_torque_b[held]).sum() == 0  # commands logged (held at start values)


@pytest.mark.parametrize("controller", ["adrc", "ladrc", "pid"])
def test_each_controller_flies_the_short_step(controller):
    log = fly(scenario_from_dict(SHORT), controller=controller)
    assert log.outcome == "ok"
    pitch = np.degrees(log.true_euler[:, 1])
    assert 3.0 < pitch[log.t_s > 2.5].mean() < 7.0  # follows the 5 deg step (within the AHRS bias)
    assert np.abs(log.true_pos_w[:, 2] - 3.0).max() < 0.3


def test_same_seed_same_log_and_other_seed_other_noise():
    scn = scenario_from_dict(SHORT)
    a, b = fly(scn), fly(scn)
    for key in a.series:
        np.testing.assert_array_equal(a.series[key], b.series[key], err_msg=key)
    c = fly(scn, seed=5)
    assert not np.array_equal(a.series["meas_baro_z"], c.series["meas_baro_z"], equal_nan=True)


def test_motors_cut_mid_air_is_a_crash_on_impact():
    spec = dict(SHORT, duration_s=4.0, disturbances={"pushes": [{"start_s": 1.2, "duration_s": 3.0,
                                                                 "force_n": [0.0, 0.0, -30.0]}]})
    log = fly(scenario_from_dict(spec))
    assert log.outcome == "crashed"
    assert "hit the ground" in log.outcome_cause


def test_a_crash_is_an_outcome_with_time_and_cause():
    spec = dict(SHORT, disturbances={"pushes": [{"start_s": 1.5, "duration_s": 0.5, "torque_nm": [3.0, 0, 0]}]})
    log = fly(scenario_from_dict(spec))
    assert log.outcome == "crashed"
    assert 1.5 < log.outcome_time_s < 2.5
    assert "tilt" in log.outcome_cause
    assert log.t_s[-1] == pytest.approx(log.outcome_time_s)


def test_setpoint_below_ground_is_a_landing_not_a_crash():
    spec = dict(SHORT, setpoints={"altitude": [{"t_s": 0.0, "z_m": 3.0}, {"t_s": 1.2, "z_m": -5.0}]})
    log = fly(scenario_from_dict(dict(spec, duration_s=5.0)))
    # the height loop limits the descent speed, so the vehicle touches down gently
    assert log.outcome == "ok"
    assert log.true_pos_w[-1, 2] < 0.2


def test_controllers_see_estimates_not_truth():
    """With the IMU jammed hard, the attitude estimate (what the controller sees) departs from the truth."""
    spec = dict(SHORT, interference=[{"kind": "bias", "target": "gyro", "start_s": 1.2, "duration_s": 1.5,
                                      "step": [0.0, 0.05, 0.0]}])
    flight = Flight(scenario_from_dict(spec), None, None, None)
    log = flight.run()
    err = np.degrees(np.abs(log.est_euler[:, 1] - log.true_euler[:, 1]))
    assert err[log.t_s > 2.0].max() > 0.5
    assert log.estimator == "ekf"


def test_truth_estimator_is_labelled():
    log = fly(scenario_from_dict(SHORT), estimator="truth")
    assert log.estimator == "truth"
    np.testing.assert_allclose(log.est_z, log.true_pos_w[:, 2], atol=1e-12)


def _run_cli(tmp: Path, scenario: Path, out: str) -> dict:
    subprocess.run(
        [sys.executable, "-m", "uavctl.cli", "run", str(scenario), "--out", str(tmp / out), "--no-recording"],
        check=True,
        capture_output=True,
    )
    return json.loads((tmp / out / "result.json").read_text())


def test_results_are_identical_across_processes(tmp_path):
    import yaml

    scenario = tmp_path / "short.yaml"
    scenario.write_text(yaml.safe_dump(SHORT))
    a = _run_cli(tmp_path, scenario, "a")
    b = _run_cli(tmp_path, scenario, "b")
    assert a["metrics"] == b["metrics"]
    assert a["outcome"] == b["outcome"] == "ok"
    za, zb = np.load(tmp_path / "a" / "flight.npz"), np.load(tmp_path / "b" / "flight.npz")
    for key in za.files:
        np.testing.assert_array_equal(za[key], zb[key], err_msg=key)


def test_the_x_airframe_flies_with_the_same_stack():
    """The mixer builds its allocation from the model: an X frame needs no other change."""
    spec = dict(SHORT, vehicle={"model": "scene_x.xml", "start_pos_m": [0.0, 0.0, 3.0]})
    log = fly(scenario_from_dict(spec))
    assert log.outcome == "ok"
    assert 3.0 < np.degrees(log.true_euler[log.t_s > 2.5, 1]).mean() < 7.0
    assert np.abs(log.true_pos_w[:, 2] - 3.0).max() < 0.3


def unchecked(spec: dict, **disturbances) -> Scenario:
    """`spec` with disturbances past the schema's physical bounds (set without validation, as the schema now
    refuses them): physics that MuJoCo cannot integrate."""
    scn = scenario_from_dict(spec)
    return scn.model_copy(update={"disturbances": DisturbancesConfig.model_construct(**disturbances)})


BLOW_UP = {"pushes": [PushConfig.model_construct(start_s=1.5, duration_s=0.1, force_n=(0.0, 0.0, 1e12))]}


def test_a_physics_blow_up_is_a_diverged_outcome_with_mujocos_warning():
    """MuJoCo answers a huge acceleration with a warning and a reset of the simulation (the vehicle jumps to
    the model's default pose); the flight ends there as diverged, with the warning and the time of the step
    that blew up, and nothing after it is logged. MuJoCo's own warning is still a Python warning (once per process)."""
    with pytest.warns(MujocoWarning, match="QACC at DOF 2"):
        log = fly(unchecked(SHORT, **BLOW_UP))
    assert log.outcome == "diverged"
    assert log.outcome_cause.startswith("MuJoCo mjWARN_BADQACC: Nan, Inf or huge value in QACC at DOF 2")
    assert "reset" in log.outcome_cause
    assert log.outcome_time_s == 1.5  # the push's first tick: the last state the flight saw
    assert log.t_s[-1] <= 1.5  # the last row is the state the push acted on
    assert np.abs(log.true_pos_w[:, 2] - 3.0).max() < 0.1  # no row of the reset state (z = 1 m)


@pytest.mark.filterwarnings("ignore::uavctl.mujoco_env.MujocoWarning")
def test_a_wind_the_physics_cannot_take_diverges_when_the_hold_lets_go():
    """Before the fix the true state stayed frozen at the reset pose while the EKF ran off: outcome ok."""
    log = fly(unchecked(SHORT, wind=WindConfig.model_construct(mean_mps=(1e6, 0.0, 0.0))))
    assert (log.outcome, log.outcome_time_s) == ("diverged", 1.0)  # the wind acts from the end of the hold
    assert "mjWARN_BADQACC" in log.outcome_cause and "DOF 0" in log.outcome_cause


@pytest.mark.filterwarnings("ignore::uavctl.mujoco_env.MujocoWarning")
def test_a_blow_up_ends_the_flight_whatever_the_advance_steps():
    whole = fly(unchecked(SHORT, **BLOW_UP))
    flight = Flight(unchecked(SHORT, **BLOW_UP), None, None, None)
    flight.begin()
    while flight.advance(7):
        pass
    log = flight.finish()
    assert (log.n, log.outcome, log.outcome_cause, log.outcome_time_s) == (
        whole.n, whole.outcome, whole.outcome_cause, whole.outcome_time_s)
