"""A discrete PID loop: derivative on the measurement, low-passed; output limits; clamping anti-windup.

Paper eq. 27 (with its errata: e(k) is the error, Kp, Ki, Kd the P, I, D gains) is
u(k) = Kp·e(k) + Ki·Σe(n) + Kd·(e(k) − e(k−1)). Here the gains are continuous-time (Ki·Σe·dt,
Kd·Δ/dt) so they do not change with the loop rate, and the derivative acts on −measurement rather
than on the error, so a setpoint step gives no derivative kick (PX4 and ArduPilot do the same).
"""

from __future__ import annotations

import math

import numpy as np

from uavctl.control.gains import PidGains
from uavctl.jit import kernel

# A PID as float64 rows, so that kernels (the height cascade, the attitude rate loops) run it in place:
# its constants, in this order (`Pid.params`) ...
KP, KI, KD, DT, OUT_MIN, OUT_MAX, D_ALPHA, I_LIMIT = range(8)
# ... and its state (`Pid.state`): the integral (output units), the low-passed derivative, the last
# measurement and whether there is one yet.
INTEGRAL, D_STATE, LAST_MEAS, HAS_LAST = range(4)


@kernel
def pid_step(c: np.ndarray, s: np.ndarray, setpoint: float, measurement: float, saturated: int) -> float:
    """One period of the PID with constants c and state s (updated in place); returns the limited output.

    saturated: +1 (or −1) if a later stage is at its upper (lower) limit, so a positive (negative)
    error must not wind the integral up further.
    """
    e = setpoint - measurement
    if s[HAS_LAST] != 0.0:
        raw = -(measurement - s[LAST_MEAS]) / c[DT]
        s[D_STATE] += c[D_ALPHA] * (raw - s[D_STATE])
    s[LAST_MEAS], s[HAS_LAST] = measurement, 1.0
    pd = c[KP] * e + c[KD] * s[D_STATE]
    u = pd + s[INTEGRAL]
    out_min, out_max = c[OUT_MIN], c[OUT_MAX]
    blocked = (e > 0.0 and (u >= out_max or saturated > 0)) or (e < 0.0 and (u <= out_min or saturated < 0))
    if not blocked:
        lim = c[I_LIMIT]
        i = s[INTEGRAL] + c[KI] * e * c[DT]
        s[INTEGRAL] = lim if i > lim else (-lim if i < -lim else i)
        u = pd + s[INTEGRAL]
    return out_max if u > out_max else (out_min if u < out_min else u)


class Pid:
    """PID on scalars; `update` is called once per period dt_s.

    Anti-windup by clamping (conditional integration): the integral does not grow while the output
    is at a limit in the direction the error pushes, nor while the caller reports that a later stage
    saturates that way; it is also bounded by i_limit.
    """

    __slots__ = ("params", "state")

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
        # Exact discretization of the first-order low-pass 1/(τs + 1), τ = 1/(2π·fc).
        d_alpha = 1.0 if d_cutoff_hz is None else 1.0 - math.exp(-2.0 * math.pi * d_cutoff_hz * dt_s)
        limit = math.inf if i_limit is None else i_limit
        self.params = np.array([kp, ki, kd, dt_s, out_min, out_max, d_alpha, limit], dtype=float)
        self.state = np.zeros(HAS_LAST + 1)

    @classmethod
    def from_gains(cls, gains: PidGains, dt_s: float, out_min: float = -math.inf, out_max: float = math.inf) -> Pid:
        """A PID with the gains of a PidGains block."""
        return cls(gains.kp, gains.ki, gains.kd, dt_s, out_min, out_max, gains.d_cutoff_hz, gains.i_limit)

    @property
    def kp(self) -> float:
        return self.params.item(KP)

    @property
    def ki(self) -> float:
        return self.params.item(KI)

    @property
    def kd(self) -> float:
        return self.params.item(KD)

    @property
    def i_limit(self) -> float:
        return self.params.item(I_LIMIT)

    @property
    def integral(self) -> float:
        """The integral term (output units)."""
        return self.state.item(INTEGRAL)

    def reset(self, integral: float = 0.0) -> None:
        """Clear the derivative memory and set the integral term (output units)."""
        self.state[:] = 0.0
        self.state[INTEGRAL] = integral

    def update(self, setpoint: float, measurement: float, saturated: int = 0) -> float:
        """The limited output for this period (saturated: as `pid_step`)."""
        return float(pid_step(self.params, self.state, setpoint, measurement, saturated))
