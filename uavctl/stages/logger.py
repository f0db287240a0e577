"""The logger: at the log rate, one row of named columns (flightlog.COL) from the stages that own them.

It writes the true state itself (the log and the metrics may read the truth; no stage before it does),
then asks each stage's `log(row)` for its columns, and stores the row into the log's table in one call (the
floats packed into its buffer: a third of the time numpy takes to convert a list). A live sink (a Rerun
stream) is handed the new rows every 0.1 s of simulated time.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence

import numpy as np

from uavctl.flightlog import COL, FlightLog
from uavctl.plant import Plant

LiveSink = Callable[[int, int], None]  # called with (first_row, end_row) of newly written log rows


def column_run(*names: str) -> slice:
    """The columns `names`, which follow one another in a row (flightlog.SERIES_SHAPES), as one slice: a stage
    writes them with one list assignment."""
    start = stop = None
    for name in names:
        col = COL[name]
        lo, hi = (col, col + 1) if isinstance(col, int) else (col.start, col.stop)
        if stop is not None and lo != stop:
            raise ValueError(f"log column {name!r} does not follow {names[0]!r}..: flightlog.SERIES_SHAPES changed")
        start, stop = lo if start is None else start, hi
    return slice(start, stop)


_TRUTH = column_run("true_pos_w", "true_vel_w", "true_euler", "true_omega_b", "true_quat")  # `Plant.truth_row`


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
        self._truth = plant.truth_row
        self._thrusts = plant.rotor_thrust_list
        self._writers = tuple(writers)
        self._health = health
        self._sink = sink
        self._period_ticks, self._dt = period_ticks, plant.dt_s
        width = log.columns.width
        self._row = [math.nan] * width
        if log.table.dtype != np.float64 or not log.table.flags.c_contiguous or log.table.shape[1] != width:
            raise ValueError("FlightLog.table: a C-contiguous float64 table of the columns' width is needed")
        # row r of the table is bytes [r·width·8, (r + 1)·width·8) of its buffer, native doubles
        self._buffer, self._pack = memoryview(log.table).cast("B"), struct.Struct(f"{width}d")
        self._row_bytes = width * 8
        self.rows = 0  # written so far
        self._sent = 0  # rows handed to the sink

    def write(self, t: float) -> tuple[list[float], list[float]]:
        """Write the row of time t; returns the true position and velocity (lists) for the outcome check."""
        row, c = self._row, COL
        truth = self._truth()
        row[c.t_s] = t
        row[_TRUTH] = truth
        row[c.rotor_thrust] = self._thrusts()
        for write in self._writers:
            write(row)
        log, r = self.log, self.rows
        self._pack.pack_into(self._buffer, r * self._row_bytes, *row)  # log.table[r] = row, bit for bit
        health = self._health()
        if any(health):  # the rows start at 0 (healthy): most flights never write one
            log.health[r] = health
        self.rows = log.n = r + 1
        if self._sink is not None and (self.rows - self._sent) * self._period_ticks * self._dt >= 0.1:
            self.flush()
        return truth[0:3], truth[3:6]

    def flush(self) -> None:
        """Hand the rows not yet sent to the live sink."""
        if self._sink is not None and self._sent < self.rows:
            self._sink(self._sent, self.rows)
            self._sent = self.rows
