"""Height control (collective thrust) and attitude control with the mixer (rotor thrusts to the plant)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from uavctl.control.attitude import AttitudeController, AttitudeEstimates
from uavctl.control.height import HeightController
from uavctl.control.mixer import Mixer
from uavctl.flightlog import COL
from uavctl.messages import AttitudeEstimate
from uavctl.plugins import VectorizedController
from uavctl.registry import PluginError
from uavctl.stages.bus import Bus


@runtime_checkable
class AppliedTorqueObserver(Protocol):
    """The optional part of the attitude-controller protocol, for observer-based controllers (ADRC's ESO).

    After each update the attitude stage tells such a controller the body torque (3,), N·m, that the
    mixer's saturated rotor thrusts really produce, so that its observer does not take the saturation for
    a disturbance. A controller without `applied` is not told.
    """

    def applied(self, torque_b: np.ndarray) -> None: ...


class HeightControl:
    """The height cascade at the height rate: bus.z_sp, bus.alt and the estimated tilt -> bus.collective."""

    def __init__(self, bus: Bus, controller: HeightController, collective_n: float) -> None:
        self.bus = bus
        self._update = controller.update
        self._override: float | None = None
        bus.collective = collective_n

    def hold_collective(self, collective_n: float | None) -> None:
        """Command this collective thrust (N) from now on instead of the height loop's; None: the loop's."""
        self._override = None if collective_n is None else float(collective_n)
        if self._override is not None:
            self.bus.collective = self._override

    def step(self) -> None:
        bus = self.bus
        e = bus.att.euler_rad
        collective = self._update(bus.z_sp, bus.alt, e[0], e[1])
        bus.collective = collective if self._override is None else self._override

    def log(self, row: list) -> None:
        row[COL.cmd_collective] = self.bus.collective


class AttitudeControl:
    """The attitude controller and the mixer at the attitude rate: bus.torque, bus.thrusts -> the plant.

    IMU gap: when no new attitude estimate has come for more than `imu_period_steps` steps (one IMU period),
    the controller is not run and the torque is zero until one comes. Run on a frozen attitude and rates, a
    PID's terms stay constant and keep the rotors pushing, and an observer (ADRC's ESO) sees its input act
    without effect and winds its disturbance estimate up; zero torque leaves the vehicle's rotation as it
    was, and the controller's states (integrals, ESO) as they were (PX4 runs its rate controller on each new
    gyro sample only; we hold a neutral torque rather than its last one, which a noisy rate loop makes random).
    """

    def __init__(
        self,
        bus: Bus,
        controller: AttitudeController,
        mixer: Mixer,
        apply: Callable[[np.ndarray], None],
        imu_period_steps: int = 1,
    ) -> None:
        self.bus = bus
        self._imu_period_steps = imu_period_steps
        self._att = None  # the attitude estimate of the last step
        self._stale = 0  # consecutive steps without a new one
        self._mix, self._mix_with_applied = mixer.mix, mixer.mix_with_applied
        self._apply = apply
        self.set_controller(controller)
        bus.torque = np.zeros(3)
        bus.thrusts = np.full(4, bus.collective / 4)

    def set_controller(self, controller: AttitudeController) -> None:
        """Fly `controller` from the next attitude tick on (its methods are bound once, here)."""
        self.controller = controller
        self._update = controller.update
        self._feedback = controller.applied if isinstance(controller, AppliedTorqueObserver) else None

    def step(self) -> None:
        att = self.due()
        if att is not None:
            applied = self.command(self._update(self.bus.sp_euler, att))
            if applied is not None:  # observer-based controllers are told the torque after saturation
                self._feedback(applied)

    def due(self) -> AttitudeEstimate | None:
        """The estimate to control on at this tick, or None in an IMU gap (class docstring), where the zero
        torque is mixed and applied and the controller is not run."""
        bus = self.bus
        att = bus.att
        if att is self._att:
            self._stale += 1
            if self._stale > self._imu_period_steps:  # an IMU gap: hold
                bus.torque = np.zeros(3)
                bus.thrusts = self._mix(bus.collective, bus.torque)
                self._apply(bus.thrusts)
                return None
        else:
            self._att, self._stale = att, 0
        return att

    def command(self, torque: np.ndarray) -> np.ndarray | None:
        """The controller's torque onto the bus, mixed and applied; the torque the saturated thrusts produce
        for an observer-based controller (to be fed back), else None."""
        bus = self.bus
        bus.torque = torque
        if self._feedback is not None:
            bus.thrusts, applied = self._mix_with_applied(bus.collective, torque)
            self._apply(bus.thrusts)
            return applied
        bus.thrusts = self._mix(bus.collective, torque)
        self._apply(bus.thrusts)
        return None

    def log(self, row: list) -> None:
        row[COL.cmd_torque_b] = self.bus.torque.tolist()
        row[COL.rotor_cmd] = self.bus.thrusts.tolist()


def step_many(
    ctrl: VectorizedController, stages: Sequence[AttitudeControl], rows: Sequence[int]
) -> list[PluginError | None]:
    """`AttitudeControl.step` of several vehicles of one vectorized controller `ctrl` (stage j flies its row
    rows[j]) with one `update_many` call, and one `applied_many` for an observer: each vehicle's IMU-gap rule
    and mixer are its stage's own, as in `step`. Returns, per stage, None or the PluginError that ends its
    flight: a non-finite torque row fails its vehicle alone; a raising call fails every vehicle in it.

    A vehicle in an IMU gap is not in the call, so a flight's calls are those it would get flown alone.
    """
    errors: list[PluginError | None] = [None] * len(stages)
    due = [(j, att) for j, stage in enumerate(stages) if (att := stage.due()) is not None]
    if not due:
        return errors
    index = np.array([rows[j] for j, _ in due])
    setpoints = np.array([stages[j].bus.sp_euler for j, _ in due], dtype=float)
    try:
        torque, finite = ctrl.update(index, setpoints, AttitudeEstimates.stack([att for _, att in due]))
    except PluginError as exc:
        for j, _ in due:
            errors[j] = exc
        return errors
    told: list[tuple[int, int, np.ndarray]] = []  # (stage, row of the call, applied torque) for the feedback
    for r, (j, _) in enumerate(due):
        if not finite[r]:
            errors[j] = ctrl.not_finite(torque[r])
            continue
        applied = stages[j].command(torque[r])
        if applied is not None:
            told.append((j, r, applied))
    if told:
        try:
            ctrl.applied(index[[r for _, r, _ in told]], np.array([a for _, _, a in told]))
        except PluginError as exc:
            for j, _, _ in told:
                errors[j] = exc
    return errors
