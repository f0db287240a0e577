"""Navigation: attitude (AHRS) at the IMU rate; altitude and horizontal estimators at the estimator rate.

Between two estimator steps it averages the AHRS's world accelerations (the 100 Hz estimators take the
mean of the 500 Hz samples, as PX4 EKF2 does) and collects the height observations (barometer, GNSS/RTK,
ultrasonic as `HeightSample`). Every altitude estimator runs side by side on the same data; the one the
flight names closes the loop (or the labelled "truth"). After each horizontal step it hands the AHRS the
GNSS-aided motion acceleration. It reads measurements only, except in the labelled truth modes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from uavctl.estimation import AltitudeEstimator, heights
from uavctl.estimation.attitude import AccelFreeze, Ahrs, TruthAttitude
from uavctl.estimation.horizontal import HorizontalEstimator
from uavctl.flightlog import HEIGHT_PREFIX, HEIGHT_SOURCES, Columns
from uavctl.gnss.receiver import FIX_NAMES
from uavctl.messages import FIX_CODES, AltitudeEstimate, GnssSample, HeightSample, Measurements
from uavctl.plant import Plant
from uavctl.stages.bus import Bus
from uavctl.stages.logger import column_run

MOTION_ACC_ALPHA = 0.1  # low-pass of the AHRS's motion acceleration per estimator step (tau ~0.1 s at 100 Hz)
_SOURCE_CODE = {name: i for i, name in enumerate(HEIGHT_SOURCES)}
_FIX_STATE = {name: i for i, name in enumerate(FIX_NAMES)}  # GnssStatus.fix_type -> the log's code
_GNSS_USE = {"none": 0, "fused": 1, "rejected": 2, "spoofed": 3}  # HorizontalEstimate.gnss_use
# the columns HeightObservations.log and Navigation.log write, each run in one assignment
_MEAS = column_run("meas_baro_z", "meas_gnss_z", "meas_gnss_fix", "meas_range_z", "meas_gnss_xy", "gnss_fix_state",
                   "gnss_cn0", "gnss_agc", "gnss_hacc", "gnss_vacc")
_EST = column_run("est_gnss_use", "est_z", "est_vz", "est_z_std", "est_vz_std", "est_source", "est_euler",
                  "est_pos_xy")


class HeightObservations:
    """Barometer, GNSS and ultrasonic samples as height observations, and the newest of each for the log."""

    def __init__(self, range_to_height: heights.RangeToHeight) -> None:
        self._range_to_height = range_to_height
        self.pending: list[HeightSample] = []  # since the last estimator step
        # the newest measurement of each height sensor since the last log row (NaN: none)
        self.baro_z = self.gnss_z = self.range_z = math.nan
        self.fix = 0
        # the receiver's newest position and status, held between samples: x, y, fix, C/N0, AGC, hAcc, vAcc
        self.receiver = [math.nan] * 7
        self.gnss_held_out = False  # the horizontal filter suspects spoofing: no GNSS heights either

    def add(self, meas: Measurements, euler_rad) -> None:
        """Turn the tick's barometer, GNSS and range samples into heights (the range with the estimated tilt)."""
        pending = self.pending
        if meas.baro is not None:
            pending.append(heights.from_baro(meas.baro))
            self.baro_z = meas.baro.height_m
        if meas.gnss is not None:
            g = meas.gnss
            if g.status is not None:
                st = g.status
                self.receiver = [*g.pos_w.tolist()[:2], _FIX_STATE[st.fix_type], st.cn0_dbhz, st.agc_db,
                                 g.sigma_h_m, g.sigma_v_m]
            h = heights.from_gnss(g)
            if h is not None and not self.gnss_held_out:
                pending.append(h)
                self.gnss_z = h.z_m
                self.fix = FIX_CODES[meas.gnss.fix]
        if meas.range is not None:
            h = self._range_to_height(meas.range, euler_rad)
            pending.append(h)
            self.range_z = h.z_m

    def take(self) -> list[HeightSample]:
        """The observations since the last call (a new list starts: an estimator may keep the old one)."""
        out, self.pending = self.pending, []
        return out

    def log(self, row: list) -> None:
        # meas_baro_z, meas_gnss_z, meas_gnss_fix, meas_range_z, then the receiver's: meas_gnss_xy, gnss_fix_state,
        # gnss_cn0, gnss_agc, gnss_hacc, gnss_vacc
        row[_MEAS] = [self.baro_z, self.gnss_z, self.fix, self.range_z, *self.receiver]
        self.baro_z = self.gnss_z = self.range_z = math.nan
        self.fix = 0


