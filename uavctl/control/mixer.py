"""Control allocation: collective thrust + body torques -> four rotor thrusts, with prioritised saturation.

The allocation matrix B maps rotor thrusts T (N) to the wrench w = [F, τx, τy, τz] = B·T. It is built from
the model's rotor sites and actuator gears: rotor i pushes gear[:3]·T_i at its site p_i (about the CoM),
so its torque is p_i × gear[:3]·T_i + gear[3:]·T_i (the last term is the yaw reaction torque). Nothing is
typed in by hand, so a "+" and an "X" airframe mix alike.
"""

from __future__ import annotations

import numpy as np

from uavctl.jit import fma, kernel


def allocation_matrix(rotor_pos_b: np.ndarray, rotor_gear: np.ndarray) -> np.ndarray:
    """B (4x4): rows collective (N), roll, pitch, yaw torque (N·m); columns rotors."""
    cols = []
    for p, g in zip(rotor_pos_b, rotor_gear, strict=True):
        force = g[:3]
        torque = np.cross(p, force) + g[3:]
        cols.append([force[2], *torque])
    return np.array(cols).T


# Rows of the mixer's constant (7, 4) array for the kernels: B, then the roll, pitch and yaw columns of B^-1
# (rotor thrusts per unit torque; its collective column is 1/4 for every rotor).
ROLL, PITCH, YAW = 4, 5, 6


@kernel
def _wrench_row(k: np.ndarray, i: int, t: np.ndarray) -> float:
    """Row i of B·T (B: rows 0-3 of k) as fma(B_i3, T3, fma(B_i2, T2, fma(B_i0, T0, B_i1·T1))).

    That is the order and rounding of numpy's `B @ T` here (OpenBLAS dgemv on x86-64), which the
    flights were run with; written out, the result no longer depends on which BLAS kernel loads.
    """
    return fma(k[i, 3], t[3], fma(k[i, 2], t[2], fma(k[i, 0], t[0], k[i, 1] * t[1])))


@kernel
def _unmix(k: np.ndarray, thrusts: np.ndarray, out: np.ndarray) -> None:
    """out = B·T."""
    for i in range(4):
        out[i] = _wrench_row(k, i, thrusts)


@kernel
def _min4(a: float, b: float, c: float, d: float) -> float:
    """min(a, b, c, d) as Python's builtin: the first of equal values (so 0.0 before −0.0)."""
    m = a
    if b < m:
        m = b
    if c < m:
        m = c
    if d < m:
        m = d
    return m


@kernel
def _max4(a: float, b: float, c: float, d: float) -> float:
    """max(a, b, c, d) as Python's builtin: the first of equal values."""
    m = a
    if b > m:
        m = b
    if c > m:
        m = c
    if d > m:
        m = d
    return m


@kernel
def _yaw_room(t: float, y: float, t_max: float, scale: float) -> float:
    """min(scale, the largest fraction of the yaw thrust y that keeps t + y·fraction in [0, t_max])."""
    if y > 0.0 and t + y > t_max:
        lim = (t_max - t) / y
        return lim if lim < scale else scale
    if y < 0.0 and t + y < 0.0:
        lim = -t / y
        return lim if lim < scale else scale
    return scale


