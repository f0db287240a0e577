"""Attitude controllers in closed loop on a rigid body with motor lag, the factory, the gain models."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from kernel_check import compiled_and_interpreted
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
from uavctl.control.pid import Pid
from uavctl.messages import AttitudeEstimate
from uavctl.rotations import euler_to_quat, quat_to_euler, wrap_pi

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
    assert ctrl.axes[2].r0 == 0.5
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


def test_pid_attitude_kernel_is_bit_identical_to_three_pids():
    """The cascade kernel runs its rate loops as Pid objects fed the same rate setpoints would."""
    gains, dt = PidAttitudeGains(), DT_CTRL
    ctrl = PidAttitude(gains, dt, INERTIA)
    limits = (gains.torque_max_rp_nm, gains.torque_max_rp_nm, gains.torque_max_yaw_nm)
    rate_gains = (gains.rate_rp, gains.rate_rp, gains.rate_yaw)
    pids = [Pid.from_gains(g, dt, -t / i, t / i) for g, t, i in zip(rate_gains, limits, INERTIA.tolist(), strict=True)]
    rng = np.random.default_rng(3)
    for k in range(2000):
        euler, omega = rng.uniform(-1.0, 1.0, 3) * [0.5, 0.5, math.pi], rng.normal(0.0, 2.0, 3)
        sp = rng.uniform(-1.0, 1.0, 3) * [0.5, 0.5, math.pi]
        tau = ctrl.update(sp, AttitudeEstimate(k * dt, np.array([1.0, 0, 0, 0]), euler, omega, 0.0, "ahrs"))
        (s0, s1, s2), (roll, pitch, yaw) = sp.tolist(), euler.tolist()
        dr, dp = gains.angle_p_rp * (s0 - roll), gains.angle_p_rp * (s1 - pitch)
        dy = gains.angle_p_yaw * wrap_pi(s2 - yaw)
        sr, cr, sp_, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
        m, my = gains.rate_limit_rp_rps, gains.rate_limit_yaw_rps
        rates = (
            min(max(dr - sp_ * dy, -m), m),
            min(max(cr * dp + sr * cp * dy, -m), m),
            min(max(-sr * dp + cr * cp * dy, -my), my),
        )
        ref = [i * pid.update(r, w) for i, pid, r, w in zip(INERTIA.tolist(), pids, rates, omega.tolist(), strict=True)]
        assert tau.tolist() == ref


_KERNEL_RUN = """
import numpy as np
from uavctl.control.attitude import make_attitude_controller
from uavctl.control.gains import load_tuned_gains
from uavctl.control.mixer import Mixer
from uavctl.messages import AttitudeEstimate
from uavctl.plant import Plant
rng, g, mixer, out = np.random.default_rng(5), load_tuned_gains(), Mixer.from_plant(Plant()), []
for kind in ("adrc", "ladrc", "pid"):
    ctrl = make_attitude_controller(kind, g[kind], 0.002, np.array([0.025, 0.025, 0.045]))
    for k in range(300):
        euler, omega = rng.normal(0.0, 0.3, 3), rng.normal(0.0, 2.0, 3)
        att = AttitudeEstimate(0.0, np.array([1.0, 0, 0, 0]), euler, omega, 0.0, "ahrs")
        tau = ctrl.update(np.array([0.2, -0.1, 3.1 * (k % 2)]), att)
        thrusts, applied = mixer.mix_with_applied(float(rng.uniform(0.0, 35.0)), tau)
        if kind != "pid":
            ctrl.applied(applied)
        out += [tau.tobytes().hex(), thrusts.tobytes().hex(), applied.tobytes().hex()]
print(hash(tuple(out)), len(out))
"""


def test_kernels_compiled_and_interpreted_agree():
    """The attitude controllers and the mixer give the same bits with NUMBA_DISABLE_JIT=1."""
    compiled, interpreted = compiled_and_interpreted(_KERNEL_RUN)
    assert compiled == interpreted
