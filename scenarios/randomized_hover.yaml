name: randomized_hover
description: |
  Hover at 2 m, then a 1 m climb at 6 s, flown by a vehicle drawn per seed (docs/randomization.md):
  mass ±10 % (1 sd), inertia ±20 % per axis, motor lag 20-60 ms per rotor, thrust limit ±5 % per rotor,
  IMU and barometer biases and a mean wind of 1.5 m/s (1 sd) per horizontal axis. The controllers are
  told the nominal vehicle. `uavctl batch scenarios/sweeps/randomized_fleet.yaml` flies the fleet.
duration_s: 12.0
seed: 1
vehicle:
  start_pos_m: [0.0, 0.0, 2.0]
setpoints:
  altitude:
    - {t_s: 0.0, z_m: 2.0}
    - {t_s: 6.0, z_m: 3.0}
disturbances:
  wind:
    turbulence: {wind20_mps: 5.0}
randomize:
  mass: {dist: normal, sd_frac: 0.10}
  inertia: {dist: uniform, low_frac: -0.2, high_frac: 0.2}
  motor_tau: {dist: uniform, low_s: 0.02, high_s: 0.06}
  thrust_max: {dist: normal, sd_frac: 0.05}
  sensor_bias: {accel_sd_mps2: 0.05, gyro_sd_rads: 0.002, baro_sd_m: 0.5}
  wind: {mean_sd_mps: 1.5}
