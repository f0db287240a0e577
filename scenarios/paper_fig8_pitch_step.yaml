name: paper_fig8_pitch_step
description: |
  The paper's Fig. 8: a 5 deg pitch step from level at 2 s while hovering at 5 m, under interference
  (electromagnetic noise bursts and spikes on the IMU from 2 s) and disturbance (turbulent wind). The
  vehicle steps back to level at 5 s and then takes two torque kicks (the paper's "sudden noise in the
  environment"), so the first step measures the tracking and the second the disturbance rejection.
duration_s: 8.0
seed: 8
vehicle:
  start_pos_m: [0.0, 0.0, 5.0]
setpoints:
  altitude:
    - {t_s: 0.0, z_m: 5.0}
  attitude:
    - {t_s: 2.0, pitch_deg: 5.0}
    - {t_s: 5.0, pitch_deg: 0.0}
interference:
  - {kind: noise, target: gyro, start_s: 2.0, duration_s: 6.0, factor: 4.0}
  - {kind: noise, target: accel, start_s: 2.0, duration_s: 6.0, factor: 4.0}
  - {kind: outliers, target: gyro, start_s: 2.0, duration_s: 6.0, probability: 0.01, size: 0.5}
disturbances:
  wind:
    mean_mps: [2.0, 0.0, 0.0]
    turbulence: {wind20_mps: 5.0}
  pushes:
    - {start_s: 6.0, duration_s: 0.1, torque_nm: [0.0, 0.3, 0.0]}
    - {start_s: 7.0, duration_s: 0.1, torque_nm: [0.2, -0.3, 0.0]}
