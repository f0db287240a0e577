"""Attitude controllers behind one protocol, and their registration (uavctl.registry).

Every controller maps roll/pitch/yaw setpoints (rad) and the attitude *estimate* to body torques
(N·m, FLU) at the attitude rate; none of them sees the true state. Here: the cascade PID baseline
(PX4 mc_att_control structure); the ADRC controllers live in `adrc.py`. The built-ins register as a
plug-in does (in uavctl/registry.py; docs/plugins.md): constructed with the keywords dt_s, inertia_kg_m2,
mass_kg, params.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple, Protocol

import numpy as np

from uavctl.control.gains import AdrcGains, LinearAdrcGains, PidAttitudeGains
from uavctl.control.pid import Pid, pid_step
from uavctl.jit import kernel, wrap_pi
from uavctl.messages import AttitudeEstimate
from uavctl.registry import ATTITUDE_CONTROLLERS, settings


class AttitudeController(Protocol):
    """What the flight loop calls at the attitude rate.

    Constructed with keyword arguments dt_s (s, its period), inertia_kg_m2 ((3,) diagonal), mass_kg and
    params (the scenario's settings for it; {} if none). Observer-based controllers may also have
    `applied(torque_b)`, the optional part of the protocol (uavctl.stages.control.AppliedTorqueObserver).
    A plug-in may instead serve n vehicles in one call (`vectorized = True`, `update_many` on
    `AttitudeEstimates`; docs/plugins.md); a flight then flies one row of it (uavctl.plugins.VectorRow).
    """

    def update(self, setpoint_rad: np.ndarray, att: AttitudeEstimate) -> np.ndarray:
        """Roll, pitch, yaw setpoints (rad) -> body torque (3,), N·m."""
        ...

    def reset(self) -> None:
        """Forget all state."""
        ...


class AttitudeEstimates(NamedTuple):
    """The attitude estimates of n vehicles as (n, ...) arrays (row j: vehicle j of the call), the input of a
    vectorized controller's `update_many` (docs/plugins.md). The fields of `AttitudeEstimate`, stacked."""

    t_s: np.ndarray  # (n,) s
    quat_wb: np.ndarray  # (n, 4) w, x, y, z, body -> world
    euler_rad: np.ndarray  # (n, 3) rad, roll, pitch, yaw
    omega_b: np.ndarray  # (n, 3) rad/s, bias-corrected body rates
    accel_up_mps2: np.ndarray  # (n,) m/s^2, world vertical acceleration

    @classmethod
    def stack(cls, atts: Sequence[AttitudeEstimate]) -> AttitudeEstimates:
        """The estimates `atts` as rows (fresh arrays: the controller may keep or change them)."""
        return cls(
            np.array([a.t_s for a in atts], dtype=float),
            np.array([a.quat_wb for a in atts], dtype=float),
            np.array([a.euler_rad for a in atts], dtype=float),
            np.array([a.omega_b for a in atts], dtype=float),
            np.array([a.accel_up_mps2 for a in atts], dtype=float),
        )


# Columns of PidAttitude's (3, 3) axis rows: the angle gain, the body-rate limit and the inertia.
ANGLE_P, RATE_MAX, INERTIA = range(3)


@kernel
def _clamp(x: float, lo: float, hi: float) -> float:
    """min(max(x, lo), hi) as Python's builtins evaluate it."""
    x = lo if lo > x else x
    return hi if hi < x else x


@kernel
def _cascade(
    axes: np.ndarray,
    rate: np.ndarray,
    state: np.ndarray,
    setpoint: np.ndarray,
    euler: np.ndarray,
    omega: np.ndarray,
    out: np.ndarray,
) -> None:
    """PidAttitude.update: out = body torques (N·m); rate and state are the rate PIDs' rows (pid.py)."""
    roll, pitch, yaw = euler[0], euler[1], euler[2]
    droll = axes[0, ANGLE_P] * (setpoint[0] - roll)
    dpitch = axes[1, ANGLE_P] * (setpoint[1] - pitch)
    dyaw = axes[2, ANGLE_P] * wrap_pi(setpoint[2] - yaw)
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    # Euler-angle rates -> body rates: p = φ̇ − sinθ·ψ̇, q = cosφ·θ̇ + sinφ·cosθ·ψ̇, r = −sinφ·θ̇ + cosφ·cosθ·ψ̇.
    m, my = axes[0, RATE_MAX], axes[2, RATE_MAX]
    rate_sp = (
        _clamp(droll - sp * dyaw, -m, m),
        _clamp(cr * dpitch + sr * cp * dyaw, -m, m),
        _clamp(-sr * dpitch + cr * cp * dyaw, -my, my),
    )
    for i in range(3):
        out[i] = axes[i, INERTIA] * pid_step(rate[i], state[i], rate_sp[i], omega[i], 0)


class PidAttitude:
    """Cascade PID: angle P -> body-rate setpoint -> rate PID (on the estimated body rates) -> torque.

    The angle errors (yaw wrapped to (−π, π]) times the angle gains are Euler-angle rates; they are
    mapped to body rates with the ZYX kinematics p = φ̇ − sinθ·ψ̇, q = cosφ·θ̇ + sinφ·cosθ·ψ̇,
    r = −sinφ·θ̇ + cosφ·cosθ·ψ̇, then limited. The rate PIDs work in angular acceleration (derivative
    on the measured rate, clamping anti-windup at the torque limit / I) and are scaled by I.

    One kernel call per update; the rate PIDs are `Pid`s, run on their rows (`rate`, `state`).
    """

    def __init__(
        self,
        params: PidAttitudeGains | Mapping | None,
        dt_s: float,
        inertia_kg_m2: np.ndarray,
        mass_kg: float | None = None,
        **kwargs: object,
    ) -> None:
        """The plug-in contract's keywords (docs/plugins.md); `params` is the gains (or a mapping of them)."""
        gains = settings(PidAttitudeGains, params, "PidAttitude")
        self.inertia = np.asarray(inertia_kg_m2, dtype=float).tolist()
        torque_max = (gains.torque_max_rp_nm, gains.torque_max_rp_nm, gains.torque_max_yaw_nm)
        rate_gains = (gains.rate_rp, gains.rate_rp, gains.rate_yaw)
        angle_p = (gains.angle_p_rp, gains.angle_p_rp, gains.angle_p_yaw)
        rate_max = (gains.rate_limit_rp_rps, gains.rate_limit_rp_rps, gains.rate_limit_yaw_rps)
        pids = [
            Pid.from_gains(g, dt_s, -t / inertia, t / inertia)  # angular acceleration, limited at torque_max / I
            for g, t, inertia in zip(rate_gains, torque_max, self.inertia, strict=True)
        ]
        self.axes = np.array(list(zip(angle_p, rate_max, self.inertia, strict=True)), dtype=float)
        self.rate = np.array([pid.params for pid in pids])
        self.state = np.array([pid.state for pid in pids])

    def reset(self) -> None:
        """Clear the rate loops' integrals and derivative memories."""
        self.state[:] = 0.0

    def update(self, setpoint_rad: np.ndarray, att: AttitudeEstimate) -> np.ndarray:
        """Roll, pitch, yaw setpoints (rad) and the attitude estimate -> body torque (3,), N·m."""
        out = np.empty(3)
        _cascade(self.axes, self.rate, self.state, setpoint_rad, att.euler_rad, att.omega_b, out)
        return out




def make_attitude_controller(
    kind: str,
    gains: AdrcGains | LinearAdrcGains | PidAttitudeGains | Mapping | None,
    dt_s: float,
    inertia_b: np.ndarray,
    mass_kg: float = math.nan,
) -> AttitudeController:
    """The registered attitude controller `kind` with these gains (uavctl.plugins adds the dry-call check)."""
    cls = ATTITUDE_CONTROLLERS.get(kind)
    return cls(dt_s=dt_s, inertia_kg_m2=inertia_b, mass_kg=mass_kg, params=gains)
