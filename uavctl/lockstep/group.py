"""The lockstep scheduler: N flights of one schedule visit the same ticks together, one batch step between.

At each visited tick every flight still flying runs its own stages: `Flight.visit`, the very code a
solo flight runs, or at the IMU-rate ticks where nothing else is due the fast kernel (uavctl.lockstep.fast),
which calls the same kernels on the same state; so each flight's result is bit-identical to flying it alone.
Then one `BatchPhysics.step` advances all of them. A flight that ends (an outcome, the last tick, a
failing plug-in, an exception) is masked out at once and handed to `on_done`; the others go on.

Flights of one vectorized attitude-controller plug-in (docs/plugins.md) share one instance of it: their
tick is split around attitude control (`Flight.visit_before` / `visit_after`), and the attitude step of all
of them is one `update_many` call (`stages.control.step_many`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from uavctl.flight import Flight
from uavctl.flightlog import FlightLog
from uavctl.lockstep.fast import FastPath
from uavctl.lockstep.physics import BatchPhysics, RowPlant
from uavctl.plugins import VectorizedController, VectorRow
from uavctl.registry import PluginError
from uavctl.scenario import Scenario
from uavctl.stages.control import step_many


class LockstepFlight(Flight):
    """A Flight whose plant becomes a row of its group's batch (`RowPlant`); otherwise the same flight."""

    plant_class = RowPlant


@dataclass(frozen=True)
class FlightSpec:
    """What to fly: a scenario with this attitude controller, altitude estimator and seed (None: the scenario's)."""

    scenario: Scenario
    controller: str | None = None
    estimator: str | None = None
    seed: int | None = None


# on_done(index, log, error): the flight's log, or the exception that stopped it (log None)
DoneFn = Callable[[int, FlightLog | None, BaseException | None], None]


def schedule_key(flight: Flight) -> tuple:
    """Flights with equal keys can fly in one group: one model file, one schedule (ticks, hold, end)."""
    return (str(flight.scn.vehicle.model), flight.schedule)


