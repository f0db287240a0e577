"""Guidance: the setpoints the controllers follow, from the scenario's schedules, waypoints or position hold.

With no waypoints it holds the altitude schedule (read at the height and log rates, the only ticks that
use it) and steps the attitude setpoint at the schedule's times. In position mode (waypoints, or a hover
that holds its start) the position controller turns the horizontal estimate into roll and pitch setpoints
at the position rate, and the waypoint plan sets the altitude.
"""

from __future__ import annotations

import math

import numpy as np

from uavctl.control.position import PositionController, WaypointPlan, yaw_toward
from uavctl.scenario import SetpointsConfig, altitude_at
from uavctl.stages.bus import Bus, Schedule
from uavctl.stages.logger import column_run

_SP = column_run("sp_pos_w", "sp_euler")  # the columns `Guidance.log` writes


class Guidance:
    """Writes bus.sp_euler, bus.sp_xy and bus.z_sp. `hold_attitude(sp)` overrides the attitude setpoint.

    `reference` is guidance's own attitude setpoint (rad), kept while overridden (an agent's reward needs it).
    """

    def __init__(
        self,
        bus: Bus,
        *,
        setpoints: SetpointsConfig,
        attitude_schedule: list[tuple[float, tuple[float, float, float]]],
        plan: WaypointPlan | None,
        position_ctrl: PositionController,
        position_mode: bool,
        yaw_hold_rad: float,
        start_xy: np.ndarray,
        schedule: Schedule,
    ) -> None:
        self.bus = bus
        self._sp = setpoints
        # one altitude point: altitude_at gives its height at every t
        self._z_const = setpoints.altitude[0].z_m if len(setpoints.altitude) == 1 else None
        self._schedule = attitude_schedule
        self._att_i = 0
        self._next_att_t = attitude_schedule[0][0] if attitude_schedule else math.inf  # time of the next step
        self._plan = plan
        self._position = position_ctrl.update
        self._position_mode = position_mode
        self._path_yaw = setpoints.yaw == "path"
        self._yaw_hold = yaw_hold_rad
        self._p_hgt, self._p_log, self._p_pos = schedule.height, schedule.log, schedule.position
        self._dt, self._base = schedule.dt_s, schedule.base
        self._override: np.ndarray | None = None
        self.reference = bus.sp_euler = np.array([0.0, 0.0, yaw_hold_rad])
        bus.sp_xy = np.array(start_xy, dtype=float)
        bus.z_sp = altitude_at(setpoints, 0.0)

    def hold_attitude(self, setpoint_rad: np.ndarray | None) -> None:
        """Fly this roll, pitch, yaw setpoint (rad) from now on instead of the schedule's; None: the schedule's."""
        self._override = None if setpoint_rad is None else np.array(setpoint_rad, dtype=float).reshape(3)
        self.bus.sp_euler = self.reference if self._override is None else self._override

    def step(self, k: int, t: float, flying: bool) -> int:
        """Update the setpoints due at tick k; returns the next tick at which something is due."""
        bus = self.bus
        plan = self._plan
        if plan is None:
            if k % self._p_hgt == 0 or k % self._p_log == 0:  # the only ticks that read z_sp
                bus.z_sp = self._z_const if self._z_const is not None else altitude_at(self._sp, t)
            while t >= self._next_att_t:
                self.reference = np.array(self._schedule[self._att_i][1])
                if self._override is None:
                    bus.sp_euler = self.reference
                self._att_i += 1
                i = self._att_i
                self._next_att_t = self._schedule[i][0] if i < len(self._schedule) else math.inf
        if self._position_mode and k % self._p_pos == 0 and flying:
            hor = bus.hor
            x, y = hor.pos_xy_m.tolist()
            yaw_sp = self._yaw_hold
            if plan is not None:
                wx, wy, bus.z_sp = plan.update(t, x, y, bus.alt.z_m)
                bus.sp_xy = np.array([wx, wy])
                if self._path_yaw:
                    yaw_sp = yaw_toward(x, y, wx, wy, self.reference[2])
            # floats, not numpy scalars (their arithmetic is several times slower; the same IEEE results)
            roll_sp, pitch_sp = self._position(bus.sp_xy.tolist(), hor, bus.att.euler_rad.item(2))
            self.reference = np.array([roll_sp, pitch_sp, yaw_sp])
            if self._override is None:
                bus.sp_euler = self.reference
        return self._next_tick(k)

    def _next_tick(self, k: int) -> int:
        """The next tick after k at which `step` has work: a z_sp read, a schedule step, a position update."""
        # the periods' next multiples after k (`_next_multiple`, written out: this runs at every visited tick)
        nxt = (k // self._p_pos + 1) * self._p_pos if self._position_mode else math.inf
        if self._plan is None:
            nxt = min(nxt, (k // self._p_hgt + 1) * self._p_hgt, (k // self._p_log + 1) * self._p_log)
            if self._next_att_t < math.inf:
                # the first visited tick whose time t = j·dt reaches the step (the comparison step() makes)
                dt, base, t_next = self._dt, self._base, self._next_att_t
                j = max(_next_multiple(k, base), math.ceil(t_next / dt) // base * base)
                while (j - base) * dt >= t_next and j - base > k:
                    j -= base
                while j * dt < t_next:
                    j += base
                nxt = min(nxt, j)
        return nxt

    def log(self, row: list) -> None:
        bus = self.bus
        row[_SP] = [*bus.sp_xy.tolist(), bus.z_sp, *bus.sp_euler.tolist()]  # sp_pos_w, sp_euler


def _next_multiple(k: int, period: int) -> int:
    """The smallest multiple of `period` greater than k."""
    return (k // period + 1) * period