@kernel
def _mix(k: np.ndarray, t_max: float, collective: float, torque: np.ndarray, out: np.ndarray) -> None:
    """Rotor thrusts (N) into out for the collective and torques, saturated in priority order."""
    tx, ty, tz = torque[0], torque[1], torque[2]
    r0, r1, r2, r3 = k[ROLL, 0], k[ROLL, 1], k[ROLL, 2], k[ROLL, 3]
    p0, p1, p2, p3 = k[PITCH, 0], k[PITCH, 1], k[PITCH, 2], k[PITCH, 3]
    y0, y1, y2, y3 = k[YAW, 0] * tz, k[YAW, 1] * tz, k[YAW, 2] * tz, k[YAW, 3] * tz
    # Roll/pitch part of each rotor's thrust, scaled down only if its spread exceeds the range.
    t0, t1, t2, t3 = r0 * tx + p0 * ty, r1 * tx + p1 * ty, r2 * tx + p2 * ty, r3 * tx + p3 * ty
    c = collective / 4.0
    # The exact allocation B^-1·w when it fits: no priority is needed.
    f0, f1, f2, f3 = t0 + c + y0, t1 + c + y1, t2 + c + y2, t3 + c + y3
    if _min4(f0, f1, f2, f3) >= 0.0 and _max4(f0, f1, f2, f3) <= t_max:
        out[0], out[1], out[2], out[3] = f0, f1, f2, f3
        return
    lo_rp, hi_rp = _min4(t0, t1, t2, t3), _max4(t0, t1, t2, t3)
    spread = hi_rp - lo_rp
    if spread > t_max:
        f = t_max / spread
        t0, t1, t2, t3 = t0 * f, t1 * f, t2 * f, t3 * f
        lo_rp, hi_rp = lo_rp * f, hi_rp * f
    # The collective share, shifted so no rotor leaves [0, t_max]: min(max(c, −lo), t_max − hi).
    per_rotor = -lo_rp if -lo_rp > c else c
    per_rotor = t_max - hi_rp if t_max - hi_rp < per_rotor else per_rotor
    t0, t1, t2, t3 = t0 + per_rotor, t1 + per_rotor, t2 + per_rotor, t3 + per_rotor
    # Yaw gets the largest fraction `scale` of its thrusts that keeps every rotor in range.
    scale = _yaw_room(t3, y3, t_max, _yaw_room(t2, y2, t_max, _yaw_room(t1, y1, t_max, _yaw_room(t0, y0, t_max, 1.0))))
    scale = 0.0 if scale < 0.0 else scale
    out[0], out[1], out[2], out[3] = t0 + scale * y0, t1 + scale * y1, t2 + scale * y2, t3 + scale * y3


@kernel
def _mix_with_applied(
    k: np.ndarray, t_max: float, collective: float, torque: np.ndarray, out: np.ndarray, applied: np.ndarray
) -> None:
    """_mix into out, then the torque those thrusts produce (rows 1-3 of _unmix) into applied."""
    _mix(k, t_max, collective, torque, out)
    for i in range(1, 4):
        applied[i - 1] = _wrench_row(k, i, out)


class Mixer:
    """Turns (collective, torque) into rotor thrusts in [0, max_thrust].

    On saturation, roll/pitch authority is kept first, then collective thrust, then yaw (as PX4's
    multirotor mixer): roll/pitch are scaled down only if their spread alone exceeds the thrust range;
    the collective is shifted to fit what is left; yaw gets the remaining headroom. Four rotors.
    """

    def __init__(self, rotor_pos_b: np.ndarray, rotor_gear: np.ndarray, max_thrust_n: float) -> None:
        self.B = allocation_matrix(rotor_pos_b, rotor_gear)
        if self.B.shape != (4, 4):
            raise ValueError(f"the mixer is written for four rotors, got {self.B.shape[1]}")
        self.B_inv = np.linalg.inv(self.B)
        self.max_thrust_n = max_thrust_n
        if not np.allclose(self.B_inv[:, 0], 0.25):
            raise ValueError("the collective column of B^-1 is not uniform: rotors must share thrust equally")
        self._k = np.vstack((self.B, self.B_inv[:, 1:].T))  # the kernels' constants: rows B, ROLL, PITCH, YAW
        self._t_max = float(max_thrust_n)

    @classmethod
    def from_plant(cls, plant) -> Mixer:
        return cls(plant.rotor_pos_b, plant.rotor_gear, plant.rotor_max_n)

    def unmix(self, thrusts_n: np.ndarray) -> np.ndarray:
        """Wrench [F, τx, τy, τz] that the rotor thrusts produce, B·T."""
        out = np.empty(4)
        thrusts = thrusts_n if isinstance(thrusts_n, np.ndarray) else np.array(thrusts_n, dtype=float)
        _unmix(self._k, thrusts, out)
        return out

    def mix(self, collective_n: float, torque_b: np.ndarray) -> np.ndarray:
        """Rotor thrusts (N) for the wanted collective and torques, saturated in priority order."""
        out = np.empty(4)
        torque = torque_b if isinstance(torque_b, np.ndarray) else np.array(torque_b, dtype=float)
        _mix(self._k, self._t_max, collective_n, torque, out)
        return out

    def mix_with_applied(self, collective_n: float, torque_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """mix() and the body torque (3,) its thrusts produce, unmix(thrusts)[1:], in one kernel call.

        The flight loop feeds that torque back to the observer-based attitude controllers (`applied`).
        """
        out, applied = np.empty(4), np.empty(3)
        torque = torque_b if isinstance(torque_b, np.ndarray) else np.array(torque_b, dtype=float)
        _mix_with_applied(self._k, self._t_max, collective_n, torque, out, applied)
        return out, applied
