"""Height control (collective thrust) and attitude control with the mixer (rotor thrusts to the plant)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from uavctl.control.attitude import AttitudeController
from uavctl.control.height import HeightController
from uavctl.control.mixer import Mixer
from uavctl.flightlog import COL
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
        bus = self.bus
        att = bus.att
        if att is self._att:
            self._stale += 1
            if self._stale > self._imu_period_steps:  # an IMU gap: hold (class docstring)
                bus.torque = np.zeros(3)
                bus.thrusts = self._mix(bus.collective, bus.torque)
                self._apply(bus.thrusts)
                return
        else:
            self._att, self._stale = att, 0
        torque = bus.torque = self._update(bus.sp_euler, att)
        feedback = self._feedback
        if feedback is not None:  # observer-based controllers are told the torque after saturation
            bus.thrusts, applied = self._mix_with_applied(bus.collective, torque)
            feedback(applied)
        else:
            bus.thrusts = self._mix(bus.collective, torque)
        self._apply(bus.thrusts)

    def log(self, row: list) -> None:
        row[COL.cmd_torque_b] = self.bus.torque.tolist()
        row[COL.rotor_cmd] = self.bus.thrusts.tolist()
