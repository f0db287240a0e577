# The Fig. 8 pitch step under growing gyro noise (interference[0], the IMU noise burst) and a steady
# wind, PID vs ADRC: does ADRC keep its smaller overshoot as the interference grows?
# `cases` are crossed with the `grid`: 2 winds x 4 noise levels x 2 controllers x 3 seeds = 48 runs.
name: pitch_noise_wind
description: Fig. 8 pitch step, gyro noise factor 1-16x, calm and 4 m/s wind, PID vs ADRC.
scenarios: [../paper_fig8_pitch_step.yaml]
controllers: [pid, adrc]
seeds: 3
overrides:
  duration_s: 6.0
grid:
  interference[0].factor: [1.0, 4.0, 8.0, 16.0]
cases:
  - {disturbances.wind.mean_mps: [0.0, 0.0, 0.0]}
  - {disturbances.wind.mean_mps: [4.0, 0.0, 0.0]}
run_timeout_s: 120