class LockstepGroup:
    """Flights with one `schedule_key`, stepped together; `run(on_done)` flies them all."""

    def __init__(self, flights: Sequence[LockstepFlight], nthread: int = 1, fast: bool = True) -> None:
        keys = {schedule_key(f) for f in flights}
        if len(keys) != 1:
            raise ValueError("a lockstep group's flights must share the model file and the schedule")
        self.flights = list(flights)
        self.physics = BatchPhysics([f.plant for f in flights], nthread)
        for f in self.flights:
            f.sensors.rebind_truth()
        self._fast = fast  # the kernel path for the IMU-rate ticks (uavctl.lockstep.fast)
        self.fast: FastPath | None = None  # set by run()

    def run(self, on_done: DoneFn) -> None:
        """Fly every flight to its end; each is handed to `on_done` as soon as it is over."""
        flights, physics = self.flights, self.physics
        s = flights[0].schedule
        base, end, hold = s.base, s.n_ticks, s.hold_ticks
        visits: list[Callable[[int], bool]] = []
        active: list[int] = []
        for i, f in enumerate(flights):
            try:
                f.begin()
            except Exception as exc:  # a flight that cannot start fails alone
                on_done(i, None, exc)
                visits.append(_ended)  # never visited: not active
                continue
            visits.append(f.visit)
            active.append(i)
        split = self._share_vectorized(active, on_done)
        active = [i for i in active if not flights[i].done]
        fast = self.fast = FastPath(flights, physics.ctrl, physics.sensordata) if self._fast and active else None
        if fast is not None:
            for i in active:
                fast.export(i)
        ids, every = self._rows(active)
        dt = s.dt_s
        k = 0
        while active:
            ended: list[int] = []  # finished (outcome, last tick, plug-in error): closed and handed on
            failed: list[int] = []  # raised: handed on with their error
            due: list[int] = []  # flights of a shared vectorized controller whose attitude step is due
            row = fast.candidate(k, end) if fast is not None else -1
            for i in (fast.tick(k, k * dt, row, k >= hold, every).tolist() if row >= 0 else active):
                try:
                    parts = split[i]
                    if parts is not None:  # never a kernel flight (a plug-in): its stages up to attitude control
                        if parts[0](k):
                            due.append(i)
                        elif parts[1](k):
                            ended.append(i)
                        continue
                    if fast is not None:
                        fast.sync(i)
                    if visits[i](k):
                        ended.append(i)
                    elif fast is not None:
                        fast.export(i)
                except PluginError as exc:  # as the solo loop: a failing plug-in is the run's outcome
                    flights[i].plugin_failed(exc, k)
                    ended.append(i)
                except Exception as exc:  # a failing flight stops alone, its error is its result
                    flights[i].done = True
                    failed.append(i)
                    on_done(i, None, exc)
            if due:  # their attitude control in one call per shared controller, then the rest of their tick
                self._attitude_many(due, split, k, ended, failed, on_done)
            if ended or failed:
                for i in ended:
                    self._finish(i, k, on_done)
                active = [i for i in active if not flights[i].done]
                if not active:
                    break
                ids, every = self._rows(active)
            step = base if k + base <= end else end - k
            physics.step(ids, step)
            # as the solo loop: a flight whose physics MuJoCo reset ends before any stage sees the reset state
            if diverged := [i for i in physics.unstable() if i in active]:
                for i in diverged:
                    flights[i].physics_unstable(k)
                    self._finish(i, k, on_done)
                active = [i for i in active if not flights[i].done]
                if not active:
                    break
                ids, every = self._rows(active)
            k += step
            if k <= hold:
                physics.hold(ids, k + base > hold)  # the last hold lets go

    def _share_vectorized(self, active: list[int], on_done: DoneFn) -> list[tuple[Callable, Callable] | None]:
        """Flights of one vectorized plug-in (same name, period and params) fly the rows of one shared
        instance, built here for their vehicles' inertias and masses before any of them has flown. Returns,
        per flight, the two halves of its tick for those flights (`Flight._split_visit`), else None.

        A shared instance that cannot be built ends its flights with that error (the outcome `error`).
        """
        flights = self.flights
        split: list[tuple[Callable, Callable] | None] = [None] * len(flights)
        sharing: dict[tuple, list[int]] = {}
        for i in active:
            c = flights[i].attitude_ctrl
            if isinstance(c, VectorRow) and flights[i].attitude.controller is c:
                sharing.setdefault(c.ctrl.key, []).append(i)
        for members in sharing.values():
            if len(members) < 2:
                continue  # alone: its own one-vehicle instance, visited as any flight
            first = flights[members[0]].attitude_ctrl.ctrl
            try:
                shared = VectorizedController(
                    first.name, first.cls, first.dt_s,
                    np.concatenate([flights[i].attitude_ctrl.ctrl.inertia_kg_m2 for i in members]),
                    np.concatenate([flights[i].attitude_ctrl.ctrl.mass_kg for i in members]), first.params,
                )
            except PluginError as exc:
                for i in members:
                    flights[i].plugin_failed(exc, 0)
                    self._finish(i, 0, on_done)
                continue
            for j, i in enumerate(members):
                flights[i].attitude_ctrl.bind(shared, j)
                split[i] = (flights[i].visit_before, flights[i].visit_after)
        return split

    def _attitude_many(self, due: list[int], split: list, k: int, ended: list[int], failed: list[int],
                       on_done: DoneFn) -> None:
        """Tick k's attitude step of the flights `due` (each past `before(k)`), one call per shared
        controller (`stages.control.step_many`), then their `after(k)`, in plan order."""
        flights = self.flights
        calls: dict[int, list[int]] = {}
        for i in due:
            calls.setdefault(id(flights[i].attitude_ctrl.ctrl), []).append(i)
        errors: dict[int, Exception | None] = {}  # what ends each flight's tick here (PluginError: its outcome)
        for members in calls.values():
            ctrl = flights[members[0]].attitude_ctrl.ctrl
            stages = [flights[i].attitude for i in members]
            rows = [flights[i].attitude_ctrl.row for i in members]
            try:
                errs: list[Exception | None] = list(step_many(ctrl, stages, rows))
            except Exception as exc:  # not the plug-in's (step_many returns those): these flights stop with it
                errs = [exc] * len(members)
            errors.update(zip(members, errs, strict=True))
        for i in due:
            try:
                err = errors[i]
                if err is not None:
                    raise err
                if split[i][1](k):
                    ended.append(i)
            except PluginError as exc:
                flights[i].plugin_failed(exc, k)
                ended.append(i)
            except Exception as exc:
                flights[i].done = True
                failed.append(i)
                on_done(i, None, exc)

    def _rows(self, active: list[int]) -> tuple[np.ndarray | None, np.ndarray]:
        """The simulations to step (None for all of them: the cheaper call) and the flights' indices, of the
        flights still flying."""
        every = np.array(active, dtype=np.int64)
        return (None if len(active) == len(self.flights) else every), every

    def _finish(self, i: int, k: int, on_done: DoneFn) -> None:
        """Close flight i, which ended at tick k, and hand it to `on_done`."""
        f = self.flights[i]
        f.k = k
        try:
            log = f.finish()
        except Exception as exc:
            on_done(i, None, exc)
            return
        on_done(i, log, None)


def _ended(k: int) -> bool:
    """The visit of a flight that never started."""
    return True


def fly_lockstep(
    specs: Sequence[FlightSpec], on_done: DoneFn, group_size: int = 64, nthread: int = 1
) -> None:
    """Fly `specs` in lockstep groups of at most `group_size` flights sharing a `schedule_key`.

    `on_done(i, log, error)` gets the index of the spec in `specs`. Flights are wired in order and a
    group flies once it is full (the rest at the end), so at most one partial group per key is held.
    """
    if group_size < 1:
        raise ValueError(f"group_size {group_size}: must be at least 1")
    buckets: dict[tuple, list[tuple[int, LockstepFlight]]] = {}

    def fly(members: list[tuple[int, LockstepFlight]]) -> None:
        index = [i for i, _ in members]
        group = LockstepGroup([f for _, f in members], nthread)
        group.run(lambda j, log, exc: on_done(index[j], log, exc))

    for i, spec in enumerate(specs):
        try:
            flight = LockstepFlight(spec.scenario, spec.controller, spec.estimator, spec.seed)
        except Exception as exc:  # a flight that cannot be wired fails alone
            on_done(i, None, exc)
            continue
        members = buckets.setdefault(schedule_key(flight), [])
        members.append((i, flight))
        if len(members) == group_size:
            fly(buckets.pop(schedule_key(flight)))
    for members in buckets.values():
        fly(members)
