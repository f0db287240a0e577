"""The pieces that keep a flight up through an accelerometer freeze or an IMU gap (issue 11):
the freeze check, the AHRS's gyro-only mode and step clamp, the EKF's and the complementary filter's
"accel" health, the height loop's fallback without a measured az, and the attitude stage's hold."""

from __future__ import annotations

import math

import numpy as np

from uavctl.control.gains import HeightGains, PidGains
from uavctl.control.height import HeightController
from uavctl.estimation import Ahrs, AhrsConfig
from uavctl.estimation.altitude_ekf import AltitudeEkf
from uavctl.estimation.attitude import AccelFreeze
from uavctl.estimation.complementary import ComplementaryFilter
from uavctl.messages import AltitudeEstimate, ImuSample
from uavctl.sensors import ImuConfig
from uavctl.stages import AttitudeControl, Bus

G = 9.81
FIELD = (0.21, 0.0, -0.42)


def test_a_repeating_accelerometer_is_frozen_and_a_noisy_one_never():
    # GIVEN the default accelerometer's noise and quantization (ImuConfig) for 10 s at 500 Hz
    cfg = ImuConfig()
    rng = np.random.default_rng(3)
    sigma = cfg.accel_noise_density * math.sqrt(500.0)
    check = AccelFreeze(AhrsConfig().accel_freeze_samples)
    live = [check.update(np.round((np.array([0.0, 0.0, G]) + rng.normal(0, sigma, 3)) / cfg.accel_lsb)
                         * cfg.accel_lsb) for _ in range(5000)]
    # THEN a live accelerometer is never frozen
    assert not any(live)
    # WHEN it repeats its last value: frozen from the 10th equal sample on, live again at the next change
    last = np.array([0.1, -0.2, 9.8])
    frozen = [check.update(last) for _ in range(12)]
    assert frozen == [False] * 9 + [True] * 3
    assert not check.update(last + 0.01)


def test_without_a_valid_accelerometer_the_ahrs_keeps_its_tilt_on_the_gyro():
    # GIVEN an aligned AHRS, level, and an accelerometer that reads a 30 deg tilt for 2 s (a frozen reading)
    ahrs = Ahrs(FIELD, AhrsConfig(kp_accel=1.0), initial_quat_wb=(1.0, 0.0, 0.0, 0.0))
    f_tilted = np.array([0.0, G * math.sin(math.radians(30.0)), G * math.cos(math.radians(30.0))])
    for k in range(1000):
        est = ahrs.update(ImuSample(k * 0.002, f_tilted, np.zeros(3)), accel_valid=False)
    # THEN it stays level (and learnt no gyro bias from it); with the accelerometer valid it would tilt
    assert abs(est.euler_rad[0]) < 1e-9
    assert ahrs.gyro_bias_rad_s == (0.0, 0.0, 0.0)
    for k in range(1000, 2000):
        est = ahrs.update(ImuSample(k * 0.002, f_tilted, np.zeros(3)))
    assert math.degrees(est.euler_rad[0]) > 10.0


def test_after_an_imu_gap_the_first_rate_is_not_integrated_over_the_whole_gap():
    # GIVEN a level AHRS; the next sample comes 0.3 s later and reads 1 rad/s of roll rate
    cfg = AhrsConfig(kp_accel=0.0, kp_mag=0.0, ki=0.0)
    ahrs = Ahrs(FIELD, cfg, initial_quat_wb=(1.0, 0.0, 0.0, 0.0))
    f = np.array([0.0, 0.0, G])
    ahrs.update(ImuSample(0.0, f, np.zeros(3)))
    est = ahrs.update(ImuSample(0.3, f, np.array([1.0, 0.0, 0.0])))
    # THEN the roll grows by rate x max_dt_s (0.02 rad), not by rate x 0.3 s
    assert math.isclose(est.euler_rad[0], cfg.max_dt_s, rel_tol=1e-9)