class Navigation:
    """The estimators of one vehicle, writing bus.att (IMU rate), bus.alt and bus.hor (estimator rate).

    `ahrs` None: the attitude is the labelled truth (`truth_attitude` of `plant.truth()`). `active` is the
    name (in `altitude`) of the estimator that closes the loop; a name not in it is the labelled truth.
    """

    def __init__(
        self,
        bus: Bus,
        *,
        ahrs: Ahrs | None,
        truth_attitude: TruthAttitude,
        altitude: Mapping[str, AltitudeEstimator],
        active: str,
        horizontal: HorizontalEstimator,
        range_to_height: heights.RangeToHeight,
        plant: Plant,
        estimator_hz: int,
        imu_period: int,
        start_z: float,
    ) -> None:
        self.bus = bus
        self._ahrs = ahrs
        self._ahrs_update = ahrs.update if ahrs is not None else None
        # a frozen accelerometer: the AHRS runs on the gyro, the estimators get no acceleration
        self._freeze = AccelFreeze(ahrs.config.accel_freeze_samples) if ahrs is not None else None
        self._accel_frozen = False
        self._truth_attitude = truth_attitude
        self._accel_xy_w = (ahrs if ahrs is not None else truth_attitude).accel_xy_w
        self._plant = plant  # read only in the labelled truth modes
        self.altitude = altitude
        self._active = altitude.get(active)
        self._height_cols: tuple[tuple[int, AltitudeEstimator], ...] = ()  # set_columns
        self.horizontal = horizontal
        self.heights = HeightObservations(range_to_height)
        self._est_hz = estimator_hz
        self._imu_period = imu_period
        self._pending_gnss: GnssSample | None = None  # the newest GNSS sample since the last estimator step
        self._mx = self._my = 0.0  # m/s², the AHRS's motion acceleration (low-passed d/dt of the velocity)
        # sums of the attitude stage's accelerations since the last estimator step
        self._acc_up = self._acc_x = self._acc_y = 0.0
        self._acc_n = 0
        # every sensor any of the estimators judges, in their order (the built-ins' names come first)
        self.health_names = tuple(dict.fromkeys(n for est in altitude.values() for n in est.sensor_names))
        # the altitude EKF judges the sensors' states (it flies in every flight); other names stay 0
        self._ekf = altitude.get("ekf")
        ekf_names = tuple(self._ekf.sensor_names) if self._ekf is not None else ()
        self._ekf_index = [ekf_names.index(n) if n in ekf_names else -1 for n in self.health_names]
        self._ekf_states: tuple[int, ...] | None = None
        self._health_row: list[int] = [0] * len(self.health_names)
        bus.att = truth_attitude.estimate(plant.truth()) if ahrs is None else ahrs.initial()
        # until the first estimator step (at tick 0): the start height, as the estimators were reset to
        bus.alt = AltitudeEstimate(t_s=0.0, z_m=start_z, vz_mps=0.0, az_mps2=0.0, z_std_m=0.0, vz_std_mps=0.0,
                                   source="none")
        bus.hor = horizontal.estimate()

    def set_columns(self, columns: Columns) -> None:
        """Where the log keeps each estimator's height (its height_<name> column)."""
        self._height_cols = tuple((columns[HEIGHT_PREFIX + name], est) for name, est in self.altitude.items())

    def sense(self, k: int, meas: Measurements) -> None:
        """Every visited tick: the AHRS on a new IMU sample (accumulating its accelerations), the heights."""
        update = self._ahrs_update
        if update is not None:
            if meas.imu is None:
                att = None
            else:
                frozen = self._freeze.update(meas.imu.accel_b)
                if frozen != self._accel_frozen:
                    self._accel_frozen = frozen
                    if self._ekf is not None:
                        self._ekf.set_accel_stuck(frozen)
                att = self.bus.att = update(meas.imu, meas.mag, not frozen)
                if frozen:  # its accelerations are not accumulated: the estimators see no IMU data
                    att = None
        elif k % self._imu_period == 0:
            att = self.bus.att = self._truth_attitude.estimate(self._plant.truth())
        else:
            att = None
        if att is not None:  # accumulate its accelerations for the estimator-rate filters
            ax, ay = self._accel_xy_w()
            self._acc_up += att.accel_up_mps2
            self._acc_x += ax
            self._acc_y += ay
            self._acc_n += 1
        if meas.baro is not None or meas.gnss is not None or meas.range is not None:
            if meas.gnss is not None:
                self._pending_gnss = meas.gnss
            self.heights.add(meas, self.bus.att.euler_rad)

    def estimate(self, t: float) -> None:
        """At the estimator rate: every altitude estimator, the horizontal one, the AHRS's motion acceleration."""
        bus = self.bus
        n = self._acc_n
        acc_up = self._acc_up / n if n else None
        acc_xy = (self._acc_x / n, self._acc_y / n) if n else None
        pending = self.heights.take()
        for est in self.altitude.values():
            est.step(t, acc_up, pending)
        vx_prev, vy_prev = bus.hor.vel_xy_mps.tolist()
        hor = bus.hor = self.horizontal.step(t, acc_xy, self._pending_gnss)
        self._pending_gnss = None
        self.heights.gnss_held_out = self.horizontal.monitor.spoofed
        if self._ahrs is not None:
            # GNSS-aided motion acceleration for the AHRS (d/dt of the filtered velocity, low-passed)
            vx, vy = hor.vel_xy_mps.tolist()
            self._mx += MOTION_ACC_ALPHA * ((vx - vx_prev) * self._est_hz - self._mx)
            self._my += MOTION_ACC_ALPHA * ((vy - vy_prev) * self._est_hz - self._my)
            self._ahrs.set_motion_acceleration((self._mx, self._my, 0.0))
        active = self._active
        bus.alt = active.estimate() if active is not None else self._true_altitude(t, acc_up or 0.0)
        self._acc_up = self._acc_x = self._acc_y = 0.0
        self._acc_n = 0

    def health_row(self) -> list[int]:
        """Each sensor's state as the altitude EKF judges it (0 healthy, 1 suspect, 2 isolated), in
        `health_names` order; the EKF flies in every flight, beside the estimator that closes the loop."""
        ekf = self._ekf
        if ekf is not None and ekf.sensor_states is not self._ekf_states:  # a new tuple when one changes
            states = self._ekf_states = ekf.sensor_states
            self._health_row = [states[i] if i >= 0 else 0 for i in self._ekf_index]
        return self._health_row

    def log(self, row: list) -> None:
        bus = self.bus
        alt, hor = bus.alt, bus.hor
        self.heights.log(row)
        row[_EST] = [_GNSS_USE[hor.gnss_use], alt.z_m, alt.vz_mps, alt.z_std_m, alt.vz_std_mps,
                     _SOURCE_CODE[alt.source], *bus.att.euler_rad.tolist(), *hor.pos_xy_m.tolist()]
        for col, est in self._height_cols:
            row[col] = est.estimate().z_m

    def _true_altitude(self, t: float, accel_up: float) -> AltitudeEstimate:
        """The labelled "truth" altitude estimate (isolating controllers from estimation)."""
        plant = self._plant
        return AltitudeEstimate(
            t_s=t,
            z_m=float(plant.pos_w[2]),
            vz_mps=float(plant.vel_w[2]),
            az_mps2=accel_up,
            z_std_m=0.0,
            vz_std_mps=0.0,
            source="none",
            health={},
        )
