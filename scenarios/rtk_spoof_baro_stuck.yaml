name: rtk_spoof_baro_stuck
description: |
  Harder: hold 8 m while the RTK is spoofed (its height walks away at 0.3 m/s) and the barometer
  freezes; the gate must reject the spoofed RTK and the estimate must not follow it down.
duration_s: 40.0
seed: 31
vehicle:
  start_pos_m: [0.0, 0.0, 8.0]
setpoints:
  altitude:
    - {t_s: 0.0, z_m: 8.0}
interference:
  - {kind: spoof, target: rtk, start_s: 10.0, duration_s: 20.0, rate: [0.0, 0.0, -0.3]}
  - {kind: stuck, target: baro, start_s: 25.0, duration_s: 5.0}
