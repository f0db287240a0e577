"""What the agent observes: the onboard stack's estimates and setpoints, optionally its raw samples and health.

The observation is one float64 vector in physical units; `names` says what each entry is. It is built from
what the flight computer has (the navigation stage's estimates on the bus, guidance's setpoints, and, on
request, the newest sensor samples as delivered after interference and the closing estimator's sensor
health), never from the plant. `privileged=True` appends the true state for asymmetric critics: those
entries are named `true_*` and the environment records the option in every info and result.
"""

from __future__ import annotations

import numpy as np

from uavctl.estimation.fdi import ISOLATED
from uavctl.flight import Flight
from uavctl.messages import FIX_CODES, Measurements
from uavctl.sensors import SensorSuite

ESTIMATE_NAMES = (
    "est_roll_rad", "est_pitch_rad", "est_yaw_rad",  # AHRS attitude (ZYX Euler)
    "est_p_rad_s", "est_q_rad_s", "est_r_rad_s",  # AHRS bias-corrected body rates, FLU
    "est_z_m", "est_vz_m_s", "est_z_std_m",  # the closing altitude estimator
    "est_x_m", "est_y_m", "est_vx_m_s", "est_vy_m_s",  # the horizontal estimator, world
)  # fmt: skip
SETPOINT_NAMES = ("sp_roll_rad", "sp_pitch_rad", "sp_yaw_rad", "sp_z_m", "sp_x_m", "sp_y_m")
RAW_NAMES = (
    "imu_ax_m_s2", "imu_ay_m_s2", "imu_az_m_s2", "imu_gx_rad_s", "imu_gy_rad_s", "imu_gz_rad_s", "imu_age_s",
    "baro_z_m", "baro_age_s",
    "gnss_x_m", "gnss_y_m", "gnss_z_m", "gnss_fix", "gnss_age_s",
)  # fmt: skip
TRUTH_NAMES = (
    "true_x_m", "true_y_m", "true_z_m", "true_vx_m_s", "true_vy_m_s", "true_vz_m_s",
    "true_roll_rad", "true_pitch_rad", "true_yaw_rad", "true_p_rad_s", "true_q_rad_s", "true_r_rad_s",
)  # fmt: skip
NEVER_S = 1e3  # the age of a sample that has not arrived yet, s


class SampleTap:
    """The flight's SensorSuite with a memory of the newest IMU, barometer and GNSS samples it delivered.

    Wraps the suite's `poll` (the flight's sensing step), so it sees exactly what navigation is handed.
    Used only when raw samples are observed: the default path polls the suite directly.
    """

    def __init__(self, suite: SensorSuite) -> None:
        self._suite = suite
        self.tick_divisor = suite.tick_divisor
        self.imu = self.baro = self.gnss = None

    def poll(self, k: int) -> Measurements:
        meas = self._suite.poll(k)
        if meas.imu is not None:
            self.imu = meas.imu
        if meas.baro is not None:
            self.baro = meas.baro
        if meas.gnss is not None:
            self.gnss = meas.gnss
        return meas

    def windows(self) -> list[tuple[str, str, float, float]]:
        return self._suite.windows()


def observation_names(raw_sensors: bool, health_names: tuple[str, ...], privileged: bool) -> tuple[str, ...]:
    """The name of each observation entry, in order."""
    names = ESTIMATE_NAMES + SETPOINT_NAMES
    if raw_sensors:
        names += RAW_NAMES
    names += tuple(f"healthy_{n}" for n in health_names)
    if privileged:
        names += TRUTH_NAMES
    return names


def observe(flight: Flight, tap: SampleTap | None, health: bool, privileged: bool) -> np.ndarray:
    """The observation now (between two `advance` calls), float64, non-finite entries as 0."""
    bus = flight.bus
    att, alt, hor = bus.att, bus.alt, bus.hor
    reference = flight.guidance.reference  # guidance's own attitude setpoint, also while an agent overrides it
    values = [
        *att.euler_rad.tolist(),
        *att.omega_b.tolist(),
        alt.z_m,
        alt.vz_mps,
        alt.z_std_m,
        *hor.pos_xy_m.tolist(),
        *hor.vel_xy_mps.tolist(),
        *reference.tolist(),
        bus.z_sp,
        *bus.sp_xy.tolist(),
    ]
    if tap is not None:
        t = flight.t_s
        imu, baro, gnss = tap.imu, tap.baro, tap.gnss
        values += [0.0] * 6 + [NEVER_S] if imu is None else [*imu.accel_b.tolist(), *imu.gyro_b.tolist(), t - imu.t_s]
        values += [0.0, NEVER_S] if baro is None else [baro.height_m, t - baro.t_s]
        values += [0.0] * 4 + [NEVER_S] if gnss is None else [*gnss.pos_w.tolist(), FIX_CODES[gnss.fix], t - gnss.t_s]
    if health:
        values += [float(h != ISOLATED) for h in flight.navigation.health_row()]  # 1: not isolated by the EKF
    if privileged:
        truth = flight.plant.truth()
        for part in (truth.pos_w, truth.vel_w, truth.euler_rad, truth.omega_b):
            values += part.tolist()
    obs = np.array(values, dtype=float)
    if not np.isfinite(obs).all():  # only a diverged flight's last step; a Box observation must be finite
        obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
    return obs
