"""Control allocation: collective thrust + body torques -> four rotor thrusts, with prioritised saturation.

The allocation matrix B maps rotor thrusts T (N) to the wrench w = [F, τx, τy, τz] = B·T. It is built from
the model's rotor sites and actuator gears: rotor i pushes gear[:3]·T_i at its site p_i (about the CoM),
so its torque is p_i × gear[:3]·T_i + gear[3:]·T_i (the last term is the yaw reaction torque). Nothing is
typed in by hand, so a "+" and an "X" airframe mix alike.
"""

from __future__ import annotations

import numpy as np


def allocation_matrix(rotor_pos_b: np.ndarray, rotor_gear: np.ndarray) -> np.ndarray:
    """B (4x4): rows collective (N), roll, pitch, yaw torque (N·m); columns rotors."""
    cols = []
    for p, g in zip(rotor_pos_b, rotor_gear, strict=True):
        force = g[:3]
        torque = np.cross(p, force) + g[3:]
        cols.append([force[2], *torque])
    return np.array(cols).T


class Mixer:
    """Turns (collective, torque) into rotor thrusts in [0, max_thrust].

    On saturation, roll/pitch authority is kept first, then collective thrust, then yaw (as PX4's
    multirotor mixer): roll/pitch are scaled down only if their spread alone exceeds the thrust range;
    the collective is shifted to fit what is left; yaw gets the remaining headroom.
    """

    def __init__(self, rotor_pos_b: np.ndarray, rotor_gear: np.ndarray, max_thrust_n: float) -> None:
        self.B = allocation_matrix(rotor_pos_b, rotor_gear)
        self.B_inv = np.linalg.inv(self.B)
        self.max_thrust_n = max_thrust_n
        n = self.B.shape[1]
        if not np.allclose(self.B_inv[:, 0], 1.0 / n):
            raise ValueError("the collective column of B^-1 is not uniform: rotors must share thrust equally")
        # Columns of B^-1 as plain floats: mix() runs at the attitude rate, where numpy's per-call
        # overhead on 4-vectors costs more than the arithmetic.
        self._roll = self.B_inv[:, 1].tolist()  # rotor thrusts per unit roll torque
        self._pitch = self.B_inv[:, 2].tolist()
        self._yaw = self.B_inv[:, 3].tolist()
        self._n = n

    @classmethod
    def from_plant(cls, plant) -> Mixer:
        return cls(plant.rotor_pos_b, plant.rotor_gear, plant.rotor_max_n)

    def unmix(self, thrusts_n: np.ndarray) -> np.ndarray:
        """Wrench [F, τx, τy, τz] that the rotor thrusts produce."""
        return self.B @ thrusts_n

    def mix(self, collective_n: float, torque_b: np.ndarray) -> np.ndarray:
        """Rotor thrusts (N) for the wanted collective and torques, saturated in priority order.

        Written out for the four rotors (B is 4x4) on plain floats: at the attitude rate loops and
        list building cost more than the arithmetic.
        """
        t_max = self.max_thrust_n
        tx, ty, tz = torque_b.tolist() if isinstance(torque_b, np.ndarray) else map(float, torque_b)
        r0, r1, r2, r3 = self._roll
        p0, p1, p2, p3 = self._pitch
        y0, y1, y2, y3 = self._yaw
        y0, y1, y2, y3 = y0 * tz, y1 * tz, y2 * tz, y3 * tz
        # Roll/pitch part of each rotor's thrust, scaled down only if its spread exceeds the range.
        t0, t1, t2, t3 = r0 * tx + p0 * ty, r1 * tx + p1 * ty, r2 * tx + p2 * ty, r3 * tx + p3 * ty
        c = collective_n / self._n
        # The exact allocation B^-1·w when it fits: no priority is needed.
        f0, f1, f2, f3 = t0 + c + y0, t1 + c + y1, t2 + c + y2, t3 + c + y3
        if min(f0, f1, f2, f3) >= 0.0 and max(f0, f1, f2, f3) <= t_max:
            return np.array((f0, f1, f2, f3))
        lo_rp, hi_rp = min(t0, t1, t2, t3), max(t0, t1, t2, t3)
        spread = hi_rp - lo_rp
        if spread > t_max:
            k = t_max / spread
            t0, t1, t2, t3 = t0 * k, t1 * k, t2 * k, t3 * k
            lo_rp, hi_rp = lo_rp * k, hi_rp * k
        # The collective share, shifted so no rotor leaves [0, t_max].
        per_rotor = min(max(c, -lo_rp), t_max - hi_rp)
        t0, t1, t2, t3 = t0 + per_rotor, t1 + per_rotor, t2 + per_rotor, t3 + per_rotor
        # Yaw gets the largest fraction `scale` of its thrusts that keeps every rotor in range.
        scale = 1.0
        for ti, yi in ((t0, y0), (t1, y1), (t2, y2), (t3, y3)):
            if yi > 0.0 and ti + yi > t_max:
                scale = min(scale, (t_max - ti) / yi)
            elif yi < 0.0 and ti + yi < 0.0:
                scale = min(scale, -ti / yi)
        scale = max(scale, 0.0)
        return np.array((t0 + scale * y0, t1 + scale * y1, t2 + scale * y2, t3 + scale * y3))
