# The fault campaign (issue 11): every interference kind x every sensor it applies to x flight phase,
# PID and ADRC, the EKF and the complementary filter closing the loop on the same seeds (the raw estimator
# flies alongside in every flight: its height error is in metrics.estimate.estimators.raw).
# Each flight: 1 s hold, the fault from 2 s to 6 s (0.3 s for an IMU dropout), 2 s after; 8 s in all.
# The phase sets what the vehicle does during the fault (scenarios/campaigns/phases/*.yaml): hover at 3 m,
# climb 2 -> 5.2 m, descent 6 -> 2.8 m, cruise toward a waypoint 40 m away at 3 m. The onset is the phase's
# start (2 s); one onset per phase keeps `make campaign` near 20 min on 2 workers (see README).
# none/randomized flies no fault on vehicles drawn per flight (mass, inertia, motor lag, thrust limits, biases, wind).
# spoof on baro, ultrasonic and accel is the same as a bias ramp there and is flown only on rtk, where it
# also walks the horizontal position. `case` labels each cell for the report (uavctl/report_campaign.py).
name: faults
description: Fault campaign - every interference kind x sensor x phase, PID/ADRC, EKF vs complementary.
scenarios: [phases/hover.yaml, phases/climb.yaml, phases/descent.yaml, phases/cruise.yaml]
controllers: [pid, adrc]
estimators: [ekf, complementary]
seeds: 10
recording: false
run_timeout_s: 300
cases:
  - {description: 'case none/none', interference: []}
  # no fault, on a vehicle drawn per flight (the spreads of scenarios/randomized_hover.yaml; the controllers and
  # the estimators are told the nominal vehicle): the EKF must not isolate a sensor for the model's error
  - description: 'case none/randomized'
    interference: []
    randomize:
      mass: {dist: normal, sd_frac: 0.10}
      inertia: {dist: uniform, low_frac: -0.2, high_frac: 0.2}
      motor_tau: {dist: uniform, low_s: 0.02, high_s: 0.06}
      thrust_max: {dist: normal, sd_frac: 0.05}
      sensor_bias: {accel_sd_mps2: 0.05, gyro_sd_rads: 0.002, baro_sd_m: 0.5}
      wind: {mean_sd_mps: 1.5}
  - {description: 'case dropout/imu', interference: [{kind: dropout, target: imu, start_s: 2.0, duration_s: 0.3}]}
  - {description: 'case delay/imu', interference: [{kind: delay, target: imu, start_s: 2.0, duration_s: 4.0, extra_s: 0.02}]}
  - {description: 'case noise/accel', interference: [{kind: noise, target: accel, start_s: 2.0, duration_s: 4.0, factor: 5.0}]}
  - {description: 'case bias_step/accel', interference: [{kind: bias, target: accel, start_s: 2.0, duration_s: 4.0, step: [0.0, 0.0, 0.5]}]}
  - {description: 'case bias_ramp/accel', interference: [{kind: bias, target: accel, start_s: 2.0, duration_s: 4.0, ramp: [0.0, 0.0, 0.15]}]}
  - {description: 'case stuck/accel', interference: [{kind: stuck, target: accel, start_s: 2.0, duration_s: 4.0}]}
  - {description: 'case outliers/accel', interference: [{kind: outliers, target: accel, start_s: 2.0, duration_s: 4.0, probability: 0.05, size: 5.0}]}
  - {description: 'case dropout/baro', interference: [{kind: dropout, target: baro, start_s: 2.0, duration_s: 4.0}]}
  - {description: 'case noise/baro', interference: [{kind: noise, target: baro, start_s: 2.0, duration_s: 4.0, factor: 5.0}]}
  - {description: 'case bias_step/baro', interference: [{kind: bias, target: baro, start_s: 2.0, duration_s: 4.0, step: 3.0}]}
  - {description: 'case bias_ramp/baro', interference: [{kind: bias, target: baro, start_s: 2.0, duration_s: 4.0, ramp: 0.5}]}
  - {description: 'case stuck/baro', interference: [{kind: stuck, target: baro, start_s: 2.0, duration_s: 4.0}]}
  - {description: 'case outliers/baro', interference: [{kind: outliers, target: baro, start_s: 2.0, duration_s: 4.0, probability: 0.1, size: 5.0}]}
  - {description: 'case delay/baro', interference: [{kind: delay, target: baro, start_s: 2.0, duration_s: 4.0, extra_s: 0.3}]}
  - {description: 'case dropout/rtk', interference: [{kind: dropout, target: rtk, start_s: 2.0, duration_s: 4.0}]}
  - {description: 'case noise/rtk', interference: [{kind: noise, target: rtk, start_s: 2.0, duration_s: 4.0, factor: 10.0}]}
  - {description: 'case bias_step/rtk', interference: [{kind: bias, target: rtk, start_s: 2.0, duration_s: 4.0, step: [0.0, 0.0, 2.0]}]}
  - {description: 'case bias_ramp/rtk', interference: [{kind: bias, target: rtk, start_s: 2.0, duration_s: 4.0, ramp: [0.0, 0.0, 0.5]}]}
  - {description: 'case stuck/rtk', interference: [{kind: stuck, target: rtk, start_s: 2.0, duration_s: 4.0}]}
  - {description: 'case outliers/rtk', interference: [{kind: outliers, target: rtk, start_s: 2.0, duration_s: 4.0, probability: 0.1, size: 3.0}]}
  - {description: 'case spoof/rtk', interference: [{kind: spoof, target: rtk, start_s: 2.0, duration_s: 4.0, rate: [0.2, 0.0, 0.5]}]}
  - {description: 'case delay/rtk', interference: [{kind: delay, target: rtk, start_s: 2.0, duration_s: 4.0, extra_s: 0.3}]}
  - {description: 'case rtk_fix_loss_gnss/rtk', interference: [{kind: rtk_fix_loss, target: rtk, start_s: 2.0, duration_s: 4.0, mode: gnss}]}
  - {description: 'case rtk_fix_loss_none/rtk', interference: [{kind: rtk_fix_loss, target: rtk, start_s: 2.0, duration_s: 4.0, mode: none}]}
  - {description: 'case dropout/ultrasonic', interference: [{kind: dropout, target: ultrasonic, start_s: 2.0, duration_s: 4.0}]}
  - {description: 'case noise/ultrasonic', interference: [{kind: noise, target: ultrasonic, start_s: 2.0, duration_s: 4.0, factor: 10.0}]}
  - {description: 'case bias_step/ultrasonic', interference: [{kind: bias, target: ultrasonic, start_s: 2.0, duration_s: 4.0, step: 1.0}]}
  - {description: 'case bias_ramp/ultrasonic', interference: [{kind: bias, target: ultrasonic, start_s: 2.0, duration_s: 4.0, ramp: 0.3}]}
  - {description: 'case stuck/ultrasonic', interference: [{kind: stuck, target: ultrasonic, start_s: 2.0, duration_s: 4.0}]}
  - {description: 'case outliers/ultrasonic', interference: [{kind: outliers, target: ultrasonic, start_s: 2.0, duration_s: 4.0, probability: 0.1, size: 1.0}]}
  - {description: 'case delay/ultrasonic', interference: [{kind: delay, target: ultrasonic, start_s: 2.0, duration_s: 4.0, extra_s: 0.3}]}
