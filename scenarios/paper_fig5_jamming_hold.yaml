name: paper_fig5_jamming_hold
description: |
  The paper's Figs. 5 and 6: altitude hold at 6 m; a passband jammer switched on at 12.5 s takes out
  the RTK fix and floods the barometer's readings with noise, spikes and dropouts for 10 s.
  EKF vs complementary vs flying on the raw height data.
duration_s: 30.0
seed: 5
vehicle:
  start_pos_m: [0.0, 0.0, 6.0]
setpoints:
  altitude:
    - {t_s: 0.0, z_m: 6.0}
interference:
  - {kind: rtk_fix_loss, target: rtk, start_s: 12.5, duration_s: 10.0, mode: none}
  - {kind: noise, target: baro, start_s: 12.5, duration_s: 10.0, factor: 4.0}
  - {kind: outliers, target: baro, start_s: 12.5, duration_s: 10.0, probability: 0.05, size: 6.0}
  - {kind: dropout, target: baro, start_s: 14.0, duration_s: 1.5}
  - {kind: dropout, target: baro, start_s: 18.0, duration_s: 2.0}
