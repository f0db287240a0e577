"""Height control: the paper's three-loop cascade (section IV.B, Fig. 3) in ArduPilot's AC_PosControl
z structure: height PD -> vertical-speed PI -> vertical-acceleration PID -> collective thrust.

The commanded acceleration is fed forward and the acceleration loop corrects it from the measured
vertical acceleration (the estimator's az), so a wrong hover thrust or a payload is absorbed by the
inner integrators: in steady state the acceleration loop's integral needs az_sp = 0, which the
outer P loops only give at zero speed and height error, so it alone removes the steady-state error.
Thrust = m·(g + a_cmd)/(cosφ·cosθ) (eq. 9, z row, solved for the thrust), with the tilt
compensation capped at a maximum tilt, then limited. Runs at the height rate (100 Hz).
"""

from __future__ import annotations

import math

from uavctl.control.gains import HeightGains
from uavctl.control.pid import Pid
from uavctl.messages import AltitudeEstimate


class HeightController:
    """Collective thrust (N) from a height setpoint and the altitude estimate."""

    def __init__(self, gains: HeightGains, dt_s: float, mass_kg: float, g: float = 9.81) -> None:
        if mass_kg <= 0.0 or g <= 0.0:
            raise ValueError(f"mass_kg and g must be positive, got {mass_kg}, {g}")
        self.mass = mass_kg
        self.g = g
        self.pos = Pid.from_gains(gains.pos, dt_s, -gains.vz_max_down_mps, gains.vz_max_up_mps)
        self.vel = Pid.from_gains(gains.vel, dt_s, gains.az_min_mps2, gains.az_max_mps2)
        span = gains.az_max_mps2 - gains.az_min_mps2
        self.acc = Pid.from_gains(gains.acc, dt_s, -span, span)
        self.az_min = -g  # m/s², never command less than zero thrust
        self.az_max = gains.az_max_mps2
        self.thrust_min = gains.thrust_min_n
        self.thrust_max = gains.thrust_max_n
        self.cos_min = math.cos(gains.tilt_comp_max_rad)
        self.saturated = 0  # +1 / −1 when the last thrust hit its upper / lower limit

    def reset(self) -> None:
        """Clear the three loops."""
        self.pos.reset()
        self.vel.reset()
        self.acc.reset()
        self.saturated = 0

    def update(self, z_sp_m: float, est: AltitudeEstimate, roll_rad: float, pitch_rad: float) -> float:
        """Height setpoint (m), altitude estimate and estimated roll, pitch (rad) -> collective (N)."""
        sat = self.saturated
        vz_sp = self.pos.update(z_sp_m, est.z_m)
        az_sp = self.vel.update(vz_sp, est.vz_mps, sat)
        a_cmd = az_sp + self.acc.update(az_sp, est.az_mps2, sat)
        a_cmd = min(max(a_cmd, self.az_min), self.az_max)
        tilt = max(math.cos(roll_rad) * math.cos(pitch_rad), self.cos_min)
        thrust = self.mass * (self.g + a_cmd) / tilt
        if thrust >= self.thrust_max:
            self.saturated = 1
            return self.thrust_max
        if thrust <= self.thrust_min:
            self.saturated = -1
            return self.thrust_min
        self.saturated = 0
        return thrust
