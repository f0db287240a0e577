name: cruise_rtk_loss
description: |
  Autonomous cruise: a 20 m square at 5 m in gusty wind; the RTK loses its fix for 15 s mid-route and
  the vehicle falls back to meter-level GNSS.
duration_s: 60.0
seed: 21
vehicle:
  start_pos_m: [0.0, 0.0, 5.0]
setpoints:
  waypoints:
    - {x_m: 20.0, y_m: 0.0, z_m: 5.0}
    - {x_m: 20.0, y_m: 20.0, z_m: 5.0}
    - {x_m: 0.0, y_m: 20.0, z_m: 5.0}
    - {x_m: 0.0, y_m: 0.0, z_m: 5.0}
  acceptance_radius_m: 1.0
  hold_s: 1.0
  yaw: hold
interference:
  - {kind: rtk_fix_loss, target: rtk, start_s: 15.0, duration_s: 15.0, mode: gnss}
