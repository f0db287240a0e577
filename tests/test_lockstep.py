"""Lockstep batches (uavctl.lockstep): every flight's log is bit-identical to flying it alone."""

from __future__ import annotations

import statistics
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import yaml

from uavctl import batch, docblock
from uavctl.disturbances import DisturbancesConfig, PushConfig
from uavctl.flight import fly
from uavctl.flightlog import FlightLog
from uavctl.lockstep import FlightSpec, LockstepFlight, LockstepGroup, fly_lockstep
from uavctl.lockstep.plan import plan_groups
from uavctl.scenario import scenario_from_dict

SHORT = {
    "name": "lockstep_short",
    "duration_s": 2.4,
    "seed": 4,
    "vehicle": {"start_pos_m": [0.0, 0.0, 3.0]},
    "setpoints": {"altitude": [{"t_s": 0.0, "z_m": 3.0}], "attitude": [{"t_s": 1.3, "pitch_deg": 5.0}]},
    "interference": [{"kind": "noise", "target": "gyro", "start_s": 1.3, "duration_s": 0.8, "factor": 3.0}],
}
TILT_CRASH = {"pushes": [{"start_s": 1.3, "duration_s": 0.5, "torque_nm": [3.0, 0, 0]}]}
IMPACT = {"pushes": [{"start_s": 1.1, "duration_s": 1.3, "force_n": [0.0, 0.0, -30.0]}]}
GUST = {"wind": {"mean_mps": [2.0, -1.0, 0.0]}, "payload": [{"t_s": 1.2, "extra_mass_kg": 0.2}]}


def _same(a: FlightLog, b: FlightLog) -> None:
    """Every column, the health matrix and the outcome, bit for bit."""
    assert (a.n, a.outcome, a.outcome_cause, a.outcome_time_s) == (b.n, b.outcome, b.outcome_cause, b.outcome_time_s)
    for key in a.series:
        np.testing.assert_array_equal(a.series[key][: a.n], b.series[key][: b.n], err_msg=key)
    np.testing.assert_array_equal(a.health[: a.n], b.health[: b.n])


def _scenarios():
    base = scenario_from_dict(SHORT)
    faults = scenario_from_dict({**SHORT, "name": "lockstep_faults", "interference": [
        {"kind": "bias", "target": "accel", "start_s": 1.2, "duration_s": 1.0, "step": [0.0, 0.0, 0.5]},
        {"kind": "dropout", "target": "baro", "start_s": 1.2, "duration_s": 1.0}]})
    tilt = scenario_from_dict({**SHORT, "name": "lockstep_tilt", "disturbances": TILT_CRASH})
    impact = scenario_from_dict({**SHORT, "name": "lockstep_impact", "disturbances": IMPACT})
    return base, faults, tilt, impact


def _fly_all(specs, **kw) -> dict[int, tuple]:
    out: dict[int, tuple] = {}
    fly_lockstep(specs, lambda i, log, exc: out.__setitem__(i, (log, exc)), **kw)
    return out


def _fly_group(specs, **kw) -> tuple[dict[int, tuple], LockstepGroup]:
    group = LockstepGroup([LockstepFlight(s.scenario, s.controller, s.estimator, s.seed) for s in specs], **kw)
    out: dict[int, tuple] = {}
    group.run(lambda i, log, exc: out.__setitem__(i, (log, exc)))
    return out, group


def test_a_mixed_group_matches_each_flight_flown_alone():
    base, faults, tilt, impact = _scenarios()
    specs = [FlightSpec(base, "pid", None, 4), FlightSpec(base, "adrc", None, 5), FlightSpec(tilt, "adrc", None, 6),
             FlightSpec(faults, "pid", "complementary", 7), FlightSpec(impact, "pid", None, 8),
             FlightSpec(faults, "ladrc", None, 9), FlightSpec(base, "adrc", "truth", 10)]
    done = _fly_all(specs, group_size=3, nthread=2)  # groups of 3, 3 and 1
    assert sorted(done) == list(range(len(specs)))
    for i, s in enumerate(specs):
        log, exc = done[i]
        assert exc is None
        _same(log, fly(s.scenario, s.controller, s.estimator, s.seed))
    outcomes = [done[i][0].outcome for i in range(len(specs))]
    assert outcomes[2] == "crashed" and "tilt" in done[2][0].outcome_cause  # mid-group: the others fly on
    assert outcomes[4] == "crashed" and "hit the ground" in done[4][0].outcome_cause
    assert outcomes.count("ok") == 5


