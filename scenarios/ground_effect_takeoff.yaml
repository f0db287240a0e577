name: ground_effect_takeoff
description: |
  Take-off from the ground, climb through the ultrasonic's 4 m ceiling to 6 m, come back down and land:
  the height reference hands over ultrasonic -> RTK -> ultrasonic.
duration_s: 30.0
seed: 11
vehicle:
  start_on_ground: true
setpoints:
  altitude:
    - {t_s: 0.0, z_m: 0.11}
    - {t_s: 2.0, z_m: 1.5}
    - {t_s: 8.0, z_m: 6.0}
    - {t_s: 16.0, z_m: 1.5}
    - {t_s: 24.0, z_m: 0.05}
