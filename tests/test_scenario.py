"""Scenario files: every shipped file validates; bad files fail with the file, the key path and what is allowed."""

from pathlib import Path

import pytest

from uavctl.cli import main
from uavctl.scenario import (
    ScenarioError,
    altitude_at,
    apply_override,
    attitude_schedule,
    load_scenario,
    scenario_from_dict,
)

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))
FIXTURES = Path(__file__).resolve().parent / "fixtures"


def test_the_paper_scenarios_exist():
    names = {p.name for p in SCENARIOS}
    for wanted in (
        "paper_fig5_jamming_hold.yaml",
        "paper_fig7_ekf_vs_complementary.yaml",
        "paper_fig8_pitch_step.yaml",
        "cruise_rtk_loss.yaml",
        "ground_effect_takeoff.yaml",
    ):
        assert wanted in names


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_every_shipped_scenario_passes_check(path, capsys):
    assert main(["check", str(path)]) == 0
    assert "ok" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("fixture", "expected"),
    [
        ("bad_unknown_key.yaml", r"interference\[1\]\.strat_s: unknown key; allowed keys: .*factor.*start_s"),
        ("bad_range.yaml", r"interference\[2\]\.start_s: Input should be greater than or equal to 0 \(got -2\.0\)"),
        ("bad_rate.yaml", r"rates_hz.*attitude: 300 Hz does not divide the physics rate 1000 Hz"),
        ("bad_kind.yaml", r"interference\[0\]: .*'jam'.*'dropout', 'noise'"),
        ("bad_type.yaml", r"duration_s: Input should be a valid number \(got 'ten'\)"),
        ("bad_type.yaml", r"controller\.attitude: unknown attitude controller 'lqr'; allowed: adrc, ladrc, pid, or "
                          r"module:Class"),
        ("bad_yaml.yaml", r"not valid YAML"),
    ],
)
def test_bad_files_name_the_file_and_key_path(fixture, expected):
    with pytest.raises(ScenarioError, match=expected) as info:
        load_scenario(FIXTURES / fixture)
    assert str(FIXTURES / fixture) in str(info.value)


@pytest.mark.parametrize("fixture", sorted(p.name for p in FIXTURES.glob("bad_*.yaml")))
def test_check_exits_2_without_a_traceback(fixture, capsys):
    assert main(["check", str(FIXTURES / fixture)]) == 2
    err = capsys.readouterr().err
    assert fixture in err
    assert "Traceback" not in err


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ScenarioError, match=r"nope\.yaml: cannot read the scenario file"):
        load_scenario(tmp_path / "nope.yaml")


def test_strict_types_refuse_strings_for_numbers():
    with pytest.raises(ScenarioError, match=r"duration_s: Input should be a valid number \(got '5'\)"):
        scenario_from_dict({"name": "x", "duration_s": "5"})
    scn = scenario_from_dict({"name": "x", "duration_s": 5, "vehicle": {"start_pos_m": [0, 0, 2]}})
    assert scn.vehicle.start_pos_m == (0.0, 0.0, 2.0)


def test_hold_must_cover_the_estimator_alignment():
    with pytest.raises(ScenarioError, match=r"vehicle\.hold_s: 0\.5 s is shorter"):
        scenario_from_dict({"name": "x", "duration_s": 5, "vehicle": {"hold_s": 0.5}})


def test_waypoints_and_attitude_steps_exclude_each_other():
    with pytest.raises(ScenarioError, match="exclude each other"):
        scenario_from_dict(
            {
                "name": "x",
                "duration_s": 5,
                "setpoints": {
                    "attitude": [{"t_s": 1.0, "pitch_deg": 5.0}],
                    "waypoints": [{"x_m": 1.0, "y_m": 0.0, "z_m": 1.0}],
                },
            }
        )


def test_overrides_set_nested_and_indexed_keys():
    data = {"interference": [{"kind": "dropout", "duration_s": 1.0}], "controller": {}}
    apply_override(data, "interference[0].duration_s", 2.5)
    apply_override(data, "controller.adrc.axis.k1", 10.0)
    assert data["interference"][0]["duration_s"] == 2.5
    assert data["controller"]["adrc"]["axis"]["k1"] == 10.0
    with pytest.raises(ScenarioError, match="no index 3"):
        apply_override(data, "interference[3].duration_s", 1.0)


def test_overrides_change_the_hash_and_are_validated():
    path = ROOT / "scenarios" / "paper_fig8_pitch_step.yaml"
    a = load_scenario(path)
    b = load_scenario(path, {"controller.attitude": "pid"})
    assert b.controller.attitude == "pid" and a.source_hash != b.source_hash
    with pytest.raises(ScenarioError, match=r"controller\.attitude"):
        load_scenario(path, {"controller.attitude": "lqr"})


def test_setpoint_schedules():
    scn = load_scenario(ROOT / "scenarios" / "paper_fig7_ekf_vs_complementary.yaml")
    assert altitude_at(scn.setpoints, 0.0) == 1.0
    assert altitude_at(scn.setpoints, 6.0) == pytest.approx(3.0)  # halfway up the 3 s -> 9 s ramp
    assert altitude_at(scn.setpoints, 100.0) == 1.5
    steps = attitude_schedule(load_scenario(ROOT / "scenarios" / "paper_fig8_pitch_step.yaml").setpoints)
    assert steps[0][0] == 2.0 and steps[0][1][1] == pytest.approx(0.0872665, abs=1e-6)


def test_a_partial_gain_block_keeps_the_other_tuned_gains():
    from uavctl.control.gains import load_tuned_gains

    tuned = load_tuned_gains()["ladrc"]
    scn = scenario_from_dict({"name": "x", "duration_s": 2, "controller": {"ladrc": {"axis": {"omega_c": 20.0}}}})
    assert scn.controller.ladrc.axis.omega_c == 20.0
    assert scn.controller.ladrc.axis.omega_o == tuned.axis.omega_o  # not the class default
    assert scn.controller.pid == load_tuned_gains()["pid"]
    with pytest.raises(ScenarioError, match=r"controller\.ladrc\.axis\.omega_c"):
        scenario_from_dict({"name": "x", "duration_s": 2, "controller": {"ladrc": {"axis": {"omega_c": -1.0}}}})
