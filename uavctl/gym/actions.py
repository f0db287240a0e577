"""The agent's control level: what an action is, its Box space in physical units, and how it enters the flight.

    torque    body torques (3,), N·m, FLU          -> the mixer (the height loop still sets the collective)
    rate      body-rate setpoints (3,), rad/s      -> the cascade PID's rate loop -> the mixer (height loop as above)
    attitude  roll, pitch, yaw (rad), collective N -> the flight's attitude controller -> the mixer

Every level keeps the built-in loops below it and replaces those above. The limits are the vehicle's: the
torque limits every built-in attitude controller is held to (`controller.pid.torque_max_*`, about the
rotors' authority near hover), the rate loop's setpoint limits, the scenario format's ±45° tilt and
[0, 4·T_max] of collective thrust. An action is clipped into its space, as the mixer saturates anyway.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from uavctl.control.attitude import INERTIA, PidAttitude
from uavctl.control.gains import PidAttitudeGains
from uavctl.control.pid import pid_step
from uavctl.flight import Flight
from uavctl.messages import AttitudeEstimate

ACTION_LEVELS: tuple[str, ...] = ("torque", "rate", "attitude")
MAX_TILT_RAD = math.radians(45.0)  # the scenario format's limit on roll and pitch setpoints

ACTION_NAMES = {
    "torque": ("torque_x_nm", "torque_y_nm", "torque_z_nm"),
    "rate": ("rate_p_rad_s", "rate_q_rad_s", "rate_r_rad_s"),
    "attitude": ("roll_rad", "pitch_rad", "yaw_rad", "collective_n"),
}


def action_bounds(level: str, gains: PidAttitudeGains, max_collective_n: float) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the action at `level`, physical units (ACTION_NAMES)."""
    if level == "torque":
        high = np.array([gains.torque_max_rp_nm, gains.torque_max_rp_nm, gains.torque_max_yaw_nm])
        return -high, high
    if level == "rate":
        high = np.array([gains.rate_limit_rp_rps, gains.rate_limit_rp_rps, gains.rate_limit_yaw_rps])
        return -high, high
    if level == "attitude":
        low = np.array([-MAX_TILT_RAD, -MAX_TILT_RAD, -math.pi, 0.0])
        high = np.array([MAX_TILT_RAD, MAX_TILT_RAD, math.pi, max_collective_n])
        return low, high
    raise ValueError(f"action level {level!r}: allowed are {', '.join(ACTION_LEVELS)}")


def action_space(level: str, gains: PidAttitudeGains, max_collective_n: float) -> spaces.Box:
    low, high = action_bounds(level, gains, max_collective_n)
    return spaces.Box(low, high, dtype=np.float64)


class HeldTorque:
    """An attitude controller that returns the agent's last torque action (the torque level)."""

    def __init__(self) -> None:
        self.torque = np.zeros(3)

    def hold(self, torque_b: np.ndarray) -> None:
        self.torque = np.array(torque_b, dtype=float)

    def update(self, setpoint_rad: np.ndarray, att: AttitudeEstimate) -> np.ndarray:
        return self.torque.copy()

    def reset(self) -> None:
        self.torque = np.zeros(3)


class RateLoop:
    """The cascade PID's rate loop alone (PidAttitude's rate PIDs) on the agent's body-rate setpoints (the rate level).

    torque_i = I_i · PID_i(rate_sp_i − ω̂_i): the same rows and kernel as PidAttitude's inner loop, so the agent
    replaces only the angle loop above it.
    """

    def __init__(self, gains: PidAttitudeGains, dt_s: float, inertia_b: np.ndarray) -> None:
        cascade = PidAttitude(gains, dt_s, inertia_b)
        self.rate, self.state = cascade.rate, cascade.state
        self.inertia = cascade.axes[:, INERTIA].tolist()
        self.rate_sp = [0.0, 0.0, 0.0]

    def hold(self, rate_sp: np.ndarray) -> None:
        self.rate_sp = [float(x) for x in rate_sp]

    def update(self, setpoint_rad: np.ndarray, att: AttitudeEstimate) -> np.ndarray:
        omega = att.omega_b.tolist()
        return np.array(
            [
                self.inertia[i] * pid_step(self.rate[i], self.state[i], self.rate_sp[i], omega[i], 0)
                for i in range(3)
            ]
        )

    def reset(self) -> None:
        self.state[:] = 0.0
        self.rate_sp = [0.0, 0.0, 0.0]


class ActionInput:
    """Puts the agent's actions into a begun flight at one control level."""

    def __init__(self, level: str, flight: Flight) -> None:
        self.level = level
        self.flight = flight
        scn = flight.scn
        if level == "torque":
            self.inner: HeldTorque | RateLoop | None = HeldTorque()
        elif level == "rate":
            self.inner = RateLoop(scn.controller.pid, 1.0 / scn.rates_hz.attitude, flight.plant.inertia_b)
        elif level == "attitude":
            self.inner = None  # the flight's own attitude controller stays
        else:
            raise ValueError(f"action level {level!r}: allowed are {', '.join(ACTION_LEVELS)}")
        if self.inner is not None:
            flight.set_attitude_controller(self.inner)

    def apply(self, action: np.ndarray) -> None:
        """Hold `action` (already clipped into the space) from the next tick on."""
        if self.inner is not None:
            self.inner.hold(action)
        else:
            self.flight.hold_attitude_setpoint(action[:3])
            self.flight.hold_collective(float(action[3]))
