# A randomized fleet: scenarios/randomized_hover.yaml flown over 20 seeds, each seed a different vehicle
# (mass, inertia, motor lag, thrust limits, sensor biases, mean wind drawn from it: docs/randomization.md),
# by PID and ADRC on the same seeds (so on the same vehicles), at the scenario's spread and at twice its
# mass and motor-lag spread. result.json's `physical` section (summary columns physical.*) says what
# each flight's vehicle really was:
#   uavctl batch scenarios/sweeps/randomized_fleet.yaml --out runs/fleet && uavctl report runs/fleet
name: randomized_fleet
description: Randomized hover-and-climb fleet, 20 seeds, PID vs ADRC, two spreads of mass and motor lag.
scenarios: [../randomized_hover.yaml]
controllers: [pid, adrc]
seeds: 20
recording: false
cases:
  - {description: 'spread nominal'}
  - {description: 'spread wide', randomize.mass.sd_frac: 0.2, randomize.motor_tau.high_s: 0.1}
