"""The MuJoCo plant: mass and inertia, hover, rotor forces, motor lag, drag, free fall, bad models."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from uavctl.plant import MODELS_DIR, ModelError, Plant, equivalent_drag_area


@pytest.fixture
def plant() -> Plant:
    return Plant()


def test_compiled_mass_and_inertia_match_the_model_comment(plant):
    assert plant.mass_kg == pytest.approx(1.5, abs=1e-9)
    assert plant.inertia_b == pytest.approx([0.017511, 0.017511, 0.032723], abs=2e-6)


def test_hover_keyframe_thrust_is_mg_over_4(plant):
    m = plant.model
    key = m.key("hover")
    expected = plant.mass_kg * plant.gravity / 4
    assert key.ctrl == pytest.approx(np.full(4, expected), abs=1e-9)
    assert key.act == pytest.approx(np.full(4, expected), abs=1e-9)


def test_open_loop_hover_holds_position_within_1mm_for_2s(plant):
    p0 = plant.pos_w
    plant.apply(np.full(4, plant.hover_thrust_n))
    plant.step(2 * plant.physics_hz)
    assert np.abs(plant.pos_w - p0).max() < 1e-3
    assert abs(plant.t_s - 2.0) < 1e-9


@pytest.mark.parametrize("rotor", range(4))
def test_single_rotor_generalized_force(plant, rotor):
    """Thrust T on rotor i gives force T up and torque p_i x (0,0,T) plus the reaction ±0.016·T about z."""
    d = plant.data
    d.act[:] = 0.0
    d.act[rotor] = 4.0
    mujoco.mj_forward(plant.model, d)
    f = d.qfrc_actuator
    # free joint: [fx, fy, fz] world, [tx, ty, tz] body frame (level here)
    assert f[:3] == pytest.approx([0, 0, 4.0], abs=1e-9)
    pos = [(0, 0.225), (0.225, 0), (0, -0.225), (-0.225, 0)][rotor]
    yaw_sign = [-1, 1, -1, 1][rotor]
    assert f[3] == pytest.approx(pos[1] * 4.0, abs=1e-9)  # roll: y·T
    assert f[4] == pytest.approx(-pos[0] * 4.0, abs=1e-9)  # pitch: -x·T
    assert f[5] == pytest.approx(yaw_sign * 0.016 * 4.0, abs=1e-9)


def test_motor_lag_reaches_63_percent_at_tau_within_one_step(plant):
    d = plant.data
    d.act[:] = 0.0
    plant.apply(np.full(4, 8.0))
    tau_steps = round(0.03 * plant.physics_hz)
    history = []
    for _ in range(tau_steps + 2):
        plant.step()
        history.append(d.act[0] / 8.0)
    crossing = next(i + 1 for i, v in enumerate(history) if v >= 1 - math.exp(-1) - 1e-12)
    assert abs(crossing - tau_steps) <= 1


def test_thrust_is_clamped_to_ctrlrange(plant):
    plant.apply(np.full(4, 100.0))
    plant.step(500)
    assert plant.rotor_thrusts_n == pytest.approx(np.full(4, 8.0), abs=1e-6)


def test_drag_matches_quadratic_law_within_10_percent(plant):
    """At a steady horizontal speed MuJoCo's drag is -1/2·C·rho·S·|V|·V for the model's equivalent C·S."""
    cs = equivalent_drag_area(plant.model, np.array([1.0, 0, 0]))
    rho = plant.model.opt.density
    for speed in (2.0, 5.0, 10.0):
        plant.reset()
        plant.data.qvel[0] = speed
        mujoco.mj_forward(plant.model, plant.data)
        drag = plant.data.qfrc_passive[0]
        expected = -0.5 * cs * rho * speed * speed
        assert drag == pytest.approx(expected, rel=0.10), (speed, drag, expected)


def test_constant_wind_pushes_the_hovering_vehicle_downwind(plant):
    plant.set_wind(np.array([0.0, 8.0, 0.0]))
    plant.step(500)
    assert plant.pos_w[1] > 0.02
    assert abs(plant.pos_w[0]) < 1e-6


def test_free_fall_accelerometer_reads_zero_and_body_falls_at_g(plant):
    plant.data.act[:] = 0.0
    plant.apply(np.zeros(4))
    mujoco.mj_forward(plant.model, plant.data)
    plant.step(100)  # 0.1 s: drag is still negligible (v ~ 1 m/s)
    assert np.abs(plant.specific_force_b).max() < 0.05
    assert plant.pos_w[2] == pytest.approx(1.0 - 0.5 * 9.81 * plant.t_s**2, abs=2e-3)


def test_push_moves_the_vehicle(plant):
    plant.push(np.array([1.5, 0, 0]), np.zeros(3))
    plant.step(1000)
    assert plant.pos_w[0] == pytest.approx(0.5, rel=0.05)  # a = F/m = 1 m/s^2 for 1 s


def test_payload_makes_it_sink(plant):
    plant.set_payload(0.3)
    plant.step(500)
    assert plant.pos_w[2] < 0.95
    assert plant.mass_kg == pytest.approx(1.5)  # the nominal mass, what controllers are told


def test_rests_on_ground_and_rangefinder_sees_it(plant):
    plant.reset(on_ground=True)
    plant.step(500)
    assert plant.on_ground()
    assert plant.check_crash() is None
    assert plant.range_m == pytest.approx(plant.pos_w[2] + plant.range_offset_m, abs=1e-3)


def test_hard_landing_and_tilt_are_crashes(plant):
    plant.reset(pos_w=np.array([0, 0, 0.5]))
    plant.data.act[:] = 0.0
    plant.apply(np.zeros(4))
    cause = None
    for _ in range(200):
        plant.step(10)
        cause = plant.check_crash()
        if cause:
            break
    assert cause is not None and "hit the ground" in cause
    plant.reset()
    plant.data.qpos[3:7] = [math.cos(0.8), math.sin(0.8), 0, 0]  # 91.7 deg roll
    mujoco.mj_forward(plant.model, plant.data)
    assert "tilt" in plant.check_crash()


def test_bad_model_path_names_the_file(tmp_path):
    with pytest.raises(ModelError, match=r"not found: .*nope\.xml"):
        Plant(tmp_path / "nope.xml")


def test_model_missing_a_sensor_names_it(tmp_path: Path):
    text = (MODELS_DIR / "quad_plus.xml").read_text().replace('<rangefinder name="sonar" site="sonar"/>', "")
    (tmp_path / "quad_plus.xml").write_text(text)
    (tmp_path / "scene.xml").write_text((MODELS_DIR / "scene.xml").read_text())
    with pytest.raises(ModelError, match="sensor 'sonar'"):
        Plant(tmp_path / "scene.xml")


def test_a_held_vehicle_off_its_nominal_mass_reads_rest_and_falls_once_released():
    # The holding hand (Plant.reset) takes up thrust - weight: held, the accelerometer reads exactly the
    # reaction to gravity; released, the 20 % heavier vehicle sinks at (T - m·g)/m with the nominal thrust.
    from uavctl.randomize import PhysicalDraw

    p = Plant(physical=PhysicalDraw(mass_factor=1.2))
    p.reset(np.array([0.0, 0.0, 2.0]))
    for _ in range(50):
        p.step(2)
        p.hold()
        assert p.specific_force_b == pytest.approx([0.0, 0.0, p.gravity], abs=1e-9)
    p.hold(last=True)
    assert not p.data.qfrc_applied.any()
    p.step(1)
    p.step(1)  # the sensors of the first free step
    assert p.specific_force_b[2] - p.gravity == pytest.approx((1.0 / 1.2 - 1.0) * p.gravity, rel=1e-3)


def test_the_nominal_vehicle_needs_no_hand():
    p = Plant()
    p.reset(np.array([0.0, 0.0, 2.0]))
    assert not p.data.qfrc_applied.any()
    p.reset(on_ground=True)
    assert not p.data.qfrc_applied.any()