def test_the_kernel_flies_the_imu_rate_ticks_and_python_the_rest():
    """The IMU-rate ticks go through the fast kernel, the hold phase's too (the AHRS aligning or aligned); a
    truth-attitude flight goes through Python (as IMU fault windows and plug-ins do: the tests above), and
    every log is still the solo one."""
    quiet = scenario_from_dict({**SHORT, "name": "lockstep_quiet", "interference": []})
    specs = [FlightSpec(quiet, c, None, 3) for c in ("pid", "adrc", "ladrc")]
    done, group = _fly_group(specs)
    for i, s in enumerate(specs):
        _same(done[i][0], fly(s.scenario, s.controller, s.estimator, s.seed))
    # every 500 Hz tick but the 100 Hz ones, the hold included (the rest: the first sample of each noise
    # block, the alignment's last sample)
    imu_ticks = 2400 // 2 * 4 // 5
    assert group.fast.kernel_visits >= 0.98 * 3 * imu_ticks
    truth, slow_group = _fly_group([FlightSpec(quiet, "pid", "truth", 3)])
    assert slow_group.fast.kernel_visits == 0
    _same(truth[0][0], fly(quiet, "pid", "truth", 3))
    _, no_fast = _fly_group(specs[:1], fast=False)
    assert no_fast.fast is None


def test_per_flight_model_values_are_carried_into_the_batch():
    """Wind and a payload dropped in flight change the flight's own MjModel; the batch reads it live."""
    gust = scenario_from_dict({**SHORT, "name": "lockstep_gust", "disturbances": GUST})
    specs = [FlightSpec(gust, "pid", None, 1), FlightSpec(scenario_from_dict(SHORT), "pid", None, 1)]
    done = _fly_all(specs, group_size=2)
    _same(done[0][0], fly(gust, "pid", None, 1))
    _same(done[1][0], fly(specs[1].scenario, "pid", None, 1))
    assert not np.array_equal(done[0][0].true_pos_w, done[1][0].true_pos_w)


def test_a_failing_flight_stops_alone():
    base = scenario_from_dict(SHORT)
    flights = [LockstepFlight(base, "pid", None, s) for s in (1, 2, 3)]
    wire = flights[1]._visitor

    def broken_visitor():  # flight 1's stages raise from t = 1.5 s on
        visit = wire()
        return lambda k: visit(k) if k < 1500 else (_ for _ in ()).throw(RuntimeError("stage blew up"))

    flights[1]._visitor = broken_visitor
    done: dict[int, tuple] = {}
    LockstepGroup(flights).run(lambda i, log, exc: done.__setitem__(i, (log, exc)))
    assert isinstance(done[1][1], RuntimeError) and done[1][0] is None
    for i in (0, 2):
        _same(done[i][0], fly(base, "pid", None, i + 1))


@pytest.fixture
def plugin_module(plugin_source):
    module = plugin_source(
        "lockplugins",
        "import numpy as np\n"
        "class FailsLater:\n"
        "    def __init__(self, *, dt_s, inertia_kg_m2, mass_kg, params, **kwargs):\n"
        "        pass\n"
        "    def update(self, setpoint_rad, att):\n"
        "        if att.t_s > 1.5:\n"
        "            raise RuntimeError('gain table exhausted')\n"
        "        return np.zeros(3)\n"
        "    def reset(self):\n"
        "        pass\n")
    return f"{module}:FailsLater"


def test_a_failing_plugin_is_the_flights_outcome_as_flown_alone(plugin_module):
    base = scenario_from_dict(SHORT)
    specs = [FlightSpec(base, "pid", None, 1), FlightSpec(base, plugin_module, None, 1)]
    done = _fly_all(specs, group_size=2)
    assert done[1][0].outcome == "error" and "gain table exhausted" in done[1][0].outcome_cause
    for i, s in enumerate(specs):
        _same(done[i][0], fly(s.scenario, s.controller, s.estimator, s.seed))


