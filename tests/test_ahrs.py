"""The Mahony AHRS on synthetic IMU and magnetometer data (seeded), and the truth pass-through."""

from __future__ import annotations

import math

import numpy as np
import pytest
from kernel_check import compiled_and_interpreted
from pydantic import ValidationError

from uavctl.estimation import Ahrs, AhrsConfig, TruthAttitude, make_ahrs
from uavctl.messages import ImuSample, MagSample, TrueState
from uavctl.rotations import euler_to_quat, quat_to_euler, rotate, rotate_inv

G = 9.81
DT = 0.002  # 500 Hz IMU
SCENE_FIELD = (0.21, 0.0, -0.42)  # models/scene.xml, gauss
MUJOCO_DEFAULT_FIELD = (0.0, -0.5, 0.0)  # MuJoCo's opt.magnetic default, tesla
# Faster correction gains than the PX4-like defaults, for tests about convergence from far off
FAST = AhrsConfig(kp_accel=1.0, kp_mag=0.5, align_samples=1)


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def angle_between(q1: np.ndarray, q2: np.ndarray) -> float:
    """rad, the rotation angle between two attitudes."""
    return 2.0 * math.acos(min(1.0, abs(float(np.dot(q1, q2)))))


def imu_stream(q_true: list[np.ndarray], omega: list[np.ndarray], field_w, seed: int, bias=(0.0, 0.0, 0.0)):
    """(ImuSample, MagSample) per true attitude: a still or rotating body (specific force R^T·g·ẑ)."""
    rng = np.random.default_rng(seed)
    for k, (q, w) in enumerate(zip(q_true, omega, strict=True)):
        t = k * DT
        f_b = np.array(rotate_inv(q, (0.0, 0.0, G))) + rng.normal(0.0, 0.09, 3)
        g_b = w + np.array(bias) + rng.normal(0.0, 3.4e-4 / math.sqrt(DT), 3)
        m_b = np.array(rotate_inv(q, field_w)) * (1.0 + rng.normal(0.0, 0.01, 3))
        yield ImuSample(t, f_b, g_b), (MagSample(t, m_b) if k % 10 == 0 else None)


