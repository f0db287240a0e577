"""Immutable messages that cross stage boundaries (plant -> sensors -> estimators -> controllers -> mixer).

Frames: world is MuJoCo's (x forward, y left, z up, ENU-like); body is FLU. Quaternions are w-first
and rotate body vectors into the world. Euler angles are ZYX (yaw, then pitch, then roll), in
radians; with z up, a positive pitch tilts the nose down and accelerates the vehicle along +x.
Every field says its unit and frame. Arrays are numpy float64 and are not to be mutated.

They are NamedTuples rather than frozen dataclasses: several are built at the IMU rate (500 Hz), and a
NamedTuple is made in a quarter of the time a frozen dataclass's `__init__` takes (it sets each field
through `object.__setattr__`); both refuse attribute assignment.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Literal, NamedTuple

import numpy as np

HeightSource = Literal["ultrasonic", "rtk", "gnss", "baro", "none"]
GnssFix = Literal["rtk_fixed", "gnss", "none"]
FIX_CODES: dict[str, int] = {"none": 0, "gnss": 1, "rtk_fixed": 2}  # a fix as a number (the log, the gym)


class TrueState(NamedTuple):
    """The plant's true state. Only the plant, the sensors and the metrics may read it."""

    t_s: float  # s, simulation time
    pos_w: np.ndarray  # m, (3,), body origin in the world
    vel_w: np.ndarray  # m/s, (3,), body origin velocity in the world
    quat_wb: np.ndarray  # (4,) w,x,y,z, body -> world
    euler_rad: np.ndarray  # rad, (3,) roll, pitch, yaw (ZYX)
    omega_b: np.ndarray  # rad/s, (3,) body rates, body frame
    specific_force_b: np.ndarray  # m/s^2, (3,) what an ideal accelerometer reads, body frame
    range_m: float  # m, true rangefinder distance along body -z; -1 when nothing is hit


class ImuSample(NamedTuple):
    """Accelerometer + gyro sample, body frame (FLU)."""

    t_s: float  # s, time the sample was taken
    accel_b: np.ndarray  # m/s^2, (3,) specific force (reads +g up at rest)
    gyro_b: np.ndarray  # rad/s, (3,)


class MagSample(NamedTuple):
    """Magnetometer sample, body frame."""

    t_s: float  # s
    field_b: np.ndarray  # tesla (as MuJoCo's magnetometer), (3,)


class BaroSample(NamedTuple):
    """Barometric height: the pressure altitude referenced so that it reads the start height at t=0."""

    t_s: float  # s
    height_m: float  # m, world z of the body origin as the barometer sees it


class GnssStatus(NamedTuple):
    """What the receiver reports beside its solution (as u-blox NAV-PVT, NAV-SAT and MON-RF do)."""

    fix_type: str  # "rtk_fixed", "rtk_float", "3d" or "none"
    cn0_dbhz: float  # dB-Hz, mean carrier-to-noise density of the satellites
    agc_db: float  # dB, how far the AGC turned its gain down (the jamming indicator; 0 in the clear)
    n_sats: int  # satellites used
    sigma_vel_mps: float  # m/s, stated speed accuracy (sAcc), 1-sigma per axis


class GnssSample(NamedTuple):
    """RTK / GNSS position with its fix status and the receiver's stated accuracy."""

    t_s: float  # s
    pos_w: np.ndarray  # m, (3,) world position of the body origin (NaN without a fix)
    fix: GnssFix  # rtk_fixed (cm level), gnss (RTK float or 3D, dm to m level) or none
    sigma_h_m: float  # m, stated horizontal 1-sigma (hAcc)
    sigma_v_m: float  # m, stated vertical 1-sigma (vAcc)
    vel_w: np.ndarray | None = None  # m/s, (3,) world velocity (Doppler), None where not modelled
    status: GnssStatus | None = None  # the receiver's status, None where not modelled


class RangeSample(NamedTuple):
    """Ultrasonic range along the body -z axis; only produced inside the valid window."""

    t_s: float  # s
    range_m: float  # m


class Measurements(NamedTuple):
    """What the sensors deliver at one tick. None means no new sample (not due, or lost)."""

    imu: ImuSample | None = None
    mag: MagSample | None = None
    baro: BaroSample | None = None
    gnss: GnssSample | None = None
    range: RangeSample | None = None


class HeightSample(NamedTuple):
    """One height observation, already expressed as world z of the body origin."""

    t_s: float  # s
    source: HeightSource  # which sensor
    z_m: float  # m
    sigma_m: float  # m, 1-sigma the estimator should assume


class AttitudeEstimate(NamedTuple):
    """Attitude and body rates as estimated (or, when `source == "truth"`, copied from the plant)."""

    t_s: float  # s
    quat_wb: np.ndarray  # (4,) w,x,y,z, body -> world
    euler_rad: np.ndarray  # rad, (3,) roll, pitch, yaw
    omega_b: np.ndarray  # rad/s, (3,) bias-corrected body rates
    accel_up_mps2: float  # m/s^2, world vertical acceleration (specific force rotated to world, minus g)
    source: str  # "ahrs" or "truth"


class AltitudeEstimate(NamedTuple):
    """Height estimate with its uncertainty, the active height source and each sensor's health."""

    t_s: float  # s
    z_m: float  # m, world z of the body origin
    vz_mps: float  # m/s, world vertical speed
    az_mps2: float  # m/s^2, world vertical acceleration
    z_std_m: float  # m, 1-sigma
    vz_std_mps: float  # m/s, 1-sigma
    source: HeightSource  # active height reference
    health: Mapping[str, bool] = MappingProxyType({})  # sensor name -> healthy (not declared faulty)


class HorizontalEstimate(NamedTuple):
    """Horizontal position and velocity estimate, world frame."""

    t_s: float  # s
    pos_xy_m: np.ndarray  # m, (2,)
    vel_xy_mps: np.ndarray  # m/s, (2,)
    pos_std_m: float  # m, 1-sigma (larger of the two axes)
    gnss_use: str = "none"  # the newest GNSS sample: "fused", "rejected" (gate), "spoofed" (held out), "none"
