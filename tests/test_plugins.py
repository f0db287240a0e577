"""Registries and plug-ins: names from one place, module:Class and entry points, clear errors, names that flow."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from uavctl.cli import main
from uavctl.flight import Flight, fly
from uavctl.metrics import flight_metrics
from uavctl.registry import ALTITUDE_ESTIMATORS, ATTITUDE_CONTROLLERS, PluginError, Registry
from uavctl.scenario import ScenarioError, scenario_from_dict

ROOT = Path(__file__).resolve().parent.parent
SHORT = {
    "name": "plugin_short",
    "duration_s": 2.2,
    "seed": 2,
    "vehicle": {"start_pos_m": [0.0, 0.0, 2.0]},
    "setpoints": {"attitude": [{"t_s": 1.4, "pitch_deg": 5.0}], "altitude": [{"t_s": 0.0, "z_m": 2.0}]},
}
PLUGINS = '''
import numpy as np

class Zero:  # a valid controller: no torque at all
    def __init__(self, *, dt_s, inertia_kg_m2, mass_kg, params, **kwargs):
        self.params = params
    def update(self, setpoint_rad, att):
        return np.zeros(3)
    def reset(self):
        pass

class WrongShape(Zero):
    def update(self, setpoint_rad, att):
        return np.zeros(2)

class FailsLater(Zero):
    def update(self, setpoint_rad, att):
        if att.t_s > 1.5:
            raise RuntimeError("gain table exhausted")
        return np.zeros(3)

class NoReset:
    def __init__(self, **kwargs):
        pass
    def update(self, setpoint_rad, att):
        return np.zeros(3)
'''


@pytest.fixture
def plugin_module(plugin_source, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))  # the examples
    return plugin_source("labplugins", PLUGINS)


def _scenario(tmp_path: Path, **changes) -> Path:
    spec = {**SHORT, **changes}
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def test_builtins_are_registered_and_every_list_of_names_comes_from_the_registry():
    assert ATTITUDE_CONTROLLERS.builtins() == ("adrc", "ladrc", "pid")
    assert ALTITUDE_ESTIMATORS.builtins() == ("ekf", "complementary", "raw")
    log = fly(scenario_from_dict(dict(SHORT, duration_s=1.2)))
    assert log.estimators == ALTITUDE_ESTIMATORS.builtins()
    with pytest.raises(ScenarioError, match=r"controller.attitude: .*unknown attitude controller 'lqr'.*adrc, ladrc"):
        scenario_from_dict({**SHORT, "controller": {"attitude": "lqr"}})
    allowed = r"allowed: ekf, complementary, raw, truth, or module:Class"
    with pytest.raises(ScenarioError, match=rf"estimator.kind: .*{allowed}"):
        scenario_from_dict({**SHORT, "estimator": {"kind": "ukf"}})


def test_a_registry_refuses_bad_names_duplicates_and_incomplete_classes():
    reg = Registry("widget", "uavctl.test_widgets", ("update",))

    class Good:
        def update(self): ...

    class Other(Good): ...

    reg.register("good", Good)
    assert reg.get("good") is Good and "good" in reg.names()
    with pytest.raises(PluginError, match="already registered"):
        reg.register("good", Other)
    with pytest.raises(PluginError, match="letters, digits"):
        reg.register("no spaces", Other)
    with pytest.raises(PluginError, match="missing method update"):
        reg.register("bad", object)
    reg.register("lazy", "labwidgets:Widget")  # a module:Class is imported on first use only
    assert "lazy" in reg.names() and not reg.is_builtin("lazy")
    with pytest.raises(PluginError, match=r"widget 'lazy'.*cannot import module 'labwidgets'"):
        reg.get("lazy")
    with pytest.raises(PluginError, match=r"widget 'nothere' is unknown \(allowed: good, lazy, or module:Class\)"):
        reg.get("nothere")


def test_module_class_errors_name_the_plugin(plugin_module):
    cases = {
        "no_such_mod:Ctrl": "cannot import module 'no_such_mod'",
        "labplugins:Missing": "has no 'Missing'",
        "labplugins:NoReset": "missing method reset",
    }
    for name, message in cases.items():
        with pytest.raises(PluginError, match=f"attitude controller '{name}'.*{message}"):
            ATTITUDE_CONTROLLERS.get(name)
    scn = scenario_from_dict(SHORT)
    with pytest.raises(PluginError, match=r"'labplugins:WrongShape': update\(setpoint_rad, att\) returned \(2,\)"):
        Flight(scn, "labplugins:WrongShape", None, None)


def test_a_plugin_controller_flies_under_its_own_name_with_its_params(plugin_module, tmp_path):
    spec = {**SHORT, "controller": {"attitude": "examples.lqr_controller:Lqr", "params": {"q_angle": 8000.0}}}
    flight = Flight(scenario_from_dict(spec), None, None, None)
    assert flight.attitude_ctrl.inner.gain[0] > 0  # the checked wrapper around the user's instance
    log = flight.run()
    assert log.controller == "examples.lqr_controller:Lqr" and log.outcome == "ok"
    pitch = np.degrees(log.true_euler[log.t_s > 2.0, 1])
    assert 3.0 < pitch.mean() < 6.0  # it follows the 5 deg step
    with pytest.raises(PluginError, match="unknown params"):
        Flight(scenario_from_dict({**spec, "controller": {**spec["controller"], "params": {"q": 1}}}), None, None, None)


def test_a_plugin_estimator_flies_side_by_side_and_in_the_metrics(plugin_module):
    name = "examples.alpha_beta:AlphaBeta"
    log = fly(scenario_from_dict(SHORT), "pid", name)
    assert log.estimator == name and log.outcome == "ok"
    assert log.estimators == ("ekf", "complementary", "raw", name)
    np.testing.assert_array_equal(log.height_of(name), log.est_z)  # the flown one closes the loop
    assert set(flight_metrics(log)["estimate"]["estimators"]) == {"ekf", "complementary", "raw", name}


def test_run_exits_2_on_a_bad_plugin_and_records_a_failure_during_the_flight(plugin_module, tmp_path, capsys):
    scenario = _scenario(tmp_path)
    out = tmp_path / "bad"
    assert main(["run", str(scenario), "--controller", "labplugins:WrongShape", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "labplugins:WrongShape" in err and "Traceback" not in err
    with pytest.raises(SystemExit) as exc:  # argparse refuses an unknown short name
        main(["run", str(scenario), "--controller", "nope", "--out", str(out)])
    assert exc.value.code == 2 and "allowed values are adrc, ladrc, pid" in capsys.readouterr().err
    out = tmp_path / "later"
    assert main(["run", str(scenario), "--controller", "labplugins:FailsLater", "--out", str(out),
                 "--no-recording"]) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["outcome"] == "error" and result["controller"] == "labplugins:FailsLater"
    assert "RuntimeError: gain table exhausted" in result["outcome_cause"] and 1.5 < result["outcome_time_s"] < 1.6


def test_compare_and_batch_take_plugins(plugin_module, tmp_path, capsys):
    scenario = _scenario(tmp_path, duration_s=1.5)
    out = tmp_path / "cmp"
    assert main(["compare", str(scenario), "--controllers", "pid,labplugins:Zero", "--seeds", "1",
                 "--out", str(out)]) == 0
    rows = json.loads((out / "compare.json").read_text())["rows"]
    assert list(dict.fromkeys(r["controller"] for r in rows)) == ["pid", "labplugins:Zero"]  # one row a metric
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"scenarios": ["short.yaml"], "controllers": ["labplugins:WrongShape"]}))
    assert main(["batch", str(sweep), "--out", str(tmp_path / "b"), "--quiet"]) == 2
    assert "labplugins:WrongShape" in capsys.readouterr().err


def test_entry_points_give_short_names(tmp_path, monkeypatch):
    (tmp_path / "epmod.py").write_text(PLUGINS)
    dist = tmp_path / "labctl-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: labctl\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[uavctl.attitude_controllers]\nzero = epmod:Zero\nbroken = epmod:Nope\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(ATTITUDE_CONTROLLERS, "_entry_points", None)  # read the entry points again
    monkeypatch.setattr(ATTITUDE_CONTROLLERS, "_loaded", {})
    assert {"zero", "broken"} <= set(ATTITUDE_CONTROLLERS.names())
    assert ATTITUDE_CONTROLLERS.get("zero").__name__ == "Zero"
    with pytest.raises(PluginError, match=r"'broken' \(entry point epmod:Nope"):
        ATTITUDE_CONTROLLERS.get("broken")
    log = fly(scenario_from_dict({**SHORT, "duration_s": 1.2, "controller": {"attitude": "zero"}}))
    assert log.controller == "zero"


def test_import_uavctl_is_cheap_and_gives_the_api():
    code = ("import sys, uavctl; heavy = [m for m in ('numpy', 'mujoco', 'uavctl.flight') if m in sys.modules]; "
            "print(heavy); print(uavctl.fly.__module__, uavctl.FlightLog.__name__, uavctl.load_scenario.__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(ROOT)}).stdout.split("\n")
    assert out[0] == "[]"
    assert out[1] == "uavctl.flight FlightLog load_scenario"


def test_to_pandas_or_a_clear_message():
    log = fly(scenario_from_dict(dict(SHORT, duration_s=1.1)))
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install pandas"):
            log.to_pandas()
        return
    df = log.to_pandas()
    assert len(df) == log.n and "true_pos_w[2]" in df and df.attrs["controller"] == log.controller


def test_the_api_doc_example_runs(tmp_path, monkeypatch):
    for attr in ("_registered", "_loaded"):  # the example registers a controller: keep it to this test
        monkeypatch.setattr(ATTITUDE_CONTROLLERS, attr, dict(getattr(ATTITUDE_CONTROLLERS, attr)))
    text = (ROOT / "docs" / "api.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(ROOT)
    exec(compile(textwrap.dedent(code), "docs/api.md", "exec"), {"__name__": "api_example"})


def test_the_examples_run(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "compare_custom.py"), "--quick"],
                         capture_output=True, text=True, env={"PYTHONPATH": str(ROOT)}, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stderr
    for name in ("lqr", "alpha_beta", "pid", "adrc", "ekf", "complementary"):
        assert name in out.stdout
    from uavctl.batch import check_plugins
    from uavctl.sweep import plan_runs

    sys.path.insert(0, str(ROOT))
    try:
        runs = plan_runs([ROOT / "examples" / "sweep_custom.yaml"])
        assert {r.controller for r in runs} == {"pid", "adrc", "examples.lqr_controller:Lqr"}
        check_plugins(runs)  # the LQR builds and takes its dry call
    finally:
        sys.path.remove(str(ROOT))


def test_module_class_plugins_import_from_the_current_directory_without_it_on_sys_path(tmp_path):
    """The `uavctl` console script does not put the current directory on sys.path (`python -m` does):
    a plug-in next to the user must still import, in `run` and in a batch's worker processes. `python -P`
    starts without the directory on the path, as the console script does."""
    (tmp_path / "labplugins.py").write_text(PLUGINS)
    _scenario(tmp_path)
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump({"scenarios": ["short.yaml"], "seeds": 2,
                                                         "controllers": ["labplugins:Zero"]}))
    code = "import sys; from uavctl.cli import main; sys.exit(main(sys.argv[1:]))"

    def cli(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-P", "-c", code, *args], capture_output=True, text=True,
                              env={"PYTHONPATH": str(ROOT)}, cwd=tmp_path, timeout=600)

    out = cli("run", "short.yaml", "--controller", "labplugins:Zero", "--no-recording", "--out", "r")
    assert out.returncode == 0, out.stderr
    assert json.loads((tmp_path / "r" / "result.json").read_text())["controller"] == "labplugins:Zero"
    out = cli("batch", "sweep.yaml", "--workers", "2", "--no-recording", "--quiet", "--out", "b")
    assert out.returncode == 0, out.stderr
    assert "2/2 runs finished" in out.stdout


def test_check_builds_the_plugins_a_scenario_names(tmp_path, capsys):
    # `uavctl check` refuses what `uavctl run` would refuse before flying: a plug-in that does not import
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**SHORT, "controller": {"attitude": "nosuchmod.x:Y"}}))
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump({**SHORT, "controller": {"attitude": "examples.lqr_controller:Lqr"}}))
    assert main(["check", str(bad)]) == 2
    assert "cannot import module 'nosuchmod.x'" in capsys.readouterr().err
    assert main(["check", str(good)]) == 0
