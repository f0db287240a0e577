name: payload_gust_imu_jam
description: |
  Harder: hold 4 m in moderate turbulence while a 0.3 kg payload is picked up at 8 s (the controllers
  are not told), a 6 m/s gust hits at 14 s, and from 18 s the IMU is jammed: accelerometer bias step,
  gyro noise x5 and spikes, while the barometer drifts.
duration_s: 30.0
seed: 41
vehicle:
  start_pos_m: [0.0, 0.0, 4.0]
setpoints:
  altitude:
    - {t_s: 0.0, z_m: 4.0}
disturbances:
  wind:
    mean_mps: [3.0, 1.0, 0.0]
    turbulence: {wind20_mps: 10.0}
    gusts:
      - {start_s: 14.0, duration_s: 2.0, peak_mps: [0.0, 6.0, 0.0]}
  payload:
    - {t_s: 8.0, extra_mass_kg: 0.3}
interference:
  - {kind: bias, target: accel, start_s: 18.0, duration_s: 8.0, step: [0.3, 0.0, 0.4]}
  - {kind: noise, target: gyro, start_s: 18.0, duration_s: 8.0, factor: 5.0}
  - {kind: outliers, target: gyro, start_s: 18.0, duration_s: 8.0, probability: 0.02, size: 1.0}
  - {kind: bias, target: baro, start_s: 18.0, duration_s: 12.0, ramp: 0.1}
