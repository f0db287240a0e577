"""Attitude: a Mahony complementary AHRS on gyro, accelerometer and magnetometer, and a truth pass-through.

Frames: world z up, body FLU, quaternion w-first rotating body vectors into the world, ZYX Euler.
The AHRS integrates the bias-corrected gyro; the accelerometer's direction (the specific force at
rest or in hover points along world up) corrects roll and pitch, the magnetometer corrects yaw
only (its error is measured about world z, as PX4's attitude_estimator_q does, so a field with a
vertical component or a disturbed magnetometer cannot tilt the estimate); an integral of the same
error estimates the gyro bias (Mahony et al., 2008). Pure `math` per call: it runs at the IMU rate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated

import numpy as np
from pydantic import Field

from uavctl.config import Strict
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


_array = np.array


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
        self.config = config or AhrsConfig()
        mx, my, _ = (float(c) for c in magnetic_field_w)
        if math.hypot(mx, my) <= 0.0:
            raise ValueError("magnetic_field_w has no horizontal component: it cannot give yaw")
        self._mag_heading_w = math.atan2(my, mx)
        self._q = tuple(float(c) for c in initial_quat_wb) if initial_quat_wb is not None else None
        self._bias = [0.0, 0.0, 0.0]  # integral term: minus the gyro bias, rad/s
        self._t: float | None = None
        self._accel_w = (0.0, 0.0, 0.0)
        self._mag_b: tuple[float, float, float] | None = None  # last magnetometer sample, body
        self._mag_t = -math.inf
        self._motion_acc_w = (0.0, 0.0, 0.0)  # m/s^2, world acceleration of the vehicle (aiding)
        # accelerometer sums, count and gyro sums for the initial (at-rest) alignment
        self._align_sum = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._align_mag: MagSample | None = None

    def set_motion_acceleration(self, accel_w: Sequence[float]) -> None:
        """World acceleration of the vehicle (m/s², from GNSS-aided velocity), used from now on.

        A multirotor's specific force points along its body z whatever its tilt, so an AHRS that takes
        the accelerometer for gravity pulls its estimate toward "level" whenever the vehicle accelerates
        (a 5° pitch that accelerates the vehicle at g·tan 5° reads as level). As PX4's
        attitude_estimator_q does with ATT_ACC_COMP, the reference for the accelerometer then becomes
        the expected specific force a_w + g·ẑ instead of g·ẑ.
        """
        ax, ay, az = accel_w
        self._motion_acc_w = (float(ax), float(ay), float(az))

    @property
    def gyro_bias_rad_s(self) -> tuple[float, float, float]:
        """The estimated gyro bias, body frame."""
        return (-self._bias[0], -self._bias[1], -self._bias[2])

    def accel_xy_w(self) -> np.ndarray:
        """m/s^2, (2,): the world horizontal acceleration of the last sample (R·f_b, x and y)."""
        return np.array(self._accel_w[:2])

    def initial(self) -> AttitudeEstimate:
        """The estimate before any sample: the initial attitude (level if none was given), at rest."""
        q = self._q if self._q is not None else (1.0, 0.0, 0.0, 0.0)
        g = self.config.gravity_mps2
        return _estimate(0.0, q, (0.0, 0.0, 0.0), rotate_inv(q, (0.0, 0.0, g)), g, "ahrs")[0]

    def _align(self, ax: float, ay: float, az: float, mag: MagSample | None) -> None:
        """Roll and pitch from the gravity direction f_b = g·(−sinθ, sinφcosθ, cosφcosθ), yaw from mag."""
        roll = math.atan2(ay, az)
        pitch = math.atan2(-ax, math.hypot(ay, az))
        yaw = 0.0
        if mag is not None:
            q_tilt = euler_to_quat(roll, pitch, 0.0)
            hx, hy, _ = rotate(q_tilt, mag.field_b.tolist())
            yaw = wrap_pi(self._mag_heading_w - math.atan2(hy, hx))
        self._q = euler_to_quat(roll, pitch, yaw)

    def update(self, imu: ImuSample, mag: MagSample | None = None) -> AttitudeEstimate:
        """One Mahony step with this IMU sample (and the magnetometer sample, if one is new).

        Hot path (500 Hz): `rotate`, `rotate_inv`, `quat_to_euler` and `_estimate` are inlined with
        the same operations in the same order, so the numbers are bit-identical to calling them.
        """
        cfg = self.config
        ax, ay, az = imu.accel_b.tolist()
        gx, gy, gz = imu.gyro_b.tolist()
        t_s = imu.t_s
        dt = cfg.dt_s if self._t is None else t_s - self._t
        self._t = t_s
        g = cfg.gravity_mps2
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        cx, cy, cz = self._motion_acc_w
        cz += g  # expected specific force in the world: a_w + g·ẑ
        ref_norm = math.sqrt(cx * cx + cy * cy + cz * cz)
        gravity_seen = norm > 0.0 and abs(norm - ref_norm) <= cfg.accel_norm_tol * g
        if self._q is None:
            # Initial alignment on the mean of the first samples that show gravity (MuJoCo's very first
            # sample reads 0), so that one sample's noise does not set the starting tilt. The vehicle is
            # at rest then (the flight's hold phase), so the mean gyro reading is its bias, as PX4's
            # start-up gyro calibration takes it.
            if gravity_seen:
                acc = self._align_sum
                acc[0] += ax
                acc[1] += ay
                acc[2] += az
                acc[3] += 1.0
                acc[4] += gx
                acc[5] += gy
                acc[6] += gz
                if mag is not None:
                    self._align_mag = mag
            if not gravity_seen or self._align_sum[3] < cfg.align_samples:
                level = (1.0, 0.0, 0.0, 0.0)
                est, self._accel_w = _estimate(t_s, level, (gx, gy, gz), (ax, ay, az), g, "ahrs")
                return est
            sx, sy, sz, n, bx, by, bz = self._align_sum
            self._align(sx / n, sy / n, sz / n, self._align_mag)
            self._bias = [-bx / n, -by / n, -bz / n]
        w, x, y, z = self._q  # type: ignore[misc]
        # World up seen in the body: the third row of R (for the yaw correction below).
        ux, uy, uz = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
        # Direction the accelerometer should read: R^T·(a_w + g·ẑ)/|a_w + g·ẑ| (= û when not accelerating),
        # rotate_inv inlined (R^T = R of the conjugate; negations are exact).
        vx, vy, vz = cx / ref_norm, cy / ref_norm, cz / ref_norm
        px = (1.0 - 2.0 * (y * y + z * z)) * vx + 2.0 * (x * y + w * z) * vy + 2.0 * (x * z - w * y) * vz
        py = 2.0 * (x * y - w * z) * vx + (1.0 - 2.0 * (x * x + z * z)) * vy + 2.0 * (y * z + w * x) * vz
        pz = 2.0 * (x * z + w * y) * vx + 2.0 * (y * z - w * x) * vy + (1.0 - 2.0 * (x * x + y * y)) * vz
        # Unscaled errors: ea from the accelerometer, em from the magnetometer (body frame).
        ea0 = ea1 = ea2 = em0 = em1 = em2 = 0.0
        if gravity_seen:
            # ea = â × p̂ rotates the estimate so that p̂ moves toward the measured direction â.
            inv = 1.0 / norm
            nx, ny, nz = ax * inv, ay * inv, az * inv
            ea0, ea1, ea2 = ny * pz - nz * py, nz * px - nx * pz, nx * py - ny * px
        if mag is not None:
            mx, my, mz = mag.field_b.tolist()
            self._mag_b, self._mag_t = (mx, my, mz), mag.t_s
        mag_b = self._mag_b
        if mag_b is not None and t_s - self._mag_t <= cfg.mag_hold_s:
            # The magnetometer is slower than the IMU: its last sample is held for mag_hold_s so the
            # yaw gain is kp_mag whatever the rates. Heading error about world z (reference minus
            # measured heading), mapped to the body as R^T·(0, 0, δ) = δ·û. (rotate inlined.)
            bx, by, bz = mag_b
            hx = (1.0 - 2.0 * (y * y + z * z)) * bx + 2.0 * (x * y - w * z) * by + 2.0 * (x * z + w * y) * bz
            hy = 2.0 * (x * y + w * z) * bx + (1.0 - 2.0 * (x * x + z * z)) * by + 2.0 * (y * z - w * x) * bz
            if hx != 0.0 or hy != 0.0:
                d = wrap_pi(self._mag_heading_w - math.atan2(hy, hx))
                em0, em1, em2 = d * ux, d * uy, d * uz
        ka, km = cfg.kp_accel, cfg.kp_mag
        ex, ey, ez = ka * ea0 + km * em0, ka * ea1 + km * em1, ka * ea2 + km * em2
        b = self._bias
        s0, s1, s2 = ea0 + em0, ea1 + em1, ea2 + em2
        e2 = s0**2 + s1**2 + s2**2
        if cfg.ki > 0.0 and dt > 0.0 and e2 <= cfg.bias_learn_max_err_rad**2:
            # The integral learns only near convergence: a large initial error would wind it up.
            # (min(max(v, -lim), lim) written out: the same result for every float, NaN included.)
            lim, kk = cfg.bias_limit_rad_s, cfg.ki * dt
            nlim = -lim
            v = b[0] + kk * s0
            b[0] = lim if lim < (v := nlim if nlim > v else v) else v
            v = b[1] + kk * s1
            b[1] = lim if lim < (v := nlim if nlim > v else v) else v
            v = b[2] + kk * s2
            b[2] = lim if lim < (v := nlim if nlim > v else v) else v
        ox, oy, oz = gx + b[0], gy + b[1], gz + b[2]
        if dt > 0.0:
            # Exact quaternion step for a constant rate: q ← q ⊗ (cos(|ω|dt/2), sin(|ω|dt/2)·ω/|ω|).
            rx, ry, rz = ox + ex, oy + ey, oz + ez
            n = math.sqrt(rx * rx + ry * ry + rz * rz)
            half = 0.5 * n * dt
            if n > 1e-12:
                c, s = math.cos(half), math.sin(half) / n
                qx, qy, qz = rx * s, ry * s, rz * s
                w, x, y, z = (
                    w * c - x * qx - y * qy - z * qz,
                    w * qx + x * c + y * qz - z * qy,
                    w * qy - x * qz + y * c + z * qx,
                    w * qz + x * qy - y * qx + z * c,
                )
                inv = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
                w, x, y, z = w * inv, x * inv, y * inv, z * inv
        q = self._q = (w, x, y, z)
        # _estimate inlined: f_w = R·f_b; accel_up = f_w,z − g; quat_to_euler.
        xx, yy, zz = x * x, y * y, z * z
        fx = (1.0 - 2.0 * (yy + zz)) * ax + 2.0 * (x * y - w * z) * ay + 2.0 * (x * z + w * y) * az
        fy = 2.0 * (x * y + w * z) * ax + (1.0 - 2.0 * (xx + zz)) * ay + 2.0 * (y * z - w * x) * az
        fz = 2.0 * (x * z - w * y) * ax + 2.0 * (y * z + w * x) * ay + (1.0 - 2.0 * (xx + yy)) * az
        sp = 2.0 * (w * y - z * x)
        euler = (
            math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (xx + yy)),
            math.asin(1.0 if sp > 1.0 else -1.0 if sp < -1.0 else sp),
            math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (yy + zz)),
        )
        up = fz - g
        self._accel_w = (fx, fy, up)
        return AttitudeEstimate(t_s, _array(q), _array(euler), _array((ox, oy, oz)), up, "ahrs")


def _estimate(
    t_s: float,
    q: tuple[float, float, float, float],
    omega_b: tuple[float, float, float],
    f_b: tuple[float, float, float],
    g: float,
    source: str,
) -> tuple[AttitudeEstimate, tuple[float, float, float]]:
    """The estimate, with accel_up = (R·f_b)_z − g, and the world acceleration R·f_b − g·ẑ."""
    fx, fy, fz = rotate(q, f_b)
    est = AttitudeEstimate(
        t_s=t_s,
        quat_wb=np.array(q),
        euler_rad=np.array(quat_to_euler(*q)),
        omega_b=np.array(omega_b),
        accel_up_mps2=fz - g,
        source=source,
    )
    return est, (fx, fy, fz - g)


def make_ahrs(config: AhrsConfig, magnetic_field_w: Sequence[float]) -> Ahrs:
    """The AHRS with `config`, for a world whose magnetic field is `magnetic_field_w` (model.opt.magnetic)."""
    return Ahrs(magnetic_field_w, config)


class TruthAttitude:
    """An AttitudeEstimate labelled "truth" from given true values, to isolate controller tests.

    It takes the values handed to it (a `TrueState` message); it never reads the plant itself.
    """

    def __init__(self, gravity_mps2: float = 9.81) -> None:
        self._g = gravity_mps2
        self._accel_w = (0.0, 0.0, 0.0)

    def accel_xy_w(self) -> np.ndarray:
        """m/s^2, (2,): the world horizontal acceleration of the last state."""
        return np.array(self._accel_w[:2])

    def estimate(self, truth: TrueState) -> AttitudeEstimate:
        """The true attitude, rates and vertical acceleration as an estimate labelled "truth"."""
        w, x, y, z = truth.quat_wb.tolist()
        ox, oy, oz = truth.omega_b.tolist()
        fx, fy, fz = truth.specific_force_b.tolist()
        est, self._accel_w = _estimate(truth.t_s, (w, x, y, z), (ox, oy, oz), (fx, fy, fz), self._g, "truth")
        return est
