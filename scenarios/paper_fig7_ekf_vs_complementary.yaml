name: paper_fig7_ekf_vs_complementary
description: |
  The paper's Fig. 7: a reference height profile (climb, hold, descend) flown on barometer and
  ultrasonic only (no RTK, as the paper's vehicle), to compare the EKF's lag and noise with the
  third-order complementary filter's. All three estimators run side by side on the same data.
duration_s: 30.0
seed: 7
vehicle:
  start_pos_m: [0.0, 0.0, 1.0]
setpoints:
  hold_position: false  # no RTK, so no horizontal reference: fly level (altitude mode), as the paper's vehicle
  altitude_interp: linear
  altitude:
    - {t_s: 0.0, z_m: 1.0}
    - {t_s: 3.0, z_m: 1.0}
    - {t_s: 9.0, z_m: 5.0}
    - {t_s: 14.0, z_m: 5.0}
    - {t_s: 18.0, z_m: 3.0}
    - {t_s: 22.0, z_m: 3.0}
    - {t_s: 27.0, z_m: 1.5}
interference:
  - {kind: rtk_fix_loss, target: rtk, start_s: 0.0, duration_s: 30.0, mode: none}
