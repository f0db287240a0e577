"""A discrete PID loop: derivative on the measurement, low-passed; output limits; clamping anti-windup.

Paper eq. 27 (with its errata: e(k) is the error, Kp, Ki, Kd the P, I, D gains) is
u(k) = Kp·e(k) + Ki·Σe(n) + Kd·(e(k) − e(k−1)). Here the gains are continuous-time (Ki·Σe·dt,
Kd·Δ/dt) so they do not change with the loop rate, and the derivative acts on −measurement rather
than on the error, so a setpoint step gives no derivative kick (PX4 and ArduPilot do the same).
"""

from __future__ import annotations

import math

from uavctl.control.gains import PidGains


class Pid:
    """PID on scalars; `update` is called once per period dt_s.

    Anti-windup by clamping (conditional integration): the integral does not grow while the output
    is at a limit in the direction the error pushes, nor while the caller reports that a later stage
    saturates that way; it is also bounded by i_limit.
    """

    __slots__ = (
        "d_alpha",
        "d_state",
        "dt",
        "i_limit",
        "integral",
        "kd",
        "ki",
        "kp",
        "last_meas",
        "out_max",
        "out_min",
    )

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        dt_s: float,
        out_min: float = -math.inf,
        out_max: float = math.inf,
        d_cutoff_hz: float | None = None,
        i_limit: float | None = None,
    ) -> None:
        if dt_s <= 0.0 or out_min >= out_max:
            raise ValueError(f"need dt_s > 0 and out_min < out_max, got {dt_s}, {out_min}, {out_max}")
        self.kp, self.ki, self.kd, self.dt = kp, ki, kd, dt_s
        self.out_min, self.out_max = out_min, out_max
        # Exact discretization of the first-order low-pass 1/(τs + 1), τ = 1/(2π·fc).
        self.d_alpha = 1.0 if d_cutoff_hz is None else 1.0 - math.exp(-2.0 * math.pi * d_cutoff_hz * dt_s)
        self.i_limit = math.inf if i_limit is None else i_limit
        self.integral = 0.0
        self.d_state = 0.0
        self.last_meas: float | None = None

    @classmethod
    def from_gains(cls, gains: PidGains, dt_s: float, out_min: float = -math.inf, out_max: float = math.inf) -> Pid:
        """A PID with the gains of a PidGains block."""
        return cls(gains.kp, gains.ki, gains.kd, dt_s, out_min, out_max, gains.d_cutoff_hz, gains.i_limit)

    def reset(self, integral: float = 0.0) -> None:
        """Clear the derivative memory and set the integral term (output units)."""
        self.integral = integral
        self.d_state = 0.0
        self.last_meas = None

    def update(self, setpoint: float, measurement: float, saturated: int = 0) -> float:
        """The limited output for this period.

        saturated: +1 (or −1) if a later stage is at its upper (lower) limit, so a positive (negative)
        error must not wind the integral up further.
        """
        e = setpoint - measurement
        if self.last_meas is not None:
            raw = -(measurement - self.last_meas) / self.dt
            self.d_state += self.d_alpha * (raw - self.d_state)
        self.last_meas = measurement
        pd = self.kp * e + self.kd * self.d_state
        u = pd + self.integral
        blocked = (e > 0.0 and (u >= self.out_max or saturated > 0)) or (
            e < 0.0 and (u <= self.out_min or saturated < 0)
        )
        if not blocked:
            lim = self.i_limit
            i = self.integral + self.ki * e * self.dt
            self.integral = lim if i > lim else (-lim if i < -lim else i)
            u = pd + self.integral
        return self.out_max if u > self.out_max else (self.out_min if u < self.out_min else u)
