"""Attitude controllers in closed loop on a rigid body with motor lag, the factory, the gain models."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from uavctl.control.attitude import PidAttitude, make_attitude_controller
from uavctl.control.gains import (
    AdrcAxisGains,
    AdrcGains,
    HeightGains,
    LinearAdrcGains,
    PidAttitudeGains,
    PositionGains,
    load_tuned_gains,
)
from uavctl.messages import AttitudeEstimate
from uavctl.rotations import euler_to_quat, quat_to_euler

INERTIA = np.array([0.025, 0.025, 0.045])
DT_CTRL = 0.002
KINDS = ("adrc", "ladrc", "pid")


def estimate(t: float, quat: np.ndarray, omega: np.ndarray) -> AttitudeEstimate:
    return AttitudeEstimate(t, quat, np.array(quat_to_euler(*quat.tolist())), omega, 0.0, "truth")


def fly(ctrl, setpoint: np.ndarray, duration_s: float, euler0=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Rigid body I·ω̇ = τ − ω×Iω with quaternion kinematics at 1 kHz; the torques pass a 0.03 s
    first-order lag (the rotors); the controller runs at 500 Hz on the true attitude with a 1 ms
    zero-order hold. Returns the Euler angles (N, 3) at 1 kHz."""
    dt = 0.001
    lag = 1.0 - math.exp(-dt / 0.03)
    q = np.array(euler_to_quat(*euler0))
    w = np.zeros(3)
    tau = np.zeros(3)
    tau_cmd = np.zeros(3)
    out = []
    for k in range(round(duration_s / dt)):
        if k % 2 == 0:
            tau_cmd = ctrl.update(setpoint, estimate(k * dt, q, w))
        tau += lag * (tau_cmd - tau)
        w = w + dt * (tau - np.cross(w, INERTIA * w)) / INERTIA
        qw, qx, qy, qz = q
        p, r_, s = w
        dq = 0.5 * np.array(
            [
                -qx * p - qy * r_ - qz * s,
                qw * p + qy * s - qz * r_,
                qw * r_ - qx * s + qz * p,
                qw * s + qx * r_ - qy * p,
            ]
        )
        q = q + dt * dq
        q /= np.linalg.norm(q)
        out.append(quat_to_euler(*q.tolist()))
    return np.array(out)


@pytest.fixture(scope="module")
def tuned():
    return load_tuned_gains()


def test_tuned_gains_load_as_their_models(tuned):
    assert isinstance(tuned["adrc"], AdrcGains)
    assert isinstance(tuned["ladrc"], LinearAdrcGains)
    assert isinstance(tuned["pid"], PidAttitudeGains)
    assert isinstance(tuned["height"], HeightGains)
    assert isinstance(tuned["position"], PositionGains)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("kind", KINDS)
def test_each_controller_follows_a_5_degree_step_on_each_axis(tuned, kind, axis):
    step = math.radians(5.0)
    sp = np.zeros(3)
    sp[axis] = step
    ctrl = make_attitude_controller(kind, tuned[kind], DT_CTRL, INERTIA)
    duration = 3.0 if axis == 2 else 1.5  # yaw has an eighth of the torque authority
    euler = fly(ctrl, sp, duration)
    y = euler[:, axis] / step
    assert np.all(np.isfinite(euler))
    assert abs(y[-200:].mean() - 1.0) < 0.01  # within 1% of the step over the last 0.2 s
    assert y.max() < 1.25
    others = np.delete(euler, axis, axis=1)
    assert np.abs(others).max() < math.radians(0.5)


@pytest.mark.parametrize("kind", KINDS)
def test_a_combined_step_on_all_axes_with_coupling(tuned, kind):
    """Roll, pitch and yaw at once, so that the ZYX kinematics and the gyroscopic term couple them."""
    sp = np.radians([5.0, -5.0, 10.0])
    euler = fly(make_attitude_controller(kind, tuned[kind], DT_CTRL, INERTIA), sp, 3.0)
    assert np.all(np.abs(euler[-200:].mean(axis=0) - sp) < 0.01 * np.abs(sp))
    assert np.all(np.abs(euler).max(axis=0) < 1.25 * np.abs(sp))


