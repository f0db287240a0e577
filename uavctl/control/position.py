"""Autonomous cruise: a waypoint plan and the horizontal position controller that flies it.

Position P -> velocity PI -> desired horizontal acceleration -> roll and pitch setpoints. The
velocity integral runs only near the setpoint (integral separation) and not while it would push
further into the acceleration limit. With the
thrust balancing gravity (T·cosφ·cosθ = m·g) eq. 9 (corrected, DESIGN section 12) gives, in the
heading frame (world rotated by the yaw ψ, forward f and left l),
a_f = g·tanθ and a_l = −g·tanφ/cosθ, so θ = atan(a_f/g) and φ = atan(−a_l·cosθ/g): at ψ = 0 a
positive pitch accelerates +x and a positive roll accelerates −y. The thrust vector points along
(a_x, a_y, g), so |a| <= g·tan(tilt_max) is exactly the tilt limit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
from numba import types
from numba.extending import intrinsic, overload

from uavctl.control.gains import PositionGains
from uavctl.jit import kernel
from uavctl.messages import HorizontalEstimate


class WaypointPlan:
    """Waypoints (x, y, z) in m, world frame, flown in order.

    The active waypoint is reached when the vehicle is within `acceptance_radius_m` (3-D distance);
    after staying within it for `hold_s` the plan advances. The last waypoint stays active; `done`
    turns true once it has been held.
    """

    def __init__(self, waypoints: Sequence[Sequence[float]], acceptance_radius_m: float, hold_s: float = 0.0) -> None:
        if not waypoints:
            raise ValueError("a waypoint plan needs at least one waypoint")
        if acceptance_radius_m <= 0.0 or hold_s < 0.0:
            raise ValueError(f"need acceptance_radius_m > 0 and hold_s >= 0, got {acceptance_radius_m}, {hold_s}")
        self.waypoints = [tuple(float(c) for c in w) for w in waypoints]
        if any(len(w) != 3 for w in self.waypoints):
            raise ValueError("each waypoint is (x, y, z) in m")
        self.radius = acceptance_radius_m
        self.hold_s = hold_s
        self.index = 0
        self.done = False
        self._entered_s: float | None = None

    @property
    def current(self) -> tuple[float, float, float]:
        """The active waypoint (x, y, z), m."""
        return self.waypoints[self.index]

    def update(self, t_s: float, x_m: float, y_m: float, z_m: float) -> tuple[float, float, float]:
        """Advance on the estimated position at time t_s; returns the active waypoint."""
        wx, wy, wz = self.waypoints[self.index]
        inside = math.sqrt((wx - x_m) ** 2 + (wy - y_m) ** 2 + (wz - z_m) ** 2) <= self.radius
        if not inside:
            self._entered_s = None
            return self.waypoints[self.index]
        if self._entered_s is None:
            self._entered_s = t_s
        if t_s - self._entered_s >= self.hold_s:
            if self.index + 1 < len(self.waypoints):
                self.index += 1
                self._entered_s = None
            else:
                self.done = True
        return self.waypoints[self.index]


def yaw_toward(
    x_m: float,
    y_m: float,
    target_x_m: float,
    target_y_m: float,
    yaw_hold_rad: float,
    min_distance_m: float = 1.0,
) -> float:
    """Yaw setpoint (rad) facing the target, or `yaw_hold_rad` when closer than min_distance_m
    (the bearing of a near target jumps about and is not worth turning for)."""
    dx, dy = target_x_m - x_m, target_y_m - y_m
    if dx * dx + dy * dy < min_distance_m * min_distance_m:
        return yaw_hold_rad
    return math.atan2(dy, dx)


def _fma(a: float, b: float, c: float) -> float:
    """a·b + c rounded once (C's fma, with which CPython's hypot squares exactly).

    Interpreted (NUMBA_DISABLE_JIT=1) it is computed exactly in rationals and rounded; compiled kernels
    use the hardware instruction (`_fma_jit`). (altitude_ekf.py has the same; a kernel calls only what
    its own file defines, as numba's cache does not notice changes in other files.)
    """
    if a == 0.0 or b == 0.0 or not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return a * b + c  # a zero product is exact, so is this sum (and its sign of zero)
    return float(Fraction(a) * Fraction(b) + Fraction(c))


@intrinsic
def _llvm_fma(typingctx, a, b, c):
    """llvm.fma.f64: one correctly rounded a·b + c."""
    sig = types.float64(types.float64, types.float64, types.float64)
    return sig, lambda context, builder, signature, args: builder.fma(*args)


@overload(_fma)
def _fma_jit(a, b, c):
    return lambda a, b, c: _llvm_fma(a, b, c)


_DBL_MIN = 2.2250738585072014e-308  # the smallest normal double


@kernel
def _norm(x: float, y: float, e: int) -> float:
    """CPython's vector_norm for two finite values of which the larger is m·2^e (0.5 <= m < 1).

    Lossless scaling by 2^−e, exact squares (hi + lo = v² with an fma), a compensated sum started at 1
    (so that |csum| >= each square), the root, and one differential correction
    h += (Σv² − h²)/(2h), the Σv² − h² computed in the same doubled precision.
    """
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (x, y):
        v *= scale
        hi = v * v
        frac1 += _fma(v, v, -hi)
        s = csum + hi
        frac2 += hi - (s - csum)
        csum = s
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi = -h * h
    frac1 += _fma(-h, h, -hi)
    s = csum + hi
    frac2 += hi - (s - csum)
    csum = s
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale


@kernel
def _hypot(x: float, y: float) -> float:
    """math.hypot(x, y) as CPython 3.11 computes it (Modules/mathmodule.c, math_hypot and vector_norm).

    numba's math.hypot is libm's, which differs from CPython's in the last bit for about 0.4 % of
    inputs; this port agreed with CPython on 16 million random pairs and the special values.
    """
    x, y = abs(x), abs(y)
    m = 0.0
    if x > m:
        m = x
    if y > m:
        m = y
    if math.isinf(m):
        return m
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if m == 0.0:
        return m
    e = math.frexp(m)[1]
    if e < -1023:  # subnormal: 2^−e would overflow, so scale up by 1/DBL_MIN first
        return _DBL_MIN * _norm(x / _DBL_MIN, y / _DBL_MIN, math.frexp(m / _DBL_MIN)[1])
    return _norm(x, y, e)


@kernel
def _control(
    c: np.ndarray, integral: np.ndarray, sp_x: float, sp_y: float, pos: np.ndarray, vel: np.ndarray, yaw: float
) -> tuple[float, float]:
    """`PositionController.update` in place on the integral [ix, iy]; c = the controller's parameters
    (`PositionController.params`). Python's min/max are written out as its builtins evaluate them."""
    pos_p, vel_p, vel_i, dt, i_limit, i_zone2, vel_max, acc_max, g = c
    px, py = sp_x - pos[0], sp_y - pos[1]
    vx_sp = pos_p * px
    vy_sp = pos_p * py
    v = _hypot(vx_sp, vy_sp)
    if v > vel_max:
        vx_sp *= vel_max / v
        vy_sp *= vel_max / v
    ex, ey = vx_sp - vel[0], vy_sp - vel[1]
    ax = vel_p * ex + integral[0]
    ay = vel_p * ey + integral[1]
    a = _hypot(ax, ay)
    near = px * px + py * py <= i_zone2
    # Saturated: keep the direction, and integrate only where it unwinds (clamping anti-windup).
    integrate = near
    if a > acc_max:
        ax *= acc_max / a
        ay *= acc_max / a
        integrate = near and ex * ax + ey * ay < 0.0
    if integrate:
        k = vel_i * dt
        for i, e in ((0, ex), (1, ey)):
            u = integral[i] + k * e
            u = -i_limit if -i_limit > u else u
            integral[i] = i_limit if i_limit < u else u
    cy, sy = math.cos(yaw), math.sin(yaw)
    a_fwd = cy * ax + sy * ay
    a_left = -sy * ax + cy * ay
    pitch = math.atan2(a_fwd, g)
    roll = math.atan2(-a_left * math.cos(pitch), g)
    return roll, pitch


class PositionController:
    """Roll and pitch setpoints (rad) that bring the estimated horizontal position to a setpoint."""

    def __init__(self, gains: PositionGains, dt_s: float, g: float = 9.81) -> None:
        if dt_s <= 0.0 or g <= 0.0:
            raise ValueError(f"dt_s and g must be positive, got {dt_s}, {g}")
        self.dt = dt_s
        self.g = g
        self.pos_p = gains.pos_p
        self.vel_p = gains.vel_p
        self.vel_i = gains.vel_i
        self.i_limit = gains.vel_i_limit
        self.i_zone2 = gains.vel_i_zone_m**2
        self.vel_max = gains.vel_max_mps
        self.acc_max = min(gains.acc_max_mps2, g * math.tan(gains.tilt_max_rad))
        self.params = np.array(
            [
                self.pos_p,
                self.vel_p,
                self.vel_i,
                self.dt,
                self.i_limit,
                self.i_zone2,
                self.vel_max,
                self.acc_max,
                self.g,
            ]
        )
        self.integral = np.zeros(2)  # m/s², the velocity loop's integral terms (x, y)

    def reset(self) -> None:
        """Clear the velocity loop's integral."""
        self.integral[:] = 0.0

    def update(self, pos_sp_xy: Sequence[float], est: HorizontalEstimate, yaw_rad: float) -> tuple[float, float]:
        """Position setpoint (x, y) in m, estimate, estimated yaw (rad) -> (roll_sp, pitch_sp), rad.

        Position P -> velocity PI (integral separation: only within `vel_i_zone_m`) -> acceleration
        limited to `acc_max` -> roll and pitch (module docstring).
        """
        return _control(self.params, self.integral, pos_sp_xy[0], pos_sp_xy[1], est.pos_xy_m, est.vel_xy_mps, yaw_rad)