def _write_sweep(tmp_path: Path, plugin: str) -> Path:
    scn = tmp_path / "short.yaml"
    scn.write_text(yaml.safe_dump({**SHORT, "duration_s": 1.6}))
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"name": "ls", "scenarios": ["short.yaml"], "controllers": ["pid", "adrc", plugin],
                                     "seeds": 8, "recording": False}))
    return sweep


def test_plugins_take_the_per_flight_path_and_groups_keep_workers_busy(plugin_module, tmp_path):
    runs = batch.plan_runs([_write_sweep(tmp_path, plugin_module)])
    groups = plan_groups(runs, size=64, workers=1)
    plugin = [len(g) for g in groups if g[0].controller == plugin_module]
    builtin = [len(g) for g in groups if g[0].controller != plugin_module]
    assert all(r.controller != plugin_module for g in groups if len(g) > 1 for r in g)
    assert plugin == [1] * 8  # a plug-in without a vectorized path flies alone
    assert builtin == [2] * 8  # pid and adrc share groups: 16 built-in runs, 8 tasks per worker
    assert sorted(len(g) for g in plan_groups(runs, size=64, workers=2)) == [1] * 24  # too few runs for groups
    assert sorted(len(g) for g in plan_groups(runs * 20, size=12, workers=1))[-1] == 12


def test_batch_lockstep_and_per_flight_write_identical_result_files(plugin_module, tmp_path):
    runs = batch.plan_runs([_write_sweep(tmp_path, plugin_module)])
    outs = {}
    for name, options in (("lockstep", {}), ("solo", {"lockstep": 1})):  # the default: groups of 2 here
        with ThreadPoolExecutor(1) as ex:
            res = batch.run_batch(runs, tmp_path / name, ex, max_in_flight=2, **options,
                                  progress=batch.LineProgress(open("/dev/null", "w")))  # noqa: SIM115
        assert res.failed == 0 and len(res.rows) == len(runs)
        outs[name] = tmp_path / name
    for run in runs:
        for f in ("result.json", "flight.npz"):
            a = (outs["lockstep"] / run.run_id / f).read_bytes()
            assert a == (outs["solo"] / run.run_id / f).read_bytes(), (run.run_id, f)


def test_compare_in_lockstep_writes_the_files_it_writes_one_by_one(tmp_path, monkeypatch):
    from uavctl import compare
    from uavctl.compare import fly_all

    group = batch.execute_group
    scn, path = scenario_from_dict(SHORT), tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SHORT), encoding="utf-8")
    seeds = list(range(1, 9))  # 16 runs: groups of 2 on one worker (plan.TASKS_PER_WORKER)
    called = []
    monkeypatch.setattr(compare, "execute_group", lambda runs, out: called.append(len(runs)) or group(runs, out))
    results = {size: fly_all(scn, path, ["pid", "adrc"], ["ekf"], seeds, tmp_path / f"g{size}", recording=False,
                             lockstep=size) for size in (4, 1)}
    assert called == [2] * 8
    assert [(r["controller"], r["seed"]) for r in results[4]] == [(r["controller"], r["seed"]) for r in results[1]]
    for r in results[1]:
        run = f"{r['controller']}-ekf-s{r['seed']}"
        for f in ("result.json", "flight.npz"):
            assert (tmp_path / "g4" / run / f).read_bytes() == (tmp_path / "g1" / run / f).read_bytes(), (run, f)


def test_cli_lockstep_options_are_checked(tmp_path, capsys):
    from uavctl.cli import main as cli_main

    scn = tmp_path / "s.yaml"
    scn.write_text(yaml.safe_dump(SHORT))
    assert cli_main(["batch", str(scn), "--out", str(tmp_path / "o"), "--lockstep", "0"]) == 2
    assert "--lockstep 0" in capsys.readouterr().err
    assert cli_main(["batch", str(scn), "--out", str(tmp_path / "o"), "--lockstep-threads", "0"]) == 2


