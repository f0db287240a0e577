"""Vectorized attitude-controller plug-ins (docs/plugins.md): one call for every vehicle of a lockstep group,
each flight bit-identical to flying it alone; failures, checks and the batch's grouping."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from uavctl.cli import main
from uavctl.flight import Flight, fly
from uavctl.flightlog import FlightLog
from uavctl.lockstep import LockstepFlight, LockstepGroup
from uavctl.lockstep.plan import lockstep_key, plan_groups
from uavctl.plugins import VectorRow
from uavctl.registry import PluginError
from uavctl.scenario import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parent.parent
MANY = "examples.lqr_controller:LqrMany"
SHORT = {
    "name": "vector_short",
    "duration_s": 2.0,
    "seed": 3,
    "vehicle": {"start_pos_m": [0.0, 0.0, 3.0]},
    "setpoints": {"altitude": [{"t_s": 0.0, "z_m": 3.0}], "attitude": [{"t_s": 1.3, "pitch_deg": 3.0}]},
}
STEEP = {**SHORT, "name": "vector_steep", "setpoints": {**SHORT["setpoints"], "attitude": [
    {"t_s": 1.3, "pitch_deg": 6.0}]}}
# 30 ms without IMU samples: that vehicle's attitude stage holds (the IMU-gap rule) and is left out of the calls
GAP = {**SHORT, "name": "vector_gap", "interference": [
    {"kind": "dropout", "target": "imu", "start_s": 1.5, "duration_s": 0.03}]}
PLUGINS = '''
import numpy as np
from examples.lqr_controller import LqrMany

class Counted(LqrMany):
    calls = []  # the number of vehicles of every update_many call, over all instances

    def update_many(self, rows, setpoint_rad, att):
        Counted.calls.append(len(rows))
        return super().update_many(rows, setpoint_rad, att)

class Observed(LqrMany):  # stateful, with the applied-torque feedback: a low-pass of what the rotors gave
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.told = np.zeros((len(self.inertia), 3))

    def update_many(self, rows, setpoint_rad, att):
        return super().update_many(rows, setpoint_rad, att) + 0.1 * self.told[rows]

    def applied_many(self, rows, torque_b):
        self.told[rows] = 0.9 * self.told[rows] + 0.1 * torque_b

class NanWhenSteep(LqrMany):  # no torque beyond 4 deg of pitch setpoint: NaN in that vehicle's row
    def update_many(self, rows, setpoint_rad, att):
        out = super().update_many(rows, setpoint_rad, att)
        out[np.abs(setpoint_rad[:, 1]) > 0.07] = np.nan
        return out

class RaisesWhenSteep(LqrMany):  # the same, as an exception: it cannot say which vehicle
    def update_many(self, rows, setpoint_rad, att):
        if (np.abs(setpoint_rad[:, 1]) > 0.07).any():
            raise RuntimeError("pitch setpoint beyond the gain table")
        return super().update_many(rows, setpoint_rad, att)

class IgnoresN(LqrMany):
    def update_many(self, rows, setpoint_rad, att):
        return np.zeros(3)

class NoMany:
    vectorized = True
    def __init__(self, **kwargs):
        pass
    def update(self, setpoint_rad, att):
        return np.zeros(3)
    def reset(self):
        pass
'''


@pytest.fixture
def vec(plugin_source, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))  # the examples
    return plugin_source("vecplugins", PLUGINS)


def _same(a: FlightLog, b: FlightLog) -> None:
    """Every column, the health matrix and the outcome, bit for bit (as tests/test_lockstep.py)."""
    assert (a.n, a.outcome, a.outcome_cause, a.outcome_time_s) == (b.n, b.outcome, b.outcome_cause, b.outcome_time_s)
    for key in a.series:
        np.testing.assert_array_equal(a.series[key][: a.n], b.series[key][: b.n], err_msg=key)
    np.testing.assert_array_equal(a.health[: a.n], b.health[: b.n])


def _group(specs) -> tuple[dict[int, tuple], list[LockstepFlight]]:
    flights = [LockstepFlight(scn, c, None, seed) for scn, c, seed in specs]
    out: dict[int, tuple] = {}
    LockstepGroup(flights).run(lambda i, log, exc: out.__setitem__(i, (log, exc)))
    assert sorted(out) == list(range(len(specs)))
    return out, flights


def test_a_group_of_a_vectorized_plugin_makes_one_call_and_matches_the_flights_flown_alone(vec):
    scn = load_scenario(ROOT / "scenarios" / "randomized_hover.yaml", {
        "duration_s": 2.0, "randomize": {"mass": {"dist": "normal", "sd_frac": 0.1}}})
    counted = f"{vec}:Counted"
    specs = [(scn, counted, 1), (scn, "pid", 4), (scn, counted, 2), (scn, counted, 3)]
    flights = [LockstepFlight(s, c, None, seed) for s, c, seed in specs]
    calls = sys.modules[vec].Counted.calls
    calls.clear()  # (the dry calls of the checks)
    out: dict[int, tuple] = {}
    LockstepGroup(flights).run(lambda i, log, exc: out.__setitem__(i, (log, exc)))
    group_calls = list(calls)
    assert len({f.plant.true_values.mass_kg for f in flights}) == 4  # a vehicle per seed
    shared = flights[0].attitude_ctrl.ctrl
    assert all(flights[i].attitude_ctrl.ctrl is shared for i in (2, 3)) and len(shared.mass_kg) == 3
    s = flights[0].schedule
    assert group_calls == [3] * ((s.n_ticks - s.hold_ticks) // s.attitude + 1)  # one call per attitude tick in flight
    for i, (scn_i, c, seed) in enumerate(specs):
        solo = Flight(scn_i, c, None, seed)
        calls.clear()
        log = solo.run()
        assert calls == ([1] * len(group_calls) if c == counted else [])  # alone: the same calls, one vehicle each
        assert out[i][1] is None and out[i][0].outcome == "ok"
        _same(out[i][0], log)


def test_an_observer_and_an_imu_gap_in_a_group_match_the_flights_flown_alone(vec):
    base, gap = scenario_from_dict(SHORT), scenario_from_dict(GAP)
    observed = f"{vec}:Observed"
    specs = [(base, observed, 1), (gap, observed, 1), (base, observed, 2)]
    out, flights = _group(specs)
    assert flights[0].attitude_ctrl.ctrl is flights[1].attitude_ctrl.ctrl
    assert np.abs(flights[0].attitude_ctrl.inner.told).max() > 0  # it was told the applied torques
    for i, (s, c, seed) in enumerate(specs):
        assert out[i][1] is None and out[i][0].outcome == "ok"
        _same(out[i][0], fly(s, c, None, seed))
    held = np.all(out[1][0].cmd_torque_b == 0.0, axis=1) & (out[1][0].t_s > 1.3)
    assert held.any() and not np.all(out[0][0].cmd_torque_b[out[0][0].t_s > 1.3] == 0.0, axis=1).any()


def test_a_non_finite_row_ends_that_flight_alone_and_a_raising_call_every_flight_in_it(vec):
    base, steep = scenario_from_dict(SHORT), scenario_from_dict(STEEP)
    nan = f"{vec}:NanWhenSteep"
    specs = [(base, nan, 1), (steep, nan, 2), (base, nan, 3)]
    out, _ = _group(specs)
    assert [out[i][0].outcome for i in range(3)] == ["ok", "error", "ok"]
    cause = out[1][0].outcome_cause
    assert nan in cause and "non-finite torque" in cause and out[1][0].outcome_time_s == pytest.approx(1.3)
    for i, (s, c, seed) in enumerate(specs):
        _same(out[i][0], fly(s, c, None, seed))
    # an exception cannot be laid on one vehicle: every flight of that call ends with it (alone, only the steep one)
    raises = f"{vec}:RaisesWhenSteep"
    out, _ = _group([(base, raises, 1), (steep, raises, 2), (base, raises, 3)])
    for i in range(3):
        log = out[i][0]
        assert log.outcome == "error" and log.outcome_time_s == pytest.approx(1.3)
        assert raises in log.outcome_cause and "RuntimeError: pitch setpoint beyond the gain table" in log.outcome_cause
    assert fly(base, raises, None, 1).outcome == "ok" and fly(steep, raises, None, 2).outcome == "error"


def test_wrong_shapes_and_missing_methods_are_plugin_errors_before_the_flight(vec):
    scn = scenario_from_dict(SHORT)
    with pytest.raises(PluginError, match=r"IgnoresN.*returned \(3,\) for 2 vehicles, expected \(2, 3\)"):
        Flight(scn, f"{vec}:IgnoresN", None, 1)
    with pytest.raises(PluginError, match=r"NoMany.*missing method update_many"):
        Flight(scn, f"{vec}:NoMany", None, 1)
    flight = Flight(scn, MANY, None, 1)
    assert isinstance(flight.attitude_ctrl, VectorRow) and flight.attitude_ctrl.inner.inertia.shape == (1, 3)


def test_only_vectorized_plugins_with_builtin_estimators_get_a_lockstep_key(vec):
    scn = scenario_from_dict(SHORT)
    other = scenario_from_dict({**SHORT, "controller": {"attitude": MANY, "params": {"q_angle": 8000.0}}})
    assert lockstep_key(scn, MANY, "ekf") is not None
    assert lockstep_key(scn, MANY, "ekf") != lockstep_key(other, MANY, "ekf")  # other params: another group
    assert lockstep_key(scn, MANY, "ekf") != lockstep_key(scn, "pid", "ekf")
    assert lockstep_key(scn, "examples.lqr_controller:Lqr", "ekf") is None  # not vectorized: per flight
    assert lockstep_key(scn, MANY, "examples.alpha_beta:AlphaBeta") is None  # a plug-in estimator: per flight
    assert lockstep_key(scn, f"{vec}:NotThere", "ekf") is None  # the per-flight path reports it


def test_batch_lockstep_and_no_lockstep_write_the_same_files_for_a_vectorized_sweep(vec, tmp_path, monkeypatch):
    (tmp_path / "short.yaml").write_text(yaml.safe_dump({**SHORT, "duration_s": 1.6}))
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"name": "vec", "scenarios": ["short.yaml"], "controllers": ["pid", MANY],
                                     "seeds": 16, "recording": False}))
    from uavctl.sweep import plan_runs

    groups = plan_groups(plan_runs([sweep]), size=4, workers=1)
    # 8 tasks per worker: 16 runs of each controller in groups of 2 (tests/test_lockstep.py)
    assert [len(g) for g in groups if g[0].controller == MANY] == [2] * 8
    monkeypatch.chdir(ROOT)  # the plug-in's module is imported from here, as a user runs it
    for name, flags in (("lockstep", ["--lockstep", "4"]), ("solo", ["--no-lockstep"])):
        assert main(["batch", str(sweep), "--out", str(tmp_path / name), "--workers", "1", "--quiet", *flags]) == 0
    runs = sorted(p.parent.relative_to(tmp_path / "solo") for p in (tmp_path / "solo").rglob("result.json"))
    controllers = [json.loads((tmp_path / "solo" / r / "result.json").read_text())["controller"] for r in runs]
    assert len(runs) == 32 and controllers.count(MANY) == 16
    for run in runs:
        for f in ("result.json", "flight.npz"):
            a = (tmp_path / "lockstep" / run / f).read_bytes()
            assert a == (tmp_path / "solo" / run / f).read_bytes(), (run, f)


def test_the_example_gives_each_vehicle_the_bits_it_gets_alone_with_its_own_inertia(vec):
    from examples.lqr_controller import LqrMany
    from uavctl.control.attitude import AttitudeEstimates
    from uavctl.messages import AttitudeEstimate
    from uavctl.plugins import VectorizedController

    rng = np.random.default_rng(5)
    inertia = np.array([[0.02, 0.02, 0.04], [0.025, 0.018, 0.05], [0.03, 0.03, 0.06]])
    ctrl = VectorizedController(MANY, LqrMany, 0.002, inertia, np.array([1.5, 1.6, 1.4]), {})
    atts = [AttitudeEstimate(0.1, np.array([1.0, 0, 0, 0]), rng.normal(0, 0.3, 3), rng.normal(0, 1.0, 3), 0.0, "ahrs")
            for _ in range(3)]
    setpoints = rng.normal(0, 0.2, (3, 3))
    together, _ = ctrl.update(np.arange(3), setpoints, AttitudeEstimates.stack(atts))
    assert len({tuple(row) for row in together}) == 3
    for j in range(3):
        alone, finite = ctrl.update(np.array([j]), setpoints[j : j + 1], AttitudeEstimates.stack([atts[j]]))
        assert finite[0] and alone[0].tobytes() == together[j].tobytes()