def still(q: np.ndarray, seconds: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    n = round(seconds / DT)
    return [q] * n, [np.zeros(3)] * n


def test_converges_from_level_to_a_tilted_attitude_and_learns_the_gyro_bias() -> None:
    # GIVEN a still body at roll 20°, pitch -10°, yaw 60°, the filter started level, a gyro bias
    q = np.array(euler_to_quat(math.radians(20), math.radians(-10), math.radians(60)))
    bias = (0.006, -0.004, 0.003)
    ahrs = Ahrs(SCENE_FIELD, FAST, initial_quat_wb=(1.0, 0.0, 0.0, 0.0))
    qs, ws = still(q, 40.0)
    errs = [angle_between(ahrs.update(imu, mag).quat_wb, q) for imu, mag in imu_stream(qs, ws, SCENE_FIELD, 1, bias)]
    # THEN it converges (far off at first) to within half a degree, and the bias integral finds the bias
    assert errs[0] > math.radians(20)
    assert max(errs[-2500:]) < math.radians(0.5)
    np.testing.assert_allclose(ahrs.gyro_bias_rad_s, bias, atol=1.5e-3)


def test_alignment_on_the_mean_of_the_first_samples() -> None:
    q = np.array(euler_to_quat(math.radians(-15), math.radians(25), math.radians(-120)))
    ahrs = Ahrs(SCENE_FIELD)  # no initial attitude: align on the first align_samples samples
    n = AhrsConfig().align_samples
    bias = (0.004, -0.003, 0.002)
    stream = imu_stream(*still(q, n * DT), SCENE_FIELD, 2, bias)
    for k, (imu, mag) in enumerate(stream):
        est = ahrs.update(imu, mag)
        if k < n - 1:
            np.testing.assert_allclose(est.quat_wb, [1, 0, 0, 0])  # level until aligned
    # 50 samples average the 0.5° per-sample accelerometer noise down to ~0.07°
    assert angle_between(est.quat_wb, q) < math.radians(1.0)
    assert est.source == "ahrs"
    # and the mean gyro reading at rest is taken as the gyro bias (σ of the mean 0.5 mrad/s)
    np.testing.assert_allclose(ahrs.gyro_bias_rad_s, bias, atol=1.5e-3)


def test_motion_acceleration_keeps_an_accelerating_tilt() -> None:
    """A multirotor pitched 5° accelerates at g·tan 5°: its accelerometer reads only along body z.

    Taking the accelerometer for gravity pulls the estimate toward level; with the motion acceleration
    given (GNSS-aided), the estimate keeps the true 5°.
    """
    pitch = math.radians(5.0)
    q = euler_to_quat(0.0, pitch, 0.0)
    thrust = G / math.cos(pitch)
    f_b = np.array([0.0, 0.0, thrust])  # specific force of an accelerating multirotor (no drag)
    a_w = (G * math.tan(pitch), 0.0, 0.0)
    plain = Ahrs(SCENE_FIELD, initial_quat_wb=q)
    aided = Ahrs(SCENE_FIELD, initial_quat_wb=q)
    aided.set_motion_acceleration(a_w)
    for k in range(round(10.0 / DT)):
        imu = ImuSample(k * DT, f_b, np.zeros(3))
        p, a = plain.update(imu), aided.update(imu)
    assert abs(p.euler_rad[1] - pitch) > math.radians(3.5)  # fooled toward level
    assert a.euler_rad[1] == pytest.approx(pitch, abs=math.radians(0.05))


@pytest.mark.parametrize("field_w", [SCENE_FIELD, MUJOCO_DEFAULT_FIELD])
def test_yaw_comes_from_the_magnetometer(field_w) -> None:
    # GIVEN a level body at yaw 100° and the filter started at yaw 0
    yaw = math.radians(100)
    q = np.array(euler_to_quat(0.0, 0.0, yaw))
    ahrs = Ahrs(field_w, FAST, initial_quat_wb=(1.0, 0.0, 0.0, 0.0))
    qs, ws = still(q, 20.0)
    for imu, mag in imu_stream(qs, ws, field_w, 3):
        est = ahrs.update(imu, mag)
    # THEN yaw converges to the magnetometer's heading, and the field's dip does not tilt it
    assert abs(est.euler_rad[2] - yaw) < math.radians(1)
    assert max(abs(est.euler_rad[0]), abs(est.euler_rad[1])) < math.radians(0.5)


def test_tracks_a_rotating_body() -> None:
    # GIVEN a body at rest for the alignment, then yawing at 0.5 rad/s while rolling ±15° at 0.5 Hz
    # (true attitude integrated finely)
    n = round(20.0 / DT)
    rest = AhrsConfig().align_samples
    q = np.array(euler_to_quat(0.0, 0.0, 0.0))
    qs, ws = [], []
    for k in range(n):
        t = (k - rest) * DT
        w = np.array([math.radians(15) * math.pi * math.cos(math.pi * t), 0.0, 0.5]) if k >= rest else np.zeros(3)
        qs.append(q)
        ws.append(w)
        for _ in range(10):  # body-rate integration, q̇ = ½ q ⊗ (0, ω)
            q = q + 0.5 * qmul(q, np.array([0.0, *w])) * (DT / 10)
            q = q / np.linalg.norm(q)
    ahrs = Ahrs(SCENE_FIELD, FAST.model_copy(update={"align_samples": rest}))
    errs = [
        angle_between(ahrs.update(imu, mag).quat_wb, qt)
        for (imu, mag), qt in zip(imu_stream(qs, ws, SCENE_FIELD, 4), qs, strict=True)
    ]
    # THEN the error stays within a degree and a half throughout
    assert max(errs) < math.radians(1.5)


def test_accel_up_is_world_vertical_acceleration() -> None:
    q = euler_to_quat(math.radians(10), math.radians(5), 0.3)
    ahrs = Ahrs(SCENE_FIELD, initial_quat_wb=q)
    # At rest the specific force is R^T·g·ẑ: no vertical acceleration
    f = np.array(rotate_inv(q, (0.0, 0.0, G)))
    est = ahrs.update(ImuSample(0.0, f, np.zeros(3)))
    assert est.accel_up_mps2 == pytest.approx(0.0, abs=1e-9)
    # Accelerating up at 1 m/s² and 0.5 m/s² along x
    f = np.array(rotate_inv(q, (0.5, 0.0, G + 1.0)))
    est = ahrs.update(ImuSample(DT, f, np.zeros(3)))
    assert est.accel_up_mps2 == pytest.approx(1.0, abs=1e-3)
    np.testing.assert_allclose(ahrs.accel_xy_w(), [0.5, 0.0], atol=1e-3)


def test_initial_estimate_and_euler_round_trip() -> None:
    ahrs = make_ahrs(AhrsConfig(), SCENE_FIELD)
    est = ahrs.initial()
    np.testing.assert_allclose(est.quat_wb, [1, 0, 0, 0])
    assert est.accel_up_mps2 == pytest.approx(0.0)
    for e in [(0.1, -0.2, 3.0), (-1.2, 0.7, -2.0), (0.0, 1.5, 0.4)]:
        np.testing.assert_allclose(quat_to_euler(*euler_to_quat(*e)), e, atol=1e-12)
    # Positive pitch tilts the nose (body x) down (messages.py convention)
    assert rotate(euler_to_quat(0.0, 0.3, 0.0), (1.0, 0.0, 0.0))[2] < 0


def test_truth_attitude_is_labelled_and_uses_the_given_state() -> None:
    q = np.array(euler_to_quat(0.2, -0.1, 1.0))
    state = TrueState(
        t_s=1.5,
        pos_w=np.zeros(3),
        vel_w=np.zeros(3),
        quat_wb=q,
        euler_rad=np.array([0.2, -0.1, 1.0]),
        omega_b=np.array([0.1, 0.2, 0.3]),
        specific_force_b=np.array(rotate_inv(q, (0.0, 0.0, G + 2.0))),
        range_m=1.0,
    )
    est = TruthAttitude(G).estimate(state)
    assert est.source == "truth" and est.t_s == 1.5
    np.testing.assert_allclose(est.euler_rad, [0.2, -0.1, 1.0], atol=1e-12)
    assert est.accel_up_mps2 == pytest.approx(2.0)


def test_bad_inputs_are_errors() -> None:
    with pytest.raises(ValueError, match="horizontal component"):
        Ahrs((0.0, 0.0, -0.5))
    with pytest.raises(ValidationError, match="kp_accel"):
        AhrsConfig(kp_accel=-1.0)


def test_alignment_waits_for_a_sample_that_shows_gravity() -> None:
    # GIVEN MuJoCo's first accelerometer sample (0 at t = 0), then a body pitched 30° at rest
    q = np.array(euler_to_quat(0.0, math.radians(30), 0.0))
    ahrs = Ahrs(SCENE_FIELD, FAST)
    first = ahrs.update(ImuSample(0.0, np.zeros(3), np.zeros(3)))
    np.testing.assert_allclose(first.quat_wb, [1, 0, 0, 0])
    imu, mag = next(imu_stream([q], [np.zeros(3)], SCENE_FIELD, 6))
    est = ahrs.update(ImuSample(DT, imu.accel_b, imu.gyro_b), mag)
    assert angle_between(est.quat_wb, q) < math.radians(3)  # one noisy sample: accel 0.5°, mag 1 %


def test_messages_do_not_change_after_later_samples() -> None:
    # The estimate's arrays are slices of one sample's output array: later samples must not write into them.
    ahrs = Ahrs(SCENE_FIELD, FAST, initial_quat_wb=(1.0, 0.0, 0.0, 0.0))
    q = np.array(euler_to_quat(0.3, -0.2, 1.0))
    stream = list(imu_stream(*still(q, 0.1), SCENE_FIELD, 7))
    est = ahrs.update(*stream[0])
    xy = ahrs.accel_xy_w()
    kept = [a.copy() for a in (est.quat_wb, est.euler_rad, est.omega_b)]
    for imu, mag in stream[1:]:
        ahrs.update(imu, mag)
    for a, b in zip((est.quat_wb, est.euler_rad, est.omega_b), kept, strict=True):
        assert a.tolist() == b.tolist()
    assert est.quat_wb.shape == (4,) and est.euler_rad.shape == (3,) and est.omega_b.shape == (3,)
    assert len(xy) == 2 and all(isinstance(v, float) for v in xy) and isinstance(est.accel_up_mps2, float)


_KERNEL_RUN = """
import math, numpy as np
from uavctl.estimation import Ahrs, AhrsConfig, TruthAttitude
from uavctl.messages import ImuSample, MagSample, TrueState
rng = np.random.default_rng(8)
ahrs = Ahrs((0.21, 0.0, -0.42), AhrsConfig(align_samples=20, ki=1.0, bias_learn_max_err_rad=3.0))
truth = TruthAttitude()
out = []
for k in range(300):
    f = rng.normal(0.0, 1.5, 3) + (0.5, -0.3, 9.81)
    imu = ImuSample(k * 0.002, f, rng.normal(0.0, 0.5, 3))
    mag = MagSample(k * 0.002, rng.normal(0.0, 0.3, 3) + (0.2, 0.0, -0.4)) if k % 10 == 0 else None
    if k % 7 == 0:
        ahrs.set_motion_acceleration((math.sin(k), -0.5, 0.0))
    e = ahrs.update(imu, mag)
    q = rng.normal(0.0, 1.0, 4)
    s = TrueState(k * 0.002, f, f, q / np.linalg.norm(q), f, imu.gyro_b, f, 1.0)
    t = truth.estimate(s)
    for m, src in ((e, ahrs), (t, truth)):
        out += m.quat_wb.tolist() + m.euler_rad.tolist() + m.omega_b.tolist() + list(src.accel_xy_w())
        out.append(float(m.accel_up_mps2))
out += list(ahrs.gyro_bias_rad_s) + ahrs.initial().quat_wb.tolist()
print(np.array(out).tobytes().hex())
"""


def test_kernels_compiled_and_interpreted_agree() -> None:
    # The kernels' Python source is the reference: compiled (no fastmath) it gives the same bits.
    compiled, interpreted = compiled_and_interpreted(_KERNEL_RUN)
    assert compiled == interpreted
