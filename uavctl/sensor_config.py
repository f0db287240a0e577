"""The sensors' settings: noise, bias, drift, quantization and latency of each sensor (the `sensors:` block
of a scenario), validated; numbers and sources in docs/sensors.md. uavctl.sensors samples them.
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, model_validator

from uavctl.config import Strict
from uavctl.gnss.receiver import ReceiverConfig

G0 = 9.80665  # m/s², standard gravity (the unit "g" of IMU datasheets)
Latency = Annotated[float, Field(ge=0.0, le=1.0)]
NonNeg = Annotated[float, Field(ge=0.0)]


class ImuConfig(Strict):
    """Accelerometer and gyro (body frame), the IMU of the flight controller.

    accel_noise_density: white noise, m/s²/√Hz, [0, 1]; σ per sample = density·√rate.
    accel_turn_on_bias_sigma: 1-σ of the bias drawn once per run, per axis, m/s², [0, 5]; default
      0.2/3: docs/design.md's (section 5) "turn-on up to 0.2 m/s²" as 3σ, a calibrated part (docs/sensors.md).
    accel_bias_random_walk: bias random walk, m/s³/√Hz, [0, 1] (bias σ grows as density·√t).
    accel_lsb: quantization step, m/s², [0, 1]; 0 = none. Default: MPU-6000/9250 at ±16 g, 1/2048 g.
    gyro_noise_density: rad/s/√Hz, [0, 1]. gyro_turn_on_bias_sigma: rad/s, [0, 1] (up to 8.7e-3 as 3σ).
    gyro_bias_random_walk: rad/s²/√Hz, [0, 1]. gyro_lsb: rad/s, [0, 1]; MPU-6000/9250 at ±2000 °/s.
    latency_s: s, [0, 1], a whole number of physics ticks.
    """

    accel_noise_density: Annotated[float, Field(ge=0.0, le=1.0)] = 4.0e-3
    accel_turn_on_bias_sigma: Annotated[float, Field(ge=0.0, le=5.0)] = 0.2 / 3.0
    accel_bias_random_walk: Annotated[float, Field(ge=0.0, le=1.0)] = 6.0e-3
    accel_lsb: Annotated[float, Field(ge=0.0, le=1.0)] = G0 / 2048.0
    gyro_noise_density: Annotated[float, Field(ge=0.0, le=1.0)] = 3.394e-4
    gyro_turn_on_bias_sigma: Annotated[float, Field(ge=0.0, le=1.0)] = 8.727e-3 / 3.0
    gyro_bias_random_walk: Annotated[float, Field(ge=0.0, le=1.0)] = 3.879e-5
    gyro_lsb: Annotated[float, Field(ge=0.0, le=1.0)] = math.radians(1.0) / 16.4
    latency_s: Latency = 0.0


class MagConfig(Strict):
    """Magnetometer, body frame, in the unit of the model's `magnetic` option (gauss in models/scene.xml).

    noise_density: unit/√Hz, [0, 1]. turn_on_bias_sigma: unit, [0, 1] (0: the Gazebo PX4 model has none).
    bias_random_walk: unit/s/√Hz, [0, 1]. latency_s: s, [0, 1], whole physics ticks.
    """

    noise_density: Annotated[float, Field(ge=0.0, le=1.0)] = 4.0e-4
    turn_on_bias_sigma: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    bias_random_walk: Annotated[float, Field(ge=0.0, le=1.0)] = 6.4e-6
    latency_s: Latency = 0.0


class BaroConfig(Strict):
    """Barometer (MS5611): ISA pressure of the true height, errors in pressure, back to a height.

    noise_pa: white noise per sample (per conversion), Pa, [0, 1000]; 3.6 Pa is 0.30 m at sea level.
    lsb_pa: pressure resolution, Pa, [0, 100]; 0 = none (MS5611 reports 0.01 mbar = 1 Pa).
    drift_sigma_pa: Gauss–Markov drift, stationary 1-σ, Pa, [0, 1e4]; starts at 0 at t = 0.
    drift_tau_s: its correlation time, s, (0, 1e6].
    drift_ramp_pa_s: a steady drift on top (warming up), Pa/s, [-100, 100].
    site_altitude_m: altitude of the world origin above mean sea level, m, [-400, 8000].
    latency_s: s, [0, 1], whole physics ticks.
    """

    noise_pa: Annotated[float, Field(ge=0.0, le=1000.0)] = 3.6
    lsb_pa: Annotated[float, Field(ge=0.0, le=100.0)] = 1.0
    drift_sigma_pa: Annotated[float, Field(ge=0.0, le=1e4)] = 6.0
    drift_tau_s: Annotated[float, Field(gt=0.0, le=1e6)] = 600.0
    drift_ramp_pa_s: Annotated[float, Field(ge=-100.0, le=100.0)] = 0.0
    site_altitude_m: Annotated[float, Field(ge=-400.0, le=8000.0)] = 0.0
    latency_s: Latency = 0.0


class RtkConfig(Strict):
    """RTK receiver: world position of the body origin; on fix loss, m-level GNSS or nothing.

    sigma_h_m, sigma_v_m: RTK-fixed white noise per sample, horizontal (each axis) and vertical, m, [0, 10].
    gnss_sigma_h_m, gnss_sigma_v_m: standalone GNSS error, 1-σ, m, (0, 100]; a Gauss–Markov process
      with correlation time gnss_tau_s (s, (0, 1e5]) that runs all the time and shows on fix loss.
    latency_s: s, [0, 1], whole physics ticks.
    receiver: the receiver model's thresholds and accuracies (uavctl/gnss/receiver.py).
    """

    sigma_h_m: Annotated[float, Field(ge=0.0, le=10.0)] = 0.01
    sigma_v_m: Annotated[float, Field(ge=0.0, le=10.0)] = 0.02
    gnss_sigma_h_m: Annotated[float, Field(gt=0.0, le=100.0)] = 1.0  # gt: the GNSS error model divides by it
    gnss_sigma_v_m: Annotated[float, Field(gt=0.0, le=100.0)] = 1.5
    gnss_tau_s: Annotated[float, Field(gt=0.0, le=1e5)] = 60.0
    latency_s: Latency = 0.11
    receiver: ReceiverConfig = Field(default_factory=ReceiverConfig)


class UltrasonicConfig(Strict):
    """Ultrasonic rangefinder (HC-SR04) on MuJoCo's rangefinder along body −z.

    sigma_m: white noise per sample, m, [0, 1]; sigma_rel: plus this fraction of the range, [0, 1].
    min_m, max_m: valid window, m, (0, 20]; a reading outside it, or no echo, gives no sample.
    latency_s: s, [0, 1], whole physics ticks.
    """

    sigma_m: Annotated[float, Field(ge=0.0, le=1.0)] = 0.01
    sigma_rel: Annotated[float, Field(ge=0.0, le=1.0)] = 0.01
    min_m: Annotated[float, Field(gt=0.0, le=20.0)] = 0.2
    max_m: Annotated[float, Field(gt=0.0, le=20.0)] = 4.0
    latency_s: Latency = 0.01

    @model_validator(mode="after")
    def _window_ordered(self) -> UltrasonicConfig:
        if self.max_m <= self.min_m:
            raise ValueError(f"max_m: {self.max_m} m must exceed min_m {self.min_m} m")
        return self


class SensorsConfig(Strict):
    """One block per sensor (rates are in `rates_hz`)."""

    imu: ImuConfig = Field(default_factory=ImuConfig)
    mag: MagConfig = Field(default_factory=MagConfig)
    baro: BaroConfig = Field(default_factory=BaroConfig)
    rtk: RtkConfig = Field(default_factory=RtkConfig)
    ultrasonic: UltrasonicConfig = Field(default_factory=UltrasonicConfig)
