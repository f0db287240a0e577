# The paper's three scenarios (Figs. 5-8), each flown with cascade PID and Han's ADRC attitude control
# over five seeds: `uavctl batch scenarios/sweeps/paper_pid_vs_adrc.yaml --out runs/paper`, then
# `uavctl report runs/paper`.
name: paper_pid_vs_adrc
description: Figs. 5-8 of the paper, PID vs ADRC, 5 seeds each.
scenarios:
  - ../paper_fig5_jamming_hold.yaml
  - ../paper_fig7_ekf_vs_complementary.yaml
  - ../paper_fig8_pitch_step.yaml
controllers: [pid, adrc]
seeds: 5
