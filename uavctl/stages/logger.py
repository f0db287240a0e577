"""The logger: at the log rate, one row of named columns (flightlog.COL) from the stages that own them.

It writes the true state itself (the log and the metrics may read the truth; no stage before it does),
then asks each stage's `log(row)` for its columns, and stores the row with one numpy assignment. A live
sink (a Rerun stream) is handed the new rows every 0.1 s of simulated time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from uavctl.flightlog import COL, FlightLog
from uavctl.plant import Plant

LiveSink = Callable[[int, int], None]  # called with (first_row, end_row) of newly written log rows


class Logger:
    """Writes `log`'s rows; `writers` are the stages' `log(row)` methods, `health` the health row's source."""

    def __init__(
        self,
        log: FlightLog,
        plant: Plant,
        writers: Sequence[Callable[[list], None]],
        health: Callable[[], Sequence[int]],
        sink: LiveSink | None,
        period_ticks: int,
    ) -> None:
        self.log = log
        self._plant = plant
        self._truth = plant.truth_lists
        self._writers = tuple(writers)
        self._health = health
        self._sink = sink
        self._period_ticks, self._dt = period_ticks, plant.dt_s
        self._row = [math.nan] * log.columns.width
        self.rows = 0  # written so far
        self._sent = 0  # rows handed to the sink

    def write(self, t: float) -> tuple[list[float], list[float]]:
        """Write the row of time t; returns the true position and velocity (lists) for the outcome check."""
        row, c = self._row, COL
        pos, vel, euler, omega, quat = self._truth()
        row[c.t_s] = t
        row[c.true_pos_w] = pos
        row[c.true_vel_w] = vel
        row[c.true_euler] = euler
        row[c.true_omega_b] = omega
        row[c.true_quat] = quat
        row[c.rotor_thrust] = self._plant.rotor_thrusts_n.tolist()
        for write in self._writers:
            write(row)
        log, r = self.log, self.rows
        log.table[r] = row  # floats, not numpy scalars (cheaper)
        health = self._health()
        if any(health):  # the rows start at 0 (healthy): most flights never write one
            log.health[r] = health
        self.rows = log.n = r + 1
        if self._sink is not None and (self.rows - self._sent) * self._period_ticks * self._dt >= 0.1:
            self.flush()
        return pos, vel

    def flush(self) -> None:
        """Hand the rows not yet sent to the live sink."""
        if self._sink is not None and self._sent < self.rows:
            self._sink(self._sent, self.rows)
            self._sent = self.rows
