"""Attitude controllers behind one protocol, and the factory the flight loop uses.

Every controller maps roll/pitch/yaw setpoints (rad) and the attitude *estimate* to body torques
(N·m, FLU) at the attitude rate; none of them sees the true state. Here: the cascade PID baseline
(PX4 mc_att_control structure); the ADRC controllers live in `adrc.py`.
"""

from __future__ import annotations

import math
from typing import Literal, Protocol

import numpy as np

from uavctl.control.adrc import AdrcAttitude, LinearAdrcAttitude
from uavctl.control.gains import AdrcGains, LinearAdrcGains, PidAttitudeGains
from uavctl.control.pid import Pid
from uavctl.messages import AttitudeEstimate
from uavctl.rotations import wrap_pi

AttitudeKind = Literal["adrc", "ladrc", "pid"]


class AttitudeController(Protocol):
    """What the flight loop calls at the attitude rate."""

    def update(self, setpoint_rad: np.ndarray, att: AttitudeEstimate) -> np.ndarray:
        """Roll, pitch, yaw setpoints (rad) -> body torque (3,), N·m."""
        ...

    def reset(self) -> None:
        """Forget all state."""
        ...


class PidAttitude:
    """Cascade PID: angle P -> body-rate setpoint -> rate PID (on the estimated body rates) -> torque.

    The angle errors (yaw wrapped to (−π, π]) times the angle gains are Euler-angle rates; they are
    mapped to body rates with the ZYX kinematics p = φ̇ − sinθ·ψ̇, q = cosφ·θ̇ + sinφ·cosθ·ψ̇,
    r = −sinφ·θ̇ + cosφ·cosθ·ψ̇, then limited. The rate PIDs work in angular acceleration (derivative
    on the measured rate, clamping anti-windup at the torque limit / I) and are scaled by I.
    """

    def __init__(self, gains: PidAttitudeGains, dt_s: float, inertia_b: np.ndarray) -> None:
        self.inertia = np.asarray(inertia_b, dtype=float).tolist()
        self.kp_rp = gains.angle_p_rp
        self.kp_yaw = gains.angle_p_yaw
        self.rate_max_rp = gains.rate_limit_rp_rps
        self.rate_max_yaw = gains.rate_limit_yaw_rps
        torque_max = (gains.torque_max_rp_nm, gains.torque_max_rp_nm, gains.torque_max_yaw_nm)
        rate_gains = (gains.rate_rp, gains.rate_rp, gains.rate_yaw)
        self.rate_pids = tuple(
            Pid.from_gains(g, dt_s, -t / i, t / i) for g, t, i in zip(rate_gains, torque_max, self.inertia, strict=True)
        )

    def reset(self) -> None:
        """Clear the rate loops' integrals and derivative memories."""
        for pid in self.rate_pids:
            pid.reset()

    def update(self, setpoint_rad: np.ndarray, att: AttitudeEstimate) -> np.ndarray:
        """Roll, pitch, yaw setpoints (rad) and the attitude estimate -> body torque (3,), N·m."""
        s0, s1, s2 = setpoint_rad.tolist()
        roll, pitch, yaw = att.euler_rad.tolist()
        p, q, r = att.omega_b.tolist()
        droll = self.kp_rp * (s0 - roll)
        dpitch = self.kp_rp * (s1 - pitch)
        dyaw = self.kp_yaw * wrap_pi(s2 - yaw)
        sr, cr = math.sin(roll), math.cos(roll)
        sp, cp = math.sin(pitch), math.cos(pitch)
        m, my = self.rate_max_rp, self.rate_max_yaw
        p_sp = min(max(droll - sp * dyaw, -m), m)
        q_sp = min(max(cr * dpitch + sr * cp * dyaw, -m), m)
        r_sp = min(max(-sr * dpitch + cr * cp * dyaw, -my), my)
        pid0, pid1, pid2 = self.rate_pids
        i0, i1, i2 = self.inertia
        return np.array((i0 * pid0.update(p_sp, p), i1 * pid1.update(q_sp, q), i2 * pid2.update(r_sp, r)))


def make_attitude_controller(
    kind: AttitudeKind,
    gains: AdrcGains | LinearAdrcGains | PidAttitudeGains,
    dt_s: float,
    inertia_b: np.ndarray,
) -> AttitudeController:
    """The attitude controller of `kind` ("adrc" Han's ADRC, "ladrc" linear ADRC, "pid" cascade PID)."""
    classes = {
        "adrc": (AdrcAttitude, AdrcGains),
        "ladrc": (LinearAdrcAttitude, LinearAdrcGains),
        "pid": (PidAttitude, PidAttitudeGains),
    }
    if kind not in classes:
        raise ValueError(f"attitude controller kind {kind!r}: allowed are {sorted(classes)}")
    cls, gains_cls = classes[kind]
    if not isinstance(gains, gains_cls):
        raise TypeError(f"attitude controller {kind!r} needs {gains_cls.__name__}, got {type(gains).__name__}")
    return cls(gains, dt_s, inertia_b)