def test_the_altitude_estimators_say_when_their_az_is_not_measured():
    # GIVEN the EKF and the complementary filter, past their at-rest alignment
    ekf, cf = AltitudeEkf(), ComplementaryFilter()
    ekf.reset(1.0), cf.reset(1.0)
    for k in range(150):
        ekf.step(k * 0.01, 0.0, [])
        cf.step(k * 0.01, 0.0, [])
    assert ekf.estimate().health["accel"] and cf.estimate().health["accel"]
    # WHEN a step has no accelerometer data (an IMU gap): the accel is isolated for "no data"
    assert not ekf.step(1.5, None, []).health["accel"]
    assert not cf.step(1.5, None, []).health["accel"]
    assert ekf.sensor_states[ekf.sensor_names.index("accel")] == 2
    assert (ekf.events[-1].sensor, ekf.events[-1].reason) == ("accel", "no data")
    # ... and "stuck" when the IMU stage found it frozen; healthy again with data
    ekf.set_accel_stuck(True)
    ekf.step(1.51, 0.0, [])
    ekf.step(1.52, None, [])
    assert (ekf.events[-1].sensor, ekf.events[-1].state, ekf.events[-1].reason) == ("accel", "isolated", "stuck")
    ekf.set_accel_stuck(False)
    assert ekf.step(1.53, 0.0, []).health["accel"]
    assert ekf.events[-1].state == "healthy"


def _est(vz: float, az: float, accel_ok: bool) -> AltitudeEstimate:
    return AltitudeEstimate(0.0, 0.0, vz, az, 0.01, 0.01, "rtk", {"accel": accel_ok})


def test_without_a_measured_az_the_height_loop_bypasses_its_acceleration_stage():
    g = HeightGains(vel=PidGains(kp=4.0), acc=PidGains(kp=0.5, ki=5.0, i_limit=3.0))
    # GIVEN a climb command and a frozen az = 0 that the vehicle's real acceleration never changes
    frozen, fallback = HeightController(g, 0.01, 1.5, G), HeightController(g, 0.01, 1.5, G)
    for _ in range(200):
        t_frozen = frozen.update(1.0, _est(0.0, 0.0, True), 0.0, 0.0)
        t_fallback = fallback.update(1.0, _est(0.0, 0.0, False), 0.0, 0.0)
    # THEN fed back, the acceleration integral winds to its limit and the thrust to az_max; bypassed,
    # the commanded acceleration is a quarter of the speed loop's plus the integral of the speed error
    # (ArduPilot's vibration compensation), here 0.25·min(4·2·1, 5) + 0.125·4·2·2 s = 3.25 m/s²
    assert frozen.integrals[2] == 3.0 and math.isclose(t_frozen, 1.5 * (G + g.az_max_mps2))
    vz_sp = min(g.pos.kp * 1.0, g.vz_max_up_mps)
    az_sp = min(4.0 * vz_sp, g.az_max_mps2)
    i = min(200 * 0.01 * 0.125 * 4.0 * vz_sp, 3.0)
    assert math.isclose(fallback.integrals[2], i, rel_tol=1e-9)
    assert math.isclose(t_fallback, 1.5 * (G + 0.25 * az_sp + i), rel_tol=1e-9)


class _Counting:
    """An attitude controller that counts its calls and returns a fixed torque."""

    def __init__(self) -> None:
        self.calls = 0

    def update(self, sp, att):
        self.calls += 1
        return np.array([0.1, -0.1, 0.05])


class _Mixer:
    def mix(self, collective, torque):
        return np.full(4, collective / 4) + np.array([torque[0], -torque[0], torque[1], -torque[1]])

    def mix_with_applied(self, collective, torque):
        return self.mix(collective, torque), torque


def test_the_attitude_stage_holds_a_neutral_torque_while_no_new_estimate_comes():
    bus = Bus()
    bus.collective, bus.sp_euler = 14.7, np.zeros(3)
    applied = []
    ctrl = _Counting()
    stage = AttitudeControl(bus, ctrl, _Mixer(), applied.append, imu_period_steps=1)
    bus.att = object()
    stage.step()  # a new estimate: the controller runs
    stage.step()  # one step without one (a single late sample): it still runs
    assert ctrl.calls == 2 and bus.torque.tolist() == [0.1, -0.1, 0.05]
    for _ in range(5):  # an IMU gap: zero torque, the controller is not run
        stage.step()
    assert ctrl.calls == 2 and bus.torque.tolist() == [0.0, 0.0, 0.0]
    assert applied[-1].tolist() == [14.7 / 4] * 4
    bus.att = object()  # the IMU is back
    stage.step()
    assert ctrl.calls == 3
