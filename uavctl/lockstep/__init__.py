"""Lockstep batches: many flights of one model advanced together, MuJoCo stepping them on `mujoco.batch`.

`fly_lockstep(specs, on_done)` flies scenarios (each with its controller, estimator and seed) in groups
of one schedule; each flight's log is bit-identical to flying it alone (docs/lockstep.md).
"""

from uavctl.lockstep.group import FlightSpec, LockstepFlight, LockstepGroup, fly_lockstep, schedule_key
from uavctl.lockstep.physics import BatchPhysics, RowPlant

__all__ = ["BatchPhysics", "FlightSpec", "LockstepFlight", "LockstepGroup", "RowPlant", "fly_lockstep", "schedule_key"]
