"""The one multi-rate flight loop: a scheduler over the stages (uavctl/stages, docs/architecture.md).

Time is the integer physics tick k. Each stage has a period in ticks (rates must divide the physics
rate; checked when the scenario loads) and fires in a fixed order within a tick: sensing -> navigation
-> guidance -> height control -> attitude control (+ mixer) -> logging; commands are held between
updates (zero-order hold) on the vehicle's `Bus`. The loop only visits ticks where something can happen
(multiples of the gcd of all periods and latencies) and steps MuJoCo over the rest in one call. At the
IMU-rate ticks where nothing else is due, the lockstep fast kernel (uavctl/lockstep/fast.py, as a group of
this one flight) does what `visit` would, on the same state with the same kernels: bit-identical, cheaper.

The vehicle is held still at its start pose for `vehicle.hold_s` (default 1 s) while the estimators
align, as a real vehicle stands still while its EKF aligns; the controllers take over after that.

Only the plant, the sensors and the logging read the true state. The estimators see measurements and
the controllers see estimates, unless the scenario asks for the labelled "truth" estimator.
A crash (tilt, hard impact) or a divergence (NaN, runaway, or MuJoCo finding the physics unstable and
resetting it) ends the flight as an outcome, not an error.

With a `randomize` block, the flight's physical values are drawn from its seed (uavctl/randomize.py):
the plant, sensors and wind use them; the controllers are built with the nominal mass and inertia.

A flight can be stepped from outside (a Gymnasium environment does): `begin()`, then `advance(n)` as
often as wanted, with `set_attitude_controller`, `hold_attitude_setpoint` or `hold_collective` in between,
then `finish()`. Any split into `advance` calls gives the same bits as `run()`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from uavctl.control.attitude import AttitudeController
from uavctl.control.height import HeightController
from uavctl.control.mixer import Mixer
from uavctl.control.position import PositionController, WaypointPlan
from uavctl.disturbances import Disturbances
from uavctl.estimation import heights, make_altitude_estimators
from uavctl.estimation.attitude import TruthAttitude, make_ahrs
from uavctl.estimation.horizontal import HorizontalEstimator
from uavctl.flightlog import FlightLog, Step, Window
from uavctl.gnss.sources import tracks
from uavctl.plant import CrashLimits, Plant
from uavctl.plugins import build_altitude_estimator, build_attitude_controller, params_of
from uavctl.randomize import draw, record
from uavctl.registry import ALTITUDE_ESTIMATORS, ATTITUDE_CONTROLLERS, TRUTH, PluginError
from uavctl.scenario import Scenario, attitude_schedule
from uavctl.sensors import SensorSuite
from uavctl.stages import AttitudeControl, Bus, Guidance, HeightControl, Logger, Navigation, Schedule
from uavctl.stages.logger import LiveSink

if TYPE_CHECKING:
    from uavctl.lockstep.fast import FastPath

RUNAWAY_DISTANCE_M = 1000.0  # farther than this from the start: diverged
RUNAWAY_SPEED_MPS = 100.0


def fly(
    scn: Scenario,
    controller: str | None = None,
    estimator: str | None = None,
    seed: int | None = None,
    live: Callable[[FlightLog], LiveSink] | None = None,
) -> FlightLog:
    """Fly `scn` with this attitude controller, altitude estimator and seed (default: the scenario's)."""
    return Flight(scn, controller, estimator, seed).run(live)


class Flight:
    """One flight's wiring and its scheduler; `run()` flies it once (= begin, advance to the end, finish)."""

    plant_class: Callable[..., Plant] = Plant  # a lockstep flight's plant is a row of a batch (uavctl.lockstep)
    kernel_ticks = True  # fly the IMU-rate-only ticks in the fast kernel where it can (`_fast_path`); False: Python

    def __init__(
        self, scn: Scenario, controller: str | None, estimator: str | None, seed: int | None
    ) -> None:
        self.scn = scn
        self.controller_kind = controller or scn.controller.attitude
        self.estimator_kind = estimator or scn.estimator.kind
        self.seed = scn.seed if seed is None else seed
        rates = scn.rates_hz
        v = scn.vehicle
        # the truth side's physical values (plant, sensors, wind); the controllers below keep the nominal ones
        self.physical = physical = draw(scn.randomize, self.seed) if scn.randomize is not None else None
        self.plant = plant = self.plant_class(
            v.model,
            physics_hz=rates.physics,
            crash=CrashLimits(math.radians(v.crash_tilt_deg), v.crash_impact_speed_mps),
            physical=physical,
        )
        plant.reset(np.array(v.start_pos_m), math.radians(v.start_yaw_deg), on_ground=v.start_on_ground)
        # Where the vehicle starts, as whoever sets it up knows it (the scenario's start, standing on its legs
        # when on the ground): the estimators' initial state and the guidance's start, not a read of the state.
        self.start_w = np.array(v.start_pos_m, dtype=float)
        if v.start_on_ground:
            self.start_w[2] = plant.rest_height_m()
        self.sensors = SensorSuite(
            plant, scn.sensors, rates, scn.interference, self.seed, scn.jammers, scn.spoofers, physical
        )
        self._log_gnss_link = self.sensors.log_link  # bound now: a wrapper may replace self.sensors (uavctl.gym)
        wind_offset = physical.wind_offset_mps if physical is not None else None
        self.disturbances = Disturbances(scn.disturbances, self.seed, rates.physics, wind_offset)
        truth_att = scn.estimator.attitude == TRUTH or self.estimator_kind == TRUTH
        self.ahrs = None if truth_att else make_ahrs(scn.estimator.ahrs, plant.model.opt.magnetic.copy())
        self.truth_attitude = TruthAttitude(plant.gravity)
        z0 = float(self.start_w[2])
        # every built-in side by side ({"ekf": ..., "complementary": ..., "raw": ...}), and a plug-in that flies
        self.altitude = make_altitude_estimators(scn.estimator, z0)
        kind = self.estimator_kind
        if kind != TRUTH and kind not in self.altitude:
            params = params_of(scn.estimator, kind, ALTITUDE_ESTIMATORS)
            self.altitude[kind] = build_altitude_estimator(kind, params, z0)
        self.horizontal = HorizontalEstimator(scn.estimator.horizontal, self.start_w[:2])
        self.range_to_height = heights.RangeToHeight(plant.range_offset_m)
        c = scn.controller
        self.attitude_ctrl: AttitudeController = build_attitude_controller(
            self.controller_kind,
            dt_s=1.0 / rates.attitude,
            inertia_kg_m2=plant.inertia_b,
            mass_kg=plant.mass_kg,
            params=params_of(c, self.controller_kind, ATTITUDE_CONTROLLERS),
        )
        self.height_ctrl = HeightController(c.height, 1.0 / rates.height, plant.mass_kg, plant.gravity)
        sp = scn.setpoints
        self.plan = (
            WaypointPlan([(w.x_m, w.y_m, w.z_m) for w in sp.waypoints], sp.acceptance_radius_m, sp.hold_s)
            if sp.waypoints
            else None
        )
        self.position_ctrl = PositionController(c.position, 1.0 / rates.position, plant.gravity)
        # Position control flies the waypoints, or holds the start position when the scenario gives
        # neither waypoints nor attitude steps (a hover "holds"; attitude steps are flown as given).
        self.position_mode = bool(sp.waypoints) or (not sp.attitude and sp.hold_position)
        self.mixer = Mixer.from_plant(plant)
        self.att_schedule = attitude_schedule(sp, math.radians(v.start_yaw_deg))
        self.schedule = Schedule.of(
            rates, plant.dt_s, scn.duration_s, v.hold_s, self.sensors.tick_divisor, self.disturbances.tick_divisor
        )
        self.log: FlightLog | None = None  # set by begin()
        self.k = 0  # the next physics tick to fly
        self.next_guide = 0  # the next tick at which guidance has work (a lockstep group reads it)
        self.done = False
        self._fast: FastPath | None = None  # the solo loop's kernel for the IMU-rate ticks (_fast_path)
        self._fast_built = False

    # --- stepping --------------------------------------------------------------------------------
    def begin(self, live: Callable[[FlightLog], LiveSink] | None = None) -> FlightLog:
        """Build the stages on a fresh bus and allocate the log (written as the flight advances)."""
        if self.log is not None:
            raise RuntimeError("a Flight flies once: make a new one")
        scn, plant, s = self.scn, self.plant, self.schedule
        v = scn.vehicle
        if s.hold_ticks < s.base:  # never held (the loop holds after each step of the hold): no hand
            plant.release()
        bus = self.bus = Bus()
        self.navigation = nav = Navigation(
            bus,
            ahrs=self.ahrs,
            truth_attitude=self.truth_attitude,
            altitude=self.altitude,
            active=self.estimator_kind,
            horizontal=self.horizontal,
            range_to_height=self.range_to_height,
            plant=plant,
            estimator_hz=scn.rates_hz.estimator,
            imu_period=s.imu,
            start_z=float(self.start_w[2]),
        )
        log = self.log = FlightLog.allocate(
            s.n_ticks // s.log + 1,
            nav.health_names,
            estimators=tuple(self.altitude),
            scenario=scn.name,
            controller=self.controller_kind,
            estimator=self.estimator_kind,
            seed=self.seed,
            log_hz=scn.rates_hz.log,
        )
        nav.set_columns(log.columns)
        log.windows = [Window(*w) for w in self.sensors.windows()]
        log.hold_s = scn.vehicle.hold_s
        log.rest_height_m = plant.rest_height_m()
        if self.physical is not None and plant.nominal_values is not None and plant.true_values is not None:
            log.physical = record(
                self.physical, plant.nominal_values, plant.true_values, scn.disturbances.wind.mean_mps
            )
        log.steps = self._steps()
        log.emitters = tracks(scn.jammers, scn.spoofers, scn.duration_s)
        start = self.start_w
        self._start_xyz = tuple(start.tolist())
        self.guidance = guidance = Guidance(
            bus,
            setpoints=scn.setpoints,
            attitude_schedule=self.att_schedule,
            plan=self.plan,
            position_ctrl=self.position_ctrl,
            position_mode=self.position_mode,
            yaw_hold_rad=math.radians(v.start_yaw_deg),
            start_xy=start[:2],
            schedule=s,
        )
        if self.plan is not None:  # waypoints set z_sp once flying; during the hold the setpoint is the start height
            bus.z_sp = float(start[2])
        collective = plant.hover_thrust_n * 4 if not v.start_on_ground else 0.0
        self.height = height = HeightControl(bus, self.height_ctrl, collective)
        self.attitude = attitude = AttitudeControl(
            bus, self.attitude_ctrl, self.mixer, plant.apply, max(1, scn.rates_hz.attitude // scn.rates_hz.imu)
        )
        self.logger = Logger(
            log,
            plant,
            (nav.log, guidance.log, height.log, attitude.log, self._log_gnss_link),
            nav.health_row,
            live(log) if live else None,
            s.log,
        )
        self.visit_before, self.visit_after = self._split_visit()
        self.visit = self._visitor()
        return log

    def advance(self, n_ticks: int | None = None) -> bool:
        """Fly the next `n_ticks` physics ticks (None: to the end); False once the flight is over.

        It stops at the first visited tick at or after that (visited ticks are the multiples of
        `schedule.base`), so the physics is always stepped in the same chunks, whatever the split.
        """
        if self.log is None:
            raise RuntimeError("call begin() before advance()")
        if self.done:
            return False
        s, plant, visit = self.schedule, self.plant, self.visit
        base, end, hold, dt = s.base, s.n_ticks, s.hold_ticks, s.dt_s
        k = self.k
        stop = end + 1 if n_ticks is None else min(k + n_ticks, end + 1)
        step_physics, hold_still, unstable = plant.step, plant.hold, plant.unstable
        fast = self._fast_path()
        if fast is not None:
            fast.export(0)  # what changed between the calls (a held setpoint or collective)
            only = np.zeros(1, dtype=np.int64)
        try:
            while k < stop:
                if fast is None:
                    if visit(k):
                        break
                elif (row := fast.candidate(k, end)) < 0 or fast.take(k, k * dt, row, k >= hold, only):
                    fast.sync(0)  # the kernel's ticks since the last visit, into the stages' objects
                    if visit(k):
                        break
                    fast.export(0)
                step = base if k + base <= end else end - k
                step_physics(step)
                if unstable():  # MuJoCo reset the physics in these steps: nothing may fly on from its state
                    self.physics_unstable(k)
                    break
                k += step
                if k <= hold:
                    hold_still(k + base > hold)  # the last hold lets go
        except PluginError as exc:
            self.plugin_failed(exc, k)
        if fast is not None:
            fast.sync(0)  # the stages' objects are current between the calls
        self.k = k
        return not self.done

    def _fast_path(self) -> FastPath | None:
        """The kernel for the IMU-rate ticks where nothing else is due (uavctl.lockstep.fast, a group of this
        one flight), built at the first `advance`; None where this flight is always visited in Python."""
        if not self._fast_built:
            from uavctl.lockstep.fast import FastPath  # (it imports this module)

            self._fast_built = True
            if not self.kernel_ticks:
                return None
            d = self.plant.data
            fast = FastPath([self], d.ctrl[None, :], d.sensordata[None, :])
            self._fast = fast if fast.flies(0) else None
        return self._fast

    def physics_unstable(self, k: int) -> None:
        """MuJoCo found the physics unstable in the steps after tick k and reset it: the flight has diverged at
        k (the last state it saw), with MuJoCo's warning as the cause; no stage sees the reset state."""
        log = self.log
        log.outcome, log.outcome_cause = "diverged", self.plant.instability()
        log.outcome_time_s = k * self.schedule.dt_s
        self.done = True

    def plugin_failed(self, exc: PluginError, k: int) -> None:
        """A plug-in failed at tick k: the run's outcome, with the plug-in's name and error."""
        log = self.log
        log.outcome, log.outcome_cause, log.outcome_time_s = "error", str(exc), k * self.schedule.dt_s
        self.done = True

    def _visitor(self) -> Callable[[int], bool]:
        """The stages of one visited tick k, in their order, as one call: `visit(k)` is True once the
        flight is over (an outcome, or the last tick). The physics step after it is the caller's (the
        solo loop's `plant.step`, or a lockstep group's batch step)."""
        before, after, attitude = self.visit_before, self.visit_after, self.attitude.step

        def visit(k: int) -> bool:
            if before(k):
                attitude()
            return after(k)

        return visit

    def _split_visit(self) -> tuple[Callable[[int], bool], Callable[[int], bool]]:
        """Tick k's stages before attitude control, `before(k)` (True when attitude control is due), and
        after it, `after(k)` (the logger and the outcome; True once the flight is over). A lockstep group
        calls them around one vectorized attitude call for all its flights (uavctl.lockstep.group)."""
        s, plant = self.schedule, self.plant
        dt, end, hold = s.dt_s, s.n_ticks, s.hold_ticks
        p_est, p_hgt, p_att, p_log = s.estimator, s.height, s.attitude, s.log
        # the stages' calls, bound once (an attribute lookup per call adds up at 500 Hz)
        poll, disturb = self.sensors.poll, self.disturbances.apply
        sense, estimate, guide = self.navigation.sense, self.navigation.estimate, self.guidance.step
        height, write = self.height.step, self.logger.write
        outcome_of, start = self._outcome, self._start_xyz
        next_guide = 0  # the next tick at which guidance has work

        def before(k: int) -> bool:
            nonlocal next_guide
            t = k * dt
            meas = poll(k)  # sensing: sensors (+ interference)
            flying = k >= hold  # before that the vehicle is held while the estimators align
            if flying:
                # Not while held: the pinned vehicle's accelerometer must read rest (the holding hand
                # would cancel the wind), or the at-rest alignment learns the wind as a sensor bias.
                disturb(plant, k)
            sense(k, meas)
            if k % p_est == 0:
                estimate(t)
            if k >= next_guide:  # guidance says when it next has work (most ticks it has none)
                next_guide = self.next_guide = guide(k, t, flying)
            if flying:
                if k % p_hgt == 0:
                    height()
                return k % p_att == 0
            return False

        def after(k: int) -> bool:
            if k % p_log == 0:
                t = k * dt
                pos, vel = write(t)
                outcome = outcome_of(pos, vel, start) if k >= hold else None
                if outcome is not None:
                    log = self.log
                    log.outcome, log.outcome_cause = outcome
                    log.outcome_time_s = t
                    self.done = True
                    return True
            if k == end:
                self.done = True
                return True
            return False

        return before, after

    def finish(self) -> FlightLog:
        """Close the flight (flying it to the end if needed) and return its log, trimmed to the rows written."""
        if self.log is None:
            raise RuntimeError("call begin() before finish()")
        self.advance()
        self.logger.flush()
        self.log.trim()
        ekf = self.altitude.get("ekf")
        if ekf is not None:  # the EKF's track, innovations and sensor state changes
            ekf.record_into(self.log)
        return self.log

    def run(self, live: Callable[[FlightLog], LiveSink] | None = None) -> FlightLog:
        """Fly the whole flight once; `live(log)` may return a sink that is handed rows as they are written."""
        self.begin(live)
        return self.finish()

    @property
    def t_s(self) -> float:
        """s, the time of the next tick to fly."""
        return self.k * self.schedule.dt_s

    # --- between steps ---------------------------------------------------------------------------
    def set_attitude_controller(self, controller: AttitudeController) -> None:
        """Fly this attitude controller from the next attitude tick on (after begin())."""
        self._fast, self._fast_built = None, True  # the kernel holds the old controller's state: Python from now on
        self.attitude_ctrl = controller
        self.attitude.set_controller(controller)

    def hold_attitude_setpoint(self, setpoint_rad: np.ndarray | None) -> None:
        """Roll, pitch, yaw setpoint (rad) for the attitude controller from now on; None: guidance's again."""
        self.guidance.hold_attitude(setpoint_rad)

    def hold_collective(self, collective_n: float | None) -> None:
        """Collective thrust (N) from now on instead of the height loop's; None: the height loop's again."""
        self.height.hold_collective(collective_n)

    def _outcome(
        self, pos: list[float], vel: list[float], start: tuple[float, float, float]
    ) -> tuple[str, str] | None:
        """("crashed" | "diverged", cause) when the flight has ended badly, else None (true position, velocity)."""
        px, py, pz = pos
        vx, vy, vz = vel
        # x - x is 0 for a finite x and NaN for an infinite or NaN one: one comparison for the six
        if (px - px) + (py - py) + (pz - pz) + (vx - vx) + (vy - vy) + (vz - vz) != 0.0:
            return "diverged", "non-finite state"
        sx, sy, sz = start
        if math.hypot(px - sx, py - sy, pz - sz) > RUNAWAY_DISTANCE_M:
            return "diverged", f"more than {RUNAWAY_DISTANCE_M:.0f} m from the start"
        if math.hypot(vx, vy, vz) > RUNAWAY_SPEED_MPS:
            return "diverged", f"faster than {RUNAWAY_SPEED_MPS:.0f} m/s"
        cause = self.plant.check_crash()
        return ("crashed", cause) if cause else None

    def _steps(self) -> list[Step]:
        """Setpoint steps, for the step-response metrics."""
        sp = self.scn.setpoints
        steps = []
        if sp.altitude_interp == "step" and not sp.waypoints:
            for a, b in zip(sp.altitude, sp.altitude[1:], strict=False):
                if b.z_m != a.z_m:
                    steps.append(Step("altitude", b.t_s, a.z_m, b.z_m))
        prev = (0.0, 0.0, math.radians(self.scn.vehicle.start_yaw_deg))
        for t, angles in self.att_schedule:
            for channel, before, after in zip(("roll", "pitch", "yaw"), prev, angles, strict=True):
                if after != before:
                    steps.append(Step(channel, t, before, after))
            prev = angles
        return steps

