"""The physics of a lockstep group: one `mujoco.batch.Batch` steps every flight's vehicle, a row each.

Each flight keeps its own `Plant` (its own MjModel, built and reset exactly as a solo flight's), and
the batch runs simulation i on flight i's model (`Batch.set_models`), which it reads live: every
per-flight model value (mass, inertia, motor time constant, thrust limits, wind, a payload added in
flight) is carried as the solo plant has it, with no list of fields to expand. MuJoCo documents the
batch as bit-identical to a loop of `mj_step` over one MjData per simulation at any thread count.

A `RowPlant` is a `Plant` whose state and sensor views are rows of the batch's bound arrays once
attached; before that (while its flight is wired) it is a plain plant on its own MjData.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from mujoco import batch as mj_batch

from uavctl.mujoco_env import mujoco
from uavctl.plant import UNSTABLE_WARNINGS, Plant

_LO, _HI = UNSTABLE_WARNINGS[0], UNSTABLE_WARNINGS[-1] + 1  # MuJoCo numbers them one after the other
assert tuple(range(_LO, _HI)) == UNSTABLE_WARNINGS
# MjData's integration state (mjSTATE_INTEGRATION, what a batch row holds) as bindable fields
STATE_FIELDS = ("time", "qpos", "qvel", "act", "qacc_warmstart", "ctrl", "qfrc_applied", "xfrc_applied")


class RowPlant(Plant):
    """A plant whose MuJoCo data is row `i` of a `BatchPhysics` once `attach`ed; the group steps it."""

    _physics: BatchPhysics | None = None

    def attach(self, physics: BatchPhysics, i: int) -> None:
        """Move this plant's state into row i of the batch and read everything from that row from now on."""
        b = physics.batch
        for name in STATE_FIELDS:
            b.bind(name)[i] = getattr(self.data, name)
        self._physics, self._row = physics, i
        sd = physics.sensordata[i]
        m = self.model
        adr = {n: (int(m.sensor(n).adr[0]), int(m.sensor(n).dim[0])) for n in ("accel", "gyro", "mag", "pos",
                                                                             "quat", "linvel", "sonar")}
        views = {n: sd[a : a + d] for n, (a, d) in adr.items()}
        self._acc, self._gyro, self._mag = views["accel"], views["gyro"], views["mag"]
        self._pos, self._quat, self._vel, self._range = views["pos"], views["quat"], views["linvel"], views["sonar"]
        self._sensordata = sd
        acc_adr, gyro_adr = adr["accel"][0], adr["gyro"][0]
        self._imu_view = sd[acc_adr : acc_adr + 6] if gyro_adr == acc_adr + 3 else None
        self._ctrl, self._act = physics.ctrl[i], physics.act[i]
        self._qpos, self._qvel, self._qfrc = physics.qpos[i], physics.qvel[i], physics.qfrc[i]
        self._xfrc = physics.xfrc[i]
        self._ncon = physics.ncon[i : i + 1]
        self._time = physics.time[i : i + 1]
        self._warnings = physics.warning[i]

    def unstable(self) -> bool:
        if self._physics is None:
            return super().unstable()
        return bool(self._warnings[_LO:_HI, 1].any())

    def _warning(self, w: int) -> tuple[int, int]:
        if self._physics is None:
            return super()._warning(w)
        lastinfo, number = self._warnings[w].tolist()  # the row holds MuJoCo's mjWarningStat {lastinfo, number}
        return lastinfo, number

    def step(self, n: int = 1) -> None:
        if self._physics is not None:
            raise RuntimeError("a lockstep plant is stepped by its group's batch")
        super().step(n)

    def _clock(self) -> float:
        return super()._clock() if self._physics is None else float(self._time[0])

    def on_ground(self) -> bool:
        physics = self._physics
        if physics is None:
            return super().on_ground()
        if self._ncon[0] == 0:  # no contact at all (the common case, read from a bound row)
            return False
        return self._touches_ground(physics.contacts(self._row))


class BatchPhysics:
    """One Batch for the plants of a group (same model file and timestep), simulation i = plants[i]."""

    def __init__(self, plants: Sequence[Plant], nthread: int = 1) -> None:
        if not plants:
            raise ValueError("a lockstep group needs at least one flight")
        base = plants[0].model
        b = self.batch = mj_batch.Batch(base, nsim=len(plants), nthread=nthread, persistent=True)
        b.set_models([p.model for p in plants])
        self.qpos, self.qvel, self.ctrl, self.act = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl"), b.bind("act")
        self.xfrc, self.qfrc = b.bind("xfrc_applied"), b.bind("qfrc_applied")
        self.time, self.ncon = b.bind("time"), b.bind("ncon")
        self.sensordata = b.bind("sensordata")
        # (nsim, mjNWARNING, 2): each simulation's live warning counters, as mjWarningStat {lastinfo, number}
        self.warning = b.warning
        self._unstable = b.warning[:, _LO:_HI, 1]  # a view: the instability warnings' numbers
        self._scratch = mujoco.MjData(base)
        self._start_qpos = np.array([p._start_qpos for p in plants])  # each plant's hold pose (Plant.hold)
        for i, p in enumerate(plants):
            if not isinstance(p, RowPlant):
                raise TypeError("a lockstep group's plants are RowPlants")
            p.attach(self, i)
        b.forward()  # the derived fields (sensor data) of the reset state, as each plant's reset computed them
        for i, p in enumerate(plants):
            if not np.array_equal(self.sensordata[i], p.data.sensordata, equal_nan=True):
                raise RuntimeError(f"flight {i}: the batch's sensor data differ from its plant's after reset")

    def step(self, ids: np.ndarray | None, nstep: int) -> None:
        """Advance the simulations `ids` (None: all) by nstep physics steps."""
        self.batch.step(ids=ids, nstep=nstep)

    def hold(self, ids: np.ndarray | None, last: bool = False) -> None:
        """`Plant.hold(last)` for the simulations `ids` (None: all) at once: pinned at their start pose, at
        rest; `last`: the holding hand lets go (`Plant.release`)."""
        rows = slice(None) if ids is None else ids
        self.qpos[rows] = self._start_qpos[rows]
        self.qvel[rows] = 0.0
        if last:
            self.qfrc[rows] = 0.0

    def unstable(self) -> list[int]:
        """The simulations MuJoCo has found unstable (and reset) since they were attached (`Plant.unstable`)."""
        numbers = self._unstable
        return np.flatnonzero(numbers.any(axis=1)).tolist() if numbers.any() else []

    def contacts(self, i: int) -> mujoco.MjData:
        """Simulation i's MjData (its contacts from the last step), in a scratch MjData overwritten each call."""
        return self.batch.get_data(i, self._scratch)