def test_a_sweep_with_randomized_mass_and_motor_lag_matches_the_flights_flown_alone():
    """Each flight's drawn mass and motor lags live in its own MjModel, which the batch steps it on."""
    from uavctl.scenario import load_scenario

    root = Path(__file__).resolve().parent.parent
    scn = load_scenario(root / "scenarios" / "randomized_hover.yaml", {
        "duration_s": 2.5, "randomize": {"mass": {"dist": "normal", "sd_frac": 0.1},
                                         "motor_tau": {"dist": "uniform", "low_s": 0.02, "high_s": 0.06}}})
    seeds = [1, 2, 3, 4, 5]
    specs = [FlightSpec(scn, c, None, s) for s in seeds for c in ("pid", "adrc")]
    flights = [LockstepFlight(s.scenario, s.controller, s.estimator, s.seed) for s in specs]
    masses = {f.plant.true_values.mass_kg for f in flights}
    lags = {f.plant.true_values.motor_tau_s for f in flights}
    assert len(masses) == len(lags) == len(seeds)  # one vehicle per seed
    done: dict[int, tuple] = {}
    LockstepGroup(flights).run(lambda i, log, exc: done.__setitem__(i, (log, exc)))
    for i, s in enumerate(specs):
        assert done[i][1] is None
        _same(done[i][0], fly(s.scenario, s.controller, s.estimator, s.seed))


def test_the_readme_lockstep_block_is_the_recorded_measurement():
    import importlib.util

    root = Path(__file__).resolve().parent.parent
    spec = importlib.util.spec_from_file_location("lockstep_doc", root / "tools" / "lockstep_doc.py")
    lockstep_doc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(lockstep_doc)
    doc, wall = lockstep_doc.records()
    assert sorted((r["n"], r["threads"]) for r in doc["rows"]) == [(n, t) for n in (1, 16, 64, 256) for t in (1, 2)]
    for r in doc["rows"]:  # each round's ratio is its own group's speed over its own raw runs; a row, their median
        rounds = r["rounds"]
        assert all(x["ratio"] == pytest.approx(x["rtf_per_vehicle"] / x["raw_rtf"]) for x in rounds)
        assert r["ratio"] == statistics.median(x["ratio"] for x in rounds)
        assert r["rtf_per_vehicle"] == statistics.median(x["rtf_per_vehicle"] for x in rounds)
    one, two = lockstep_doc._row(doc, 64, 1)["rounds"], lockstep_doc._row(doc, 64, 2)["rounds"]
    assert len(one) == doc["repeats"]  # the 2-thread gain: paired within each round
    gains = [b["rtf_per_vehicle"] / a["rtf_per_vehicle"] for a, b in zip(one, two, strict=True)]
    assert doc["thread_gains_64"] == pytest.approx(gains)
    timings = {k: v for k, v in wall.items() if k.endswith("_all_s")}  # the wall times: medians of their rounds
    assert len(timings) == 4 and all(len(v) == wall["repeats"] for v in timings.values())
    assert all(wall[k.removesuffix("_all_s") + "_s"] == statistics.median(v) for k, v in timings.items())
    assert docblock.read(lockstep_doc.README.read_text(), lockstep_doc.BLOCK) == lockstep_doc.render(doc, wall)


@pytest.mark.filterwarnings("ignore::uavctl.mujoco_env.MujocoWarning")
def test_a_physics_blow_up_in_one_row_is_its_outcome_as_flown_alone():
    """MuJoCo resets a batch row whose physics blows up (a push past the schema's bounds, set without
    validation); the row's warning counters end that flight as diverged, bit for bit as alone, the others fly on."""
    base = scenario_from_dict(SHORT)
    push = PushConfig.model_construct(start_s=1.3, duration_s=0.1, force_n=(0.0, 0.0, 1e12))
    blow_up = base.model_copy(update={"disturbances": DisturbancesConfig.model_construct(pushes=[push])})
    specs = [FlightSpec(base, "pid", None, 1), FlightSpec(blow_up, "pid", None, 1),
             FlightSpec(blow_up, "adrc", None, 2)]
    done = _fly_all(specs, group_size=3, nthread=2)
    for i, s in enumerate(specs):
        assert done[i][1] is None
        _same(done[i][0], fly(s.scenario, s.controller, s.estimator, s.seed))
    assert [done[i][0].outcome for i in range(3)] == ["ok", "diverged", "diverged"]
    assert done[1][0].outcome_time_s == 1.3 and "mjWARN_BADQACC" in done[1][0].outcome_cause
