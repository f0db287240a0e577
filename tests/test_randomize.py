"""Physical randomization (uavctl/randomize.py): the schema, the draws, and that they reach MuJoCo and the
sensors while the controllers keep the nominal values."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import uavctl.flight as flight_module
import uavctl.rng
from uavctl.cli import main
from uavctl.config import RatesConfig
from uavctl.flight import Flight
from uavctl.flightlog import FlightLog
from uavctl.plant import ROTORS, Plant, load_model
from uavctl.randomize import (
    N_ROTORS,
    TAU_MAX_S,
    TAU_MIN_S,
    PhysicalDraw,
    RandomizeConfig,
    apply,
    capped_inertia,
    draw,
    model_values,
    truncated_normals,
)
from uavctl.runner import run_to_dir
from uavctl.scenario import ScenarioError, load_scenario, scenario_from_dict
from uavctl.sensors import BaroConfig, ImuConfig, SensorsConfig, SensorSuite

ROOT = Path(__file__).resolve().parent.parent
FULL = {
    "mass": {"dist": "normal", "sd_frac": 0.05},
    "inertia": {"dist": "uniform", "low_frac": -0.1, "high_frac": 0.1},
    "motor_tau": {"dist": "uniform", "low_s": 0.02, "high_s": 0.05},
    "thrust_max": {"dist": "normal", "sd_frac": 0.03},
    "sensor_bias": {"accel_sd_mps2": 0.05, "gyro_sd_rads": 0.002, "baro_sd_m": 0.5},
    "wind": {"mean_sd_mps": 1.0},
}
SHORT = {"name": "rnd", "duration_s": 1.5, "vehicle": {"hold_s": 0.3},
         "estimator": {"ekf": {"align_s": 0.3}, "complementary": {"align_s": 0.3}}}


def config(block: dict) -> RandomizeConfig:
    scn = scenario_from_dict({"name": "x", "duration_s": 2.0, "randomize": block})
    assert scn.randomize is not None
    return scn.randomize


# --- the schema ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("block", "expected"),
    [
        ({"mass": {"dist": "normal", "sd_frac": 0.5}}, r"randomize\.mass\.sd_frac: .*less than or equal to 0\.3"),
        ({"mass": {"dist": "gauss", "sd_frac": 0.1}}, r"randomize\.mass: dist: .*allowed: normal, uniform"),
        ({"mass": {"sd_frac": 0.1}}, r"randomize\.mass: dist: .*allowed: normal, uniform"),
        ({"mass": {"dist": "normal", "sdfrac": 0.1}}, r"randomize\.mass\.sdfrac: unknown key; allowed keys: dist, sd_"),
        ({"mass": {"dist": "normal", "sd_frac": float("nan")}}, r"randomize\.mass\.sd_frac: .*finite"),
        ({"wind": {"mean_sd_mps": float("inf")}}, r"randomize\.wind\.mean_sd_mps: .*finite"),
        ({"inertia": {"dist": "uniform", "low_frac": 0.1, "high_frac": -0.1}}, r"randomize\.inertia: high_frac"),
        ({"inertia": {"dist": "uniform", "low_frac": -1.0, "high_frac": 0.1}}, r"randomize\.inertia\.low_frac: .*0\.9"),
        ({"motor_tau": {"dist": "uniform", "low_s": 0.0, "high_s": 0.05}}, r"randomize\.motor_tau\.low_s: .*0\.001"),
        ({"motor_tau": {"dist": "normal", "mean_s": 0.03, "sd_s": 0.02}}, r"randomize\.motor_tau: sd_s: mean_s ± 3"),
        ({"sensor_bias": {"gyro_sd_rads": "0.1"}}, r"randomize\.sensor_bias\.gyro_sd_rads: .*valid number"),
        ({"masss": {"dist": "normal", "sd_frac": 0.1}}, r"randomize\.masss: unknown key; allowed keys: inertia, mass"),
    ],
)
def test_bad_blocks_name_the_field_and_what_is_allowed(block, expected):
    with pytest.raises(ScenarioError, match=expected) as info:
        scenario_from_dict({"name": "x", "duration_s": 2.0, "randomize": block}, "f.yaml")
    assert str(info.value).startswith("f.yaml: ")


def test_a_bad_block_is_exit_2_from_the_cli(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text('name: x\nduration_s: 1\nrandomize:\n  thrust_max: {dist: uniform, low_frac: 0.2}\n')
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "randomize.thrust_max.high_frac" in err and "Traceback" not in err


def test_the_shipped_scenario_validates():
    assert main(["check", str(ROOT / "scenarios" / "randomized_hover.yaml")]) == 0


# --- the draws -----------------------------------------------------------------------------------


def test_same_seed_same_draw_and_in_another_process():
    cfg = config(FULL)
    here = draw(cfg, 7)
    assert draw(cfg, 7) == here
    code = (
        "from uavctl.scenario import scenario_from_dict; from uavctl.randomize import draw; "
        f"print(repr(draw(scenario_from_dict({{'name': 'x', 'duration_s': 2.0, 'randomize': {FULL!r}}}).randomize, 7)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == repr(here)


def test_different_seeds_give_different_draws():
    cfg = config(FULL)
    a, b = draw(cfg, 1), draw(cfg, 2)
    for name in ("mass_factor", "inertia_factors", "motor_tau_s", "thrust_max_factors", "accel_bias_mps2",
                 "gyro_bias_rads", "baro_bias_m", "wind_offset_mps"):
        assert getattr(a, name) != getattr(b, name), name


def test_one_quantity_does_not_shift_another():
    # each quantity has its own stream: adding the inertia draw leaves the mass draw as it was
    mass_only = draw(config({"mass": FULL["mass"]}), 3)
    both = draw(config({"mass": FULL["mass"], "inertia": FULL["inertia"]}), 3)
    assert mass_only.mass_factor == both.mass_factor != 1.0
    assert mass_only.inertia_factors == (1.0, 1.0, 1.0) != both.inertia_factors


def test_draws_stay_in_their_bounds_and_the_model_physical():
    # the widest allowed spreads, over many seeds
    wide = config({
        "mass": {"dist": "normal", "sd_frac": 0.3},
        "inertia": {"dist": "uniform", "low_frac": -0.9, "high_frac": 1.0},
        "motor_tau": {"dist": "normal", "mean_s": 0.5, "sd_s": 0.16},
        "thrust_max": {"dist": "normal", "sd_frac": 0.3},
        "sensor_bias": {"accel_sd_mps2": 2.0, "gyro_sd_rads": 0.5, "baro_sd_m": 50.0},
        "wind": {"mean_sd_mps": 10.0, "vertical_sd_mps": 5.0},
    })
    model = load_model()
    body = model.body("quad").id
    rotors = [model.actuator(n).id for n in ROTORS]
    nominal = model_values(model, body, rotors)
    draws = [draw(wide, seed) for seed in range(1500)]
    mass = np.array([d.mass_factor for d in draws])
    assert mass.min() >= 0.1 and mass.max() <= 1.9
    inertia = np.array([d.inertia_factors for d in draws])
    assert inertia.min() >= 0.1 and inertia.max() <= 2.0
    tau = np.array([d.motor_tau_s for d in draws])
    assert tau.min() >= 0.5 - 3 * 0.16 and tau.max() <= 0.5 + 3 * 0.16
    assert tau.min() >= TAU_MIN_S and tau.max() <= TAU_MAX_S
    thrust = np.array([d.thrust_max_factors for d in draws])
    assert thrust.shape == (1500, N_ROTORS) and thrust.min() >= 0.1
    assert np.abs([d.accel_bias_mps2 for d in draws]).max() <= 6.0
    assert np.abs([d.wind_offset_mps for d in draws])[:, :2].max() <= 30.0
    for d in draws[:300]:
        m = copy.copy(model)
        apply(m, body, rotors, d)
        true = model_values(m, body, rotors)
        moments = np.asarray(m.body_inertia[body])
        assert true.mass_kg > 0.0 and min(true.motor_tau_s) > 0.0 and min(true.thrust_max_n) > 0.0
        assert moments.min() > 0.0  # positive definite
        assert moments.max() <= moments.sum() - moments.max() + 1e-15  # a real mass distribution
    assert nominal == model_values(model, body, rotors)  # the copies took the writes


def test_the_truncated_normal_is_one():
    # N(0, 1) truncated at ±3: mean 0, sd √(1 − 6φ(3)/(2Φ(3) − 1)) = 0.98659; 1e5 draws, 5 standard errors
    x = truncated_normals(uavctl.rng.stream(0, "test"), 100_000)
    phi3 = math.exp(-4.5) / math.sqrt(2.0 * math.pi)
    sd = math.sqrt(1.0 - 6.0 * phi3 / (1.0 - math.erfc(3.0 / math.sqrt(2.0))))
    assert x.min() >= -3.0 and x.max() <= 3.0
    assert abs(x.mean()) < 5 * sd / math.sqrt(x.size)
    assert abs(x.std() - sd) < 5 * sd / math.sqrt(2 * x.size)


def test_the_inertia_cap():
    assert list(capped_inertia(np.array([1.0, 1.0, 3.0]))) == [1.0, 1.0, 2.0]
    assert list(capped_inertia(np.array([1.0, 2.0, 2.5]))) == [1.0, 2.0, 2.5]


# --- who sees what -------------------------------------------------------------------------------


def test_the_model_values_reach_mujoco_and_the_nominal_ones_stay():
    d = PhysicalDraw(mass_factor=1.2, inertia_factors=(1.1, 0.95, 1.0), motor_tau_s=(0.02, 0.03, 0.04, 0.05),
                     thrust_max_factors=(0.9, 1.0, 1.1, 1.05))
    nominal, plant = Plant(), Plant(physical=d)
    m, body, ids = plant.model, plant.body_id, plant.rotor_ids
    assert m.body_mass[body] == pytest.approx(1.2 * nominal.model.body_mass[body], rel=1e-15)
    assert list(m.actuator_dynprm[ids, 0]) == [0.02, 0.03, 0.04, 0.05]
    assert list(m.actuator_ctrlrange[ids, 1]) == pytest.approx([7.2, 8.0, 8.8, 8.4], rel=1e-15)
    assert plant.true_values.inertia_kg_m2 == pytest.approx(
        tuple(f * i for f, i in zip((1.1, 0.95, 1.0), nominal.inertia_b, strict=True)), rel=1e-12)
    # what the controllers are told: the model file's values
    assert plant.mass_kg == nominal.mass_kg and plant.hover_thrust_n == nominal.hover_thrust_n
    assert list(plant.inertia_b) == list(nominal.inertia_b) and plant.rotor_max_n == nominal.rotor_max_n
    # a payload adds to the drawn mass
    plant.set_payload(0.5)
    assert m.body_mass[body] == pytest.approx(1.2 * nominal.model.body_mass[body] + 0.5, rel=1e-15)


@pytest.mark.parametrize("tau_s", [0.02, 0.08])
def test_a_drawn_motor_lag_sets_the_thrust_rise(tau_s):
    # a step from hover to 6 N: filterexact gives T(t) = 6 − (6 − T0)·exp(−t/τ) with the drawn τ
    plant = Plant(physical=PhysicalDraw(motor_tau_s=(tau_s,) * 4))
    t0 = plant.hover_thrust_n
    plant.apply(np.full(4, 6.0))
    plant.step(30)
    expected = 6.0 - (6.0 - t0) * math.exp(-0.030 / tau_s)
    assert plant.rotor_thrusts_n == pytest.approx([expected] * 4, rel=1e-9)


def test_a_drawn_thrust_limit_caps_the_rotor():
    plant = Plant(physical=PhysicalDraw(thrust_max_factors=(0.9, 1.0, 1.1, 1.0)))
    plant.apply(np.full(4, 20.0))
    plant.step(1000)  # 33 time constants
    assert plant.rotor_thrusts_n == pytest.approx([7.2, 8.0, 8.8, 8.0], rel=1e-9)


def test_the_controllers_are_built_with_the_nominal_values(monkeypatch):
    seen = {}
    build = flight_module.build_attitude_controller

    def spy(kind, **kw):
        seen.update(kw)
        return build(kind, **kw)

    monkeypatch.setattr(flight_module, "build_attitude_controller", spy)
    scn = scenario_from_dict({**SHORT, "randomize": {"mass": {"dist": "uniform", "low_frac": 0.3, "high_frac": 0.3},
                                                     "inertia": {"dist": "uniform", "low_frac": 0.2, "high_frac": 0.2},
                                                     "thrust_max": {"dist": "normal", "sd_frac": 0.1}}})
    f = Flight(scn, None, None, None)
    nominal = Plant()
    assert f.plant.true_values.mass_kg == pytest.approx(1.3 * nominal.mass_kg)
    assert seen["mass_kg"] == nominal.mass_kg and list(seen["inertia_kg_m2"]) == list(nominal.inertia_b)
    assert f.height_ctrl.mass == nominal.mass_kg
    assert f.mixer.max_thrust_n == nominal.rotor_max_n


def _hover(block: dict | None, controller: str = "pid", duration_s: float = 4.0,
           extra: dict | None = None) -> FlightLog:
    data = {**SHORT, "duration_s": duration_s, **(extra or {})}
    if block is not None:
        data["randomize"] = block
    return Flight(scenario_from_dict(data), controller, None, 5).run()


def test_a_heavier_draw_raises_the_steady_collective():
    # the height loop's integrator finds the true weight: collective = m_true·g at rest. Flown on the
    # truth estimator, so that only the plant differs (the controller is told the nominal mass)
    truth = {"estimator": {**SHORT["estimator"], "kind": "truth", "attitude": "truth"}}
    light = _hover(None, extra=truth)
    heavy = _hover({"mass": {"dist": "uniform", "low_frac": 0.2, "high_frac": 0.2}}, extra=truth)
    late = light.t_s > 3.0
    ratio = np.mean(heavy.cmd_collective[late]) / np.mean(light.cmd_collective[late])
    assert ratio == pytest.approx(1.2, rel=0.002)
    assert heavy.physical is not None and heavy.physical["mass_kg"] == pytest.approx(1.8, rel=1e-12)


def test_the_sensor_biases_are_added_to_the_readings():
    # the same seed, no quantization: the readings differ by the drawn biases exactly (at rest, no stepping)
    cfg = SensorsConfig(imu=ImuConfig(accel_lsb=0.0, gyro_lsb=0.0), baro=BaroConfig(lsb_pa=0.0))
    d = PhysicalDraw(accel_bias_mps2=(0.1, -0.2, 0.3), gyro_bias_rads=(0.01, 0.02, -0.03), baro_bias_m=0.7)
    readings = []
    for physical in (None, d):
        plant = Plant()
        suite = SensorSuite(plant, cfg, RatesConfig(), [], 11, physical=physical)
        imu, baro = [], []
        for k in range(200):
            m = suite.poll(k)
            if m.imu is not None:
                imu.append(np.concatenate((m.imu.accel_b, m.imu.gyro_b)))
            if m.baro is not None:
                baro.append(m.baro.height_m)
        readings.append((np.array(imu), np.array(baro)))
    (imu0, baro0), (imu1, baro1) = readings
    assert imu1 - imu0 == pytest.approx(np.tile(d.accel_bias_mps2 + d.gyro_bias_rads, (len(imu0), 1)), abs=1e-12)
    assert baro1 - baro0 == pytest.approx(np.full(len(baro0), 0.7), abs=1e-9)


def test_the_drawn_wind_is_what_mujoco_blows():
    log_flight = Flight(scenario_from_dict({**SHORT, "disturbances": {"wind": {"mean_mps": [1.0, 0.0, 0.0]}},
                                            "randomize": {"wind": {"mean_sd_mps": 2.0}}}), "pid", None, 4)
    log = log_flight.run()
    offset = log_flight.physical.wind_offset_mps
    assert offset[0] != 0.0 and offset[2] == 0.0
    assert list(log_flight.plant.model.opt.wind) == [1.0 + offset[0], offset[1], 0.0]
    assert log.physical["wind_mean_mps"] == [1.0 + offset[0], offset[1], 0.0]


# --- flights without randomization ---------------------------------------------------------------


def _digest(log: FlightLog) -> list[bytes]:
    return [np.ascontiguousarray(v).tobytes() for _, v in sorted(log.series.items())] + [log.health.tobytes()]


def test_no_block_draws_nothing_and_an_empty_block_changes_nothing(monkeypatch):
    names = []
    real = uavctl.rng.stream

    def spy(seed, name):
        names.append(name)
        return real(seed, name)

    for module in ("uavctl.sensors", "uavctl.disturbances", "uavctl.randomize"):
        monkeypatch.setattr(f"{module}.stream", spy)
    plain = _hover(None, "adrc", 1.5)
    assert names and not [n for n in names if n.startswith("randomize.")]
    assert plain.physical is None
    # an empty block draws factors of one and zero biases: the same bits (the writes are exact identities)
    empty = _hover({}, "adrc", 1.5)
    assert any(n.startswith("randomize.") for n in names)
    assert _digest(empty) == _digest(plain) and empty.physical is not None


def test_result_json_and_the_log_carry_the_physical_section(tmp_path):
    scn = scenario_from_dict({**SHORT, "duration_s": 0.5, "randomize": FULL})
    result = run_to_dir(scn, tmp_path, "pid", recording=False)
    on_disk = json.loads((tmp_path / "result.json").read_text())
    assert on_disk["physical"] == result["physical"]
    d = draw(scn.randomize, scn.seed)
    assert on_disk["physical"]["baro_bias_m"] == d.baro_bias_m
    assert on_disk["physical"]["motor_tau_s"] == list(d.motor_tau_s)
    assert on_disk["physical"]["nominal"]["mass_kg"] == Plant().mass_kg
    assert FlightLog.load_npz(tmp_path / "flight.npz").physical == on_disk["physical"]
    plain = run_to_dir(scenario_from_dict({**SHORT, "duration_s": 0.5}), tmp_path / "plain", "pid", recording=False)
    assert "physical" not in plain


def test_paired_seeds_see_the_same_vehicle():
    # PID and ADRC flown with one seed fly the same drawn vehicle (the draw depends on the seed only)
    scn = scenario_from_dict({**SHORT, "randomize": FULL})
    a, b = Flight(scn, "pid", None, 9), Flight(scn, "adrc", None, 9)
    assert a.physical == b.physical and a.physical != Flight(scn, "pid", None, 10).physical


@pytest.mark.parametrize("seed", [2, 3])
def test_a_mass_draw_alone_raises_no_accelerometer_alarm(seed):
    # These seeds' mass draws (1.42 and 1.78 kg) made the EKF isolate its accelerometer about 1 s after the
    # hold, when the held vehicle was let accelerate within each step (the alignment learnt (T - m·g)/m as a
    # bias); held by a hand (Plant.reset) the at-rest alignment sees rest, and nothing is isolated.
    mass_only = {"randomize": {"mass": {"dist": "normal", "sd_frac": 0.10}}}
    scn = load_scenario(ROOT / "scenarios" / "randomized_hover.yaml", mass_only)
    log = Flight(scn, "pid", "ekf", seed).run()
    assert log.outcome == "ok"
    assert abs(log.physical["mass_kg"] / 1.5 - 1.0) > 0.04
    assert [e for e in log.health_events if e.state == "isolated"] == []