@pytest.mark.parametrize("kind", KINDS)
def test_yaw_turns_the_short_way_across_pi(tuned, kind):
    ctrl = make_attitude_controller(kind, tuned[kind], DT_CTRL, INERTIA)
    start, target = math.pi - 0.05, -math.pi + 0.05
    euler = fly(ctrl, np.array([0.0, 0.0, target]), 3.0, euler0=(0.0, 0.0, start))
    yaw = np.unwrap(euler[:, 2])
    assert math.remainder(yaw[-1] - target, 2 * math.pi) == pytest.approx(0.0, abs=math.radians(0.2))
    assert np.abs(yaw - start).max() < 0.2  # 0.1 rad the short way, not 6.2 the long way


def test_pid_rate_loop_uses_the_estimated_rate():
    ctrl = PidAttitude(PidAttitudeGains(), DT_CTRL, INERTIA)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    still = ctrl.update(np.zeros(3), estimate(0.0, q, np.zeros(3)))
    ctrl.reset()
    spinning = ctrl.update(np.zeros(3), estimate(0.0, q, np.array([0.0, 1.0, 0.0])))
    assert still[1] == 0.0
    assert spinning[1] < 0.0  # damps a positive pitch rate


def test_factory_rejects_unknown_kinds_and_mismatched_gains():
    with pytest.raises(ValueError, match="allowed"):
        make_attitude_controller("lqr", PidAttitudeGains(), DT_CTRL, INERTIA)
    with pytest.raises(TypeError, match="AdrcGains"):
        make_attitude_controller("adrc", PidAttitudeGains(), DT_CTRL, INERTIA)


def test_per_axis_adrc_gains_replace_the_shared_ones():
    yaw = AdrcAxisGains(r0=0.5)
    g = AdrcGains(yaw=yaw)
    assert g.for_axis(0) is g.axis
    assert g.for_axis(2) is yaw
    ctrl = make_attitude_controller("adrc", g, DT_CTRL, INERTIA)
    assert ctrl.axes[2].td.r0 == 0.5
    assert ctrl.axes[0].b0 == pytest.approx(1.0 / INERTIA[0])


def test_bad_gain_values_name_the_field():
    with pytest.raises(ValidationError, match="alpha1"):
        AdrcGains.model_validate({"axis": {"alpha1": 3.0}})
    with pytest.raises(ValidationError, match="omega_c"):
        LinearAdrcGains.model_validate({"axis": {"omega_c": -1.0}})
    with pytest.raises(ValidationError, match="extra"):
        PidAttitudeGains.model_validate({"angle_p": 5.0})


angles = st.floats(-math.pi, math.pi)
rates = st.floats(-20.0, 20.0)


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(KINDS),
    st.lists(st.tuples(angles, st.floats(-1.5, 1.5), angles, rates, rates, rates), min_size=1, max_size=30),
    st.tuples(angles, st.floats(-1.0, 1.0), angles),
)
def test_attitude_controllers_never_return_nan_and_respect_the_torque_limits(kind, states, setpoint):
    gains = {"adrc": AdrcGains(), "ladrc": LinearAdrcGains(), "pid": PidAttitudeGains()}[kind]
    ctrl = make_attitude_controller(kind, gains, DT_CTRL, INERTIA)
    limits = np.array([gains.torque_max_rp_nm, gains.torque_max_rp_nm, gains.torque_max_yaw_nm])
    for k, (r, p, y, wx, wy, wz) in enumerate(states):
        quat, euler, omega = np.array(euler_to_quat(r, p, y)), np.array([r, p, y]), np.array([wx, wy, wz])
        att = AttitudeEstimate(k * DT_CTRL, quat, euler, omega, 0.0, "ahrs")
        tau = ctrl.update(np.array(setpoint), att)
        assert tau.shape == (3,)
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= limits + 1e-12)
