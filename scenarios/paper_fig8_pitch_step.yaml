name: paper_fig8_pitch_step
description: |
  The paper's Fig. 8: a 5 deg pitch step from level at 2 s while hovering at 5 m, under interference
  (electromagnetic noise bursts on the IMU) and disturbance (turbulent wind and two torque kicks, the
  "sudden noise in the environment" of the paper). Compare PID and ADRC overshoot.
duration_s: 8.0
seed: 8
vehicle:
  start_pos_m: [0.0, 0.0, 5.0]
setpoints:
  altitude:
    - {t_s: 0.0, z_m: 5.0}
  attitude:
    - {t_s: 2.0, pitch_deg: 5.0}
interference:
  - {kind: noise, target: gyro, start_s: 3.0, duration_s: 4.0, factor: 4.0}
  - {kind: noise, target: accel, start_s: 3.0, duration_s: 4.0, factor: 4.0}
  - {kind: outliers, target: gyro, start_s: 3.0, duration_s: 4.0, probability: 0.01, size: 0.5}
