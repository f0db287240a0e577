"""Attitude: a Mahony complementary AHRS on gyro, accelerometer and magnetometer, and a truth pass-through.

Frames: world z up, body FLU, quaternion w-first rotating body vectors into the world, ZYX Euler.
The AHRS integrates the bias-corrected gyro; the accelerometer's direction (the specific force at
rest or in hover points along world up) corrects roll and pitch, the magnetometer corrects yaw
only (its error is measured about world z, as PX4's attitude_estimator_q does, so a field with a
vertical component or a disturbed magnetometer cannot tilt the estimate); an integral of the same
error estimates the gyro bias (Mahony et al., 2008).

It runs at the IMU rate, so each sample is one numba kernel call on a float64 state array (`_S_*`
slots) that writes the estimate into a fresh output array (`_O_*` slots); the message's arrays are
slices of that array, which nothing writes again. NUMBA_DISABLE_JIT=1 runs the same kernels interpreted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated

import numpy as np
from pydantic import Field

from uavctl.config import Strict
from uavctl.jit import kernel
from uavctl.jit import wrap_pi as _wrap_pi
from uavctl.messages import AttitudeEstimate, ImuSample, MagSample, TrueState
from uavctl.rotations import euler_to_quat, quat_to_euler, rotate, rotate_inv, wrap_pi


class AhrsConfig(Strict):
    """Mahony AHRS gains and limits."""

    kp_accel: Annotated[float, Field(ge=0.0, le=50.0)] = 0.2
    """rad/s per unit error, roll/pitch correction from the accelerometer (PX4 ATT_W_ACC 0.2: a
    multirotor's accelerometer sees its own accelerations, so it is trusted only slowly); [0, 50]."""
    kp_mag: Annotated[float, Field(ge=0.0, le=50.0)] = 0.1
    """rad/s per rad, yaw correction from the magnetometer (PX4 ATT_W_MAG 0.1); [0, 50]."""
    align_samples: Annotated[int, Field(ge=1, le=10000)] = 250
    """Samples averaged for the initial roll/pitch/yaw alignment and gyro bias, taken at rest (0.5 s at
    500 Hz, within the flight's 1 s hold); [1, 10000]."""
    ki: Annotated[float, Field(ge=0.0, le=10.0)] = 0.1
    """rad/s^2 per unit error, gyro-bias integral gain; [0, 10]."""
    bias_limit_rad_s: Annotated[float, Field(gt=0.0, le=1.0)] = 0.05
    """rad/s, clamp of each estimated gyro-bias component; (0, 1]."""
    bias_learn_max_err_rad: Annotated[float, Field(gt=0.0, le=3.2)] = 0.05
    """rad, the gyro bias is learnt only while the correction error is below this; (0, 3.2]."""
    accel_norm_tol: Annotated[float, Field(gt=0.0, le=1.0)] = 0.2
    """The accelerometer corrects only while its norm is within this fraction of g; (0, 1]."""
    mag_hold_s: Annotated[float, Field(gt=0.0, le=1.0)] = 0.1
    """s, a magnetometer sample keeps correcting yaw this long (the magnetometer runs at 50 Hz); (0, 1]."""
    gravity_mps2: Annotated[float, Field(gt=0.0, le=30.0)] = 9.81
    """m/s^2, gravity (MuJoCo's opt.gravity); (0, 30]."""
    dt_s: Annotated[float, Field(gt=0.0, le=1.0)] = 0.002
    """s, step assumed for the first sample (500 Hz IMU); later steps come from the timestamps."""
    max_dt_s: Annotated[float, Field(gt=0.0, le=1.0)] = 0.02
    """s, longest step integrated (PX4 attitude_estimator_q clamps dt to 0.02 s): after an IMU gap the first
    sample's rate is not integrated over the whole gap, which would turn one reading into a tilt jump; (0, 1]."""
    accel_freeze_samples: Annotated[int, Field(ge=2, le=10000)] = 10
    """Consecutive bit-identical accelerometer samples (all three axes) that make it frozen (`AccelFreeze`);
    [2, 10000]."""


# Slots of the AHRS state array (float64, updated in place by the kernels).
_S_Q = 0  # 0..3: quaternion w, x, y, z, body -> world
_S_BIAS = 4  # 4..6: integral term, minus the gyro bias, rad/s
_S_T = 7  # s, time of the last sample
_S_HAS_T = 8  # 1.0 once a sample has been taken (the first step is dt_s)
_S_MOTION = 9  # 9..11: m/s^2, world acceleration of the vehicle (aiding)
_S_MAG = 12  # 12..14: last magnetometer sample, body
_S_HAS_MAG = 15  # 1.0 once a magnetometer sample is held
_S_MAG_T = 16  # s, its time (-inf before)
_S_ALIGN = 17  # 17..23: accelerometer sums, count and gyro sums for the initial (at-rest) alignment
# configuration (AhrsConfig's fields)
_S_KP_ACC = 24
_S_KP_MAG = 25
_S_KI = 26
_S_BIAS_LIM = 27
_S_ERR_MAX = 28
_S_NORM_TOL = 29
_S_MAG_HOLD = 30
_S_G = 31
_S_DT0 = 32
_S_HEADING = 33  # rad, heading of the world field's horizontal part
_S_ALIGN_N = 34  # samples averaged for the alignment
_S_TWO = 35  # 2.0, the exponent of the squares below (see _mahony_step)
_S_ACC_OK = 36  # 1.0 while the accelerometer may correct the tilt (0.0: frozen, gyro only)
_S_DT_MAX = 37  # s, longest step integrated
_N_S = 38

# Slots of an output array: the estimate of one sample.
_O_Q = 0  # 0..3: quaternion w, x, y, z
_O_EULER = 4  # 4..6: rad, roll, pitch, yaw
_O_OMEGA = 7  # 7..9: rad/s, body rates
_O_ACC_W = 10  # 10..12: m/s^2, world acceleration R·f_b − g·ẑ (12: accel_up)
_N_O = 13

# The rotation helpers compiled for the kernels (the same source, so the same operations).
_rotate = kernel(rotate)
_quat_to_euler = kernel(quat_to_euler)


@kernel
def _write_estimate(
    o: np.ndarray,
    q: tuple[float, float, float, float],
    omega_b: tuple[float, float, float],
    f_b: tuple[float, float, float],
    g: float,
) -> float:
    """Write q, its Euler angles, ω and the world acceleration R·f_b − g·ẑ into `o`; return accel_up."""
    fx, fy, fz = _rotate(q, f_b)
    roll, pitch, yaw = _quat_to_euler(q[0], q[1], q[2], q[3])
    o[_O_Q], o[_O_Q + 1], o[_O_Q + 2], o[_O_Q + 3] = q
    o[_O_EULER], o[_O_EULER + 1], o[_O_EULER + 2] = roll, pitch, yaw
    o[_O_OMEGA], o[_O_OMEGA + 1], o[_O_OMEGA + 2] = omega_b
    o[_O_ACC_W], o[_O_ACC_W + 1], o[_O_ACC_W + 2] = fx, fy, fz - g
    return fz - g


@kernel
def _truth_estimate(o: np.ndarray, quat_wb: np.ndarray, omega_b: np.ndarray, f_b: np.ndarray, g: float) -> float:
    """`_write_estimate` on the true quaternion, rates and specific force; return accel_up."""
    q = (quat_wb[0], quat_wb[1], quat_wb[2], quat_wb[3])
    return _write_estimate(o, q, (omega_b[0], omega_b[1], omega_b[2]), (f_b[0], f_b[1], f_b[2]), g)


@kernel
def _gravity_check(s: np.ndarray, ax: float, ay: float, az: float) -> tuple[bool, float, float, float, float, float]:
    """Whether f_b shows gravity (|f_b| within the tolerance of |a_w + g·ẑ|), with |f_b|, c = a_w + g·ẑ, |c|."""
    g = s[_S_G]
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    cx, cy, cz = s[_S_MOTION], s[_S_MOTION + 1], s[_S_MOTION + 2]
    cz += g  # expected specific force in the world: a_w + g·ẑ
    ref_norm = math.sqrt(cx * cx + cy * cy + cz * cz)
    seen = s[_S_ACC_OK] != 0.0 and norm > 0.0 and abs(norm - ref_norm) <= s[_S_NORM_TOL] * g
    return seen, norm, cx, cy, cz, ref_norm


@kernel
def _align_step(s: np.ndarray, o: np.ndarray, t_s: float, accel_b: np.ndarray, gyro_b: np.ndarray) -> int:
    """One sample of the initial alignment: 0 no gravity seen, 1 summed, 2 enough samples summed.

    Below 2 the sample is taken (its time kept) and `o` is the level estimate; at 2 the caller aligns
    and runs the Mahony step on the same sample.
    """
    ax, ay, az = accel_b[0], accel_b[1], accel_b[2]
    gx, gy, gz = gyro_b[0], gyro_b[1], gyro_b[2]
    seen = _gravity_check(s, ax, ay, az)[0]
    if seen:
        a = _S_ALIGN
        s[a] += ax
        s[a + 1] += ay
        s[a + 2] += az
        s[a + 3] += 1.0
        s[a + 4] += gx
        s[a + 5] += gy
        s[a + 6] += gz
        if s[a + 3] >= s[_S_ALIGN_N]:
            return 2
    s[_S_T] = t_s
    s[_S_HAS_T] = 1.0
    _write_estimate(o, (1.0, 0.0, 0.0, 0.0), (gx, gy, gz), (ax, ay, az), s[_S_G])
    return 1 if seen else 0


@kernel
def _mahony_step(s: np.ndarray, o: np.ndarray, t_s: float, accel_b: np.ndarray, gyro_b: np.ndarray) -> float:
    """One Mahony step on the state `s` with this sample; write the estimate into `o`, return accel_up."""
    ax, ay, az = accel_b[0], accel_b[1], accel_b[2]
    gx, gy, gz = gyro_b[0], gyro_b[1], gyro_b[2]
    dt = s[_S_DT0] if s[_S_HAS_T] == 0.0 else t_s - s[_S_T]
    dt = s[_S_DT_MAX] if dt > s[_S_DT_MAX] else dt
    s[_S_T] = t_s
    s[_S_HAS_T] = 1.0
    seen, norm, cx, cy, cz, ref_norm = _gravity_check(s, ax, ay, az)
    w, x, y, z = s[_S_Q], s[_S_Q + 1], s[_S_Q + 2], s[_S_Q + 3]
    # World up seen in the body: the third row of R (for the yaw correction below).
    ux, uy, uz = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
    # Direction the accelerometer should read: R^T·(a_w + g·ẑ)/|a_w + g·ẑ| (= û when not accelerating),
    # R^T = R of the conjugate (negations are exact, so this is rotate_inv).
    px, py, pz = _rotate((w, -x, -y, -z), (cx / ref_norm, cy / ref_norm, cz / ref_norm))
    # Unscaled errors: ea from the accelerometer, em from the magnetometer (body frame).
    ea0 = ea1 = ea2 = em0 = em1 = em2 = 0.0
    if seen:
        # ea = â × p̂ rotates the estimate so that p̂ moves toward the measured direction â.
        inv = 1.0 / norm
        nx, ny, nz = ax * inv, ay * inv, az * inv
        ea0, ea1, ea2 = ny * pz - nz * py, nz * px - nx * pz, nx * py - ny * px
    if s[_S_HAS_MAG] != 0.0 and t_s - s[_S_MAG_T] <= s[_S_MAG_HOLD]:
        # The magnetometer is slower than the IMU: its last sample is held for mag_hold_s so the
        # yaw gain is kp_mag whatever the rates. Heading error about world z (reference minus
        # measured heading), mapped to the body as R^T·(0, 0, δ) = δ·û.
        hx, hy, _ = _rotate((w, x, y, z), (s[_S_MAG], s[_S_MAG + 1], s[_S_MAG + 2]))
        if hx != 0.0 or hy != 0.0:
            d = _wrap_pi(s[_S_HEADING] - math.atan2(hy, hx))
            em0, em1, em2 = d * ux, d * uy, d * uz
    ka, km = s[_S_KP_ACC], s[_S_KP_MAG]
    ex, ey, ez = ka * ea0 + km * em0, ka * ea1 + km * em1, ka * ea2 + km * em2
    s0, s1, s2 = ea0 + em0, ea1 + em1, ea2 + em2
    # |s|² with pow(·, 2.0), as CPython's s**2 computes it (libm pow, which differs from s·s in the last
    # bit for ~0.1 % of values); the exponent is read from the state so LLVM cannot fold pow into s·s.
    two = s[_S_TWO]
    e2 = s0**two + s1**two + s2**two
    ki = s[_S_KI]
    if ki > 0.0 and dt > 0.0 and e2 <= s[_S_ERR_MAX] ** two:
        # The integral learns only near convergence: a large initial error would wind it up.
        # (min(max(v, -lim), lim) written out: the same result for every float, NaN included.)
        lim, kk = s[_S_BIAS_LIM], ki * dt
        nlim = -lim
        for i, si in ((0, s0), (1, s1), (2, s2)):
            v = s[_S_BIAS + i] + kk * si
            v = nlim if nlim > v else v
            s[_S_BIAS + i] = lim if lim < v else v
    ox, oy, oz = gx + s[_S_BIAS], gy + s[_S_BIAS + 1], gz + s[_S_BIAS + 2]
    if dt > 0.0:
        # Exact quaternion step for a constant rate: q ← q ⊗ (cos(|ω|dt/2), sin(|ω|dt/2)·ω/|ω|).
        rx, ry, rz = ox + ex, oy + ey, oz + ez
        n = math.sqrt(rx * rx + ry * ry + rz * rz)
        half = 0.5 * n * dt
        if n > 1e-12:
            c, sn = math.cos(half), math.sin(half) / n
            qx, qy, qz = rx * sn, ry * sn, rz * sn
            w, x, y, z = (
                w * c - x * qx - y * qy - z * qz,
                w * qx + x * c + y * qz - z * qy,
                w * qy - x * qz + y * c + z * qx,
                w * qz + x * qy - y * qx + z * c,
            )
            inv = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
            w, x, y, z = w * inv, x * inv, y * inv, z * inv
    s[_S_Q], s[_S_Q + 1], s[_S_Q + 2], s[_S_Q + 3] = w, x, y, z
    # f_w = R·f_b; accel_up = f_w,z − g; ZYX Euler angles (quat_to_euler, but NaN stays NaN in the clamp).
    g = s[_S_G]
    fx, fy, fz = _rotate((w, x, y, z), (ax, ay, az))
    sp = 2.0 * (w * y - z * x)
    o[_O_Q], o[_O_Q + 1], o[_O_Q + 2], o[_O_Q + 3] = w, x, y, z
    o[_O_EULER] = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    o[_O_EULER + 1] = math.asin(1.0 if sp > 1.0 else -1.0 if sp < -1.0 else sp)
    o[_O_EULER + 2] = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    o[_O_OMEGA], o[_O_OMEGA + 1], o[_O_OMEGA + 2] = ox, oy, oz
    up = fz - g
    o[_O_ACC_W], o[_O_ACC_W + 1], o[_O_ACC_W + 2] = fx, fy, up
    return up


def _message(t_s: float, o: np.ndarray, accel_up: float, source: str) -> AttitudeEstimate:
    """The estimate in the output array `o`: its arrays are slices of `o`, which nothing writes again."""
    quat, euler, omega = o[_O_Q : _O_Q + 4], o[_O_EULER : _O_EULER + 3], o[_O_OMEGA : _O_OMEGA + 3]
    return AttitudeEstimate(t_s, quat, euler, omega, accel_up, source)


_empty = np.empty


class Ahrs:
    """Mahony AHRS. `update(imu, mag)` per IMU sample returns the attitude estimate."""

    def __init__(
        self,
        magnetic_field_w: Sequence[float],
        config: AhrsConfig | None = None,
        initial_quat_wb: Sequence[float] | None = None,
    ) -> None:
        """`magnetic_field_w`: the world field the magnetometer sees rotated into the body (MuJoCo's
        `model.opt.magnetic`; its default is (0, -0.5, 0) T, our scene's (0.21, 0, -0.42) G).
        `initial_quat_wb`: start there; None aligns roll and pitch to the first accelerometer sample
        that shows gravity (level until then) and yaw to the magnetometer sample given with it (yaw 0
        without one).
        """
        cfg = self.config = config or AhrsConfig()
        mx, my, _ = (float(c) for c in magnetic_field_w)
        if math.hypot(mx, my) <= 0.0:
            raise ValueError("magnetic_field_w has no horizontal component: it cannot give yaw")
        self._mag_heading_w = math.atan2(my, mx)
        s = self._s = np.zeros(_N_S)
        s[_S_MAG_T] = -math.inf
        for slot, value in (
            (_S_KP_ACC, cfg.kp_accel),
            (_S_KP_MAG, cfg.kp_mag),
            (_S_KI, cfg.ki),
            (_S_BIAS_LIM, cfg.bias_limit_rad_s),
            (_S_ERR_MAX, cfg.bias_learn_max_err_rad),
            (_S_NORM_TOL, cfg.accel_norm_tol),
            (_S_MAG_HOLD, cfg.mag_hold_s),
            (_S_G, cfg.gravity_mps2),
            (_S_DT0, cfg.dt_s),
            (_S_HEADING, self._mag_heading_w),
            (_S_ALIGN_N, cfg.align_samples),
            (_S_TWO, 2.0),
            (_S_ACC_OK, 1.0),
            (_S_DT_MAX, cfg.max_dt_s),
        ):
            s[slot] = value
        self._aligned = initial_quat_wb is not None
        if initial_quat_wb is not None:
            s[_S_Q : _S_Q + 4] = [float(c) for c in initial_quat_wb]
        self._align_mag: MagSample | None = None  # the magnetometer sample for the alignment's yaw
        self._out = np.zeros(_N_O)  # the last sample's estimate (accel_xy_w)

    def set_motion_acceleration(self, accel_w: Sequence[float]) -> None:
        """World acceleration of the vehicle (m/s², from GNSS-aided velocity), used from now on.

        A multirotor's specific force points along its body z whatever its tilt, so an AHRS that takes
        the accelerometer for gravity pulls its estimate toward "level" whenever the vehicle accelerates
        (a 5° pitch that accelerates the vehicle at g·tan 5° reads as level). As PX4's
        attitude_estimator_q does with ATT_ACC_COMP, the reference for the accelerometer then becomes
        the expected specific force a_w + g·ẑ instead of g·ẑ.
        """
        s = self._s
        s[_S_MOTION], s[_S_MOTION + 1], s[_S_MOTION + 2] = accel_w  # scalar by scalar: cheaper than a slice

    @property
    def gyro_bias_rad_s(self) -> tuple[float, float, float]:
        """The estimated gyro bias, body frame."""
        b0, b1, b2 = self._s[_S_BIAS : _S_BIAS + 3].tolist()
        return (-b0, -b1, -b2)

    def accel_xy_w(self) -> tuple[float, float]:
        """m/s^2: the world horizontal acceleration (x, y) of the last sample (R·f_b)."""
        o = self._out
        return o.item(_O_ACC_W), o.item(_O_ACC_W + 1)

    def initial(self) -> AttitudeEstimate:
        """The estimate before any sample: the initial attitude (level if none was given), at rest."""
        q = tuple(self._s[_S_Q : _S_Q + 4].tolist()) if self._aligned else (1.0, 0.0, 0.0, 0.0)
        g = self.config.gravity_mps2
        o = _empty(_N_O)
        up = _write_estimate(o, q, (0.0, 0.0, 0.0), rotate_inv(q, (0.0, 0.0, g)), g)
        return _message(0.0, o, up, "ahrs")

    def _align(self, ax: float, ay: float, az: float, mag: MagSample | None) -> None:
        """Roll and pitch from the gravity direction f_b = g·(−sinθ, sinφcosθ, cosφcosθ), yaw from mag."""
        roll = math.atan2(ay, az)
        pitch = math.atan2(-ax, math.hypot(ay, az))
        yaw = 0.0
        if mag is not None:
            q_tilt = euler_to_quat(roll, pitch, 0.0)
            hx, hy, _ = rotate(q_tilt, mag.field_b.tolist())
            yaw = wrap_pi(self._mag_heading_w - math.atan2(hy, hx))
        self._s[_S_Q : _S_Q + 4] = euler_to_quat(roll, pitch, yaw)

    def _alignment(self, imu: ImuSample, mag: MagSample | None, o: np.ndarray) -> bool:
        """Initial alignment on the mean of the first samples that show gravity; True once aligned.

        MuJoCo's very first sample reads 0, and one sample's noise must not set the starting tilt. The
        vehicle is at rest then (the flight's hold phase), so the mean gyro reading is its bias, as PX4's
        start-up gyro calibration takes it. Until aligned, `o` holds the level estimate.
        """
        s = self._s
        state = _align_step(s, o, imu.t_s, imu.accel_b, imu.gyro_b)
        if state and mag is not None:
            self._align_mag = mag
        if state < 2:
            return False
        sx, sy, sz, n, bx, by, bz = s[_S_ALIGN : _S_ALIGN + 7].tolist()
        self._align(sx / n, sy / n, sz / n, self._align_mag)
        s[_S_BIAS : _S_BIAS + 3] = (-bx / n, -by / n, -bz / n)
        self._aligned = True
        return True

    def update(self, imu: ImuSample, mag: MagSample | None = None, accel_valid: bool = True) -> AttitudeEstimate:
        """One Mahony step with this IMU sample (and the magnetometer sample, if one is new).

        `accel_valid` False (a frozen accelerometer, `AccelFreeze`): the gyro alone propagates the attitude
        and the gyro bias is not learnt from the accelerometer (PX4/ArduPilot stop the tilt correction from
        an accelerometer that fails its checks); its reading still gives accel_up, which the caller drops.
        """
        self._s[_S_ACC_OK] = 1.0 if accel_valid else 0.0
        o = self._out = _empty(_N_O)
        if not self._aligned and not self._alignment(imu, mag, o):
            return _message(imu.t_s, o, o.item(_O_ACC_W + 2), "ahrs")
        if mag is not None:
            s = self._s
            s[_S_MAG : _S_MAG + 3] = mag.field_b
            s[_S_HAS_MAG] = 1.0
            s[_S_MAG_T] = mag.t_s
        up = _mahony_step(self._s, o, imu.t_s, imu.accel_b, imu.gyro_b)
        return _message(imu.t_s, o, up, "ahrs")


class AccelFreeze:
    """A frozen accelerometer: `samples` consecutive readings bit-identical on all three axes.

    PX4's DataValidator flags a sensor stale after 100 equal values; ours is faster because the error is
    large at once (the height loop feeds the vertical acceleration back). A live accelerometer does not repeat
    itself: its white noise, 4e-3 m/s²/√Hz × √500 Hz ≈ 0.09 m/s² per sample (ImuConfig), is some 19 LSB
    of 1/2048 g, so the difference of two samples is 0 with p ≈ 1/(√2·19·√(2π)) ≈ 0.015 on one axis and
    3e-6 on all three; 10 in a row do not happen by chance. (An accelerometer quieter than its LSB would
    need a larger count.)
    """

    def __init__(self, samples: int) -> None:
        self._samples = samples
        self._last: tuple[float, float, float] | None = None
        self._repeats = 0  # consecutive samples equal to the one before

    def update(self, accel_b: np.ndarray) -> bool:
        """Take one sample; True while the accelerometer is frozen."""
        x, y, z = accel_b.tolist()
        a = (x, y, z)
        self._repeats = self._repeats + 1 if a == self._last else 0
        self._last = a
        return self._repeats + 1 >= self._samples


def make_ahrs(config: AhrsConfig, magnetic_field_w: Sequence[float]) -> Ahrs:
    """The AHRS with `config`, for a world whose magnetic field is `magnetic_field_w` (model.opt.magnetic)."""
    return Ahrs(magnetic_field_w, config)


class TruthAttitude:
    """An AttitudeEstimate labelled "truth" from given true values, to isolate controller tests.

    It takes the values handed to it (a `TrueState` message); it never reads the plant itself.
    """

    def __init__(self, gravity_mps2: float = 9.81) -> None:
        self._g = gravity_mps2
        self._out = np.zeros(_N_O)  # the last state's estimate (accel_xy_w)

    def accel_xy_w(self) -> tuple[float, float]:
        """m/s^2: the world horizontal acceleration (x, y) of the last state."""
        o = self._out
        return o.item(_O_ACC_W), o.item(_O_ACC_W + 1)

    def estimate(self, truth: TrueState) -> AttitudeEstimate:
        """The true attitude, rates and vertical acceleration as an estimate labelled "truth"."""
        o = self._out = _empty(_N_O)
        up = _truth_estimate(o, truth.quat_wb, truth.omega_b, truth.specific_force_b, self._g)
        return _message(truth.t_s, o, up, "truth")
