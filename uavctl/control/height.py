"""Height control: the paper's three-loop cascade (section IV.B, Fig. 3) in ArduPilot's AC_PosControl
z structure: height PD -> vertical-speed PI -> vertical-acceleration PID -> collective thrust.

The commanded acceleration is fed forward and the acceleration loop corrects it from the measured
vertical acceleration (the estimator's az), so a wrong hover thrust or a payload is absorbed by the
inner integrators: in steady state the acceleration loop's integral needs az_sp = 0, which the
outer P loops only give at zero speed and height error, so it alone removes the steady-state error.
Thrust = m·(g + a_cmd)/(cosφ·cosθ) (eq. 9, z row, solved for the thrust), with the tilt
compensation capped at a maximum tilt, then limited. Runs at the height rate (100 Hz).

The three loops are `Pid`s (uavctl/control/pid.py); the cascade runs them, their constants and states
as rows of two arrays, in one kernel call.
"""

from __future__ import annotations

import math

import numpy as np

from uavctl.control.gains import HeightGains
from uavctl.control.pid import D_STATE, DT, HAS_LAST, I_LIMIT, INTEGRAL, KP, Pid, pid_step
from uavctl.jit import kernel
from uavctl.messages import AltitudeEstimate

# ArduPilot AC_PosControl's POSCONTROL_VIBE_COMP_P_GAIN and _I_GAIN: without a measured az the speed loop's
# command reaches the thrust at a quarter of its gain (the speed estimate then comes from the height sources
# alone and lags; at full gain the loop rings between the thrust limits).
_VIBE_P = 0.25
_VIBE_I = 0.125


@kernel
def _cascade(
    params: np.ndarray,
    state: np.ndarray,
    limits: np.ndarray,
    z_sp: float,
    z: float,
    vz: float,
    az: float,
    roll: float,
    pitch: float,
    saturated: int,
    az_valid: bool,
) -> tuple[float, int]:
    """The three loops and the thrust; returns (thrust, saturated: +1 / −1 at the upper / lower limit).

    limits = [m, g, az_min, az_max, cos_min, thrust_min, thrust_max]; `min`/`max` are written out as
    Python's builtins evaluate them (max(a, b) is b only if b > a). `az_valid` False: the acceleration loop
    is bypassed (`HeightController.update`).
    """
    mass, g, az_min, az_max, cos_min, thrust_min, thrust_max = limits
    vz_sp = pid_step(params[0], state[0], z_sp, z, 0)
    az_sp = pid_step(params[1], state[1], vz_sp, vz, saturated)
    if az_valid:
        a_cmd = az_sp + pid_step(params[2], state[2], az_sp, az, saturated)
    else:
        # ArduPilot's get_throttle_with_vibration_override: a_cmd = P_vibe·az_sp + I, where the acceleration
        # loop's integral I (the hover-thrust correction) now integrates the speed error,
        # I += Δt·I_vibe·kp_vel·(vz_sp − vz), unless the thrust is at a limit that way; the derivative restarts
        # on the next valid az.
        acc, e = params[2], vz_sp - vz
        if not ((e > 0.0 and saturated > 0) or (e < 0.0 and saturated < 0)):
            lim = acc[I_LIMIT]
            i = state[2, INTEGRAL] + acc[DT] * _VIBE_I * params[1, KP] * e
            state[2, INTEGRAL] = lim if i > lim else (-lim if i < -lim else i)
        a_cmd = _VIBE_P * az_sp + state[2, INTEGRAL]
        state[2, D_STATE], state[2, HAS_LAST] = 0.0, 0.0
    a_cmd = az_min if az_min > a_cmd else a_cmd
    a_cmd = az_max if az_max < a_cmd else a_cmd
    tilt = math.cos(roll) * math.cos(pitch)
    tilt = cos_min if cos_min > tilt else tilt
    thrust = mass * (g + a_cmd) / tilt
    if thrust >= thrust_max:
        return thrust_max, 1
    if thrust <= thrust_min:
        return thrust_min, -1
    return thrust, 0


class HeightController:
    """Collective thrust (N) from a height setpoint and the altitude estimate."""

    def __init__(self, gains: HeightGains, dt_s: float, mass_kg: float, g: float = 9.81) -> None:
        if mass_kg <= 0.0 or g <= 0.0:
            raise ValueError(f"mass_kg and g must be positive, got {mass_kg}, {g}")
        self.mass = mass_kg
        span = gains.az_max_mps2 - gains.az_min_mps2
        loops = (
            Pid.from_gains(gains.pos, dt_s, -gains.vz_max_down_mps, gains.vz_max_up_mps),
            Pid.from_gains(gains.vel, dt_s, gains.az_min_mps2, gains.az_max_mps2),
            Pid.from_gains(gains.acc, dt_s, -span, span),
        )
        # Rows: the height, vertical-speed and acceleration loops.
        self.params = np.array([pid.params for pid in loops])
        self.state = np.array([pid.state for pid in loops])
        # mass, g, the commanded acceleration's range (never less than zero thrust: az >= −g), the tilt
        # compensation's cos limit and the thrust range, in the kernel's order
        self._limits = np.array([
            mass_kg, g, -g, gains.az_max_mps2, math.cos(gains.tilt_comp_max_rad), gains.thrust_min_n,
            gains.thrust_max_n,
        ])
        self.saturated = 0  # +1 / −1 when the last thrust hit its upper / lower limit

    @property
    def integrals(self) -> tuple[float, float, float]:
        """The integral terms of the height, vertical-speed and acceleration loops (output units)."""
        return tuple(self.state[:, INTEGRAL].tolist())

    def reset(self) -> None:
        """Clear the three loops."""
        self.state[:] = 0.0
        self.saturated = 0

    def update(self, z_sp_m: float, est: AltitudeEstimate, roll_rad: float, pitch_rad: float) -> float:
        """Height setpoint (m), altitude estimate and estimated roll, pitch (rad) -> collective (N).

        While the estimate says its vertical acceleration is not measured (`health["accel"]` False: the EKF
        isolated the accelerometer, or the IMU gave no data), the acceleration loop is bypassed, as
        ArduPilot's AC_PosControl does in its vibration-compensation mode (feeding back a frozen or wrong az
        would wind its integral to a limit): the commanded acceleration is _VIBE_P times the vertical-speed
        loop's output plus the acceleration loop's integral, which then integrates the speed error.
        """
        thrust, self.saturated = _cascade(
            self.params,
            self.state,
            self._limits,
            z_sp_m,
            est.z_m,
            est.vz_mps,
            est.az_mps2,
            roll_rad,
            pitch_rad,
            self.saturated,
            est.health.get("accel", True),
        )
        return thrust
