# Written by tools/tune.py (python -m tools.tune); read by uavctl.control.gains.load_tuned_gains.
# Each block: the objective it was tuned for, the simulator, the numbers achieved, the gains.
ladrc:
  date: '2026-12-13'
  objective: undisturbed 5 deg pitch step; 10-90% rise time 0.2 s (solved for, within 0.5 ms), minimum ITAE over
    2.0 s
  constraints: 'the same for all: the nominal response settles (within 1% over the last quarter of the run); with
    inertia +25%, motor lag 0.045 s and a 4 ms delay it settles over 4 s with <= 20% overshoot; the torque command''s
    std is <= 0.05 N m with angle noise 0.0005 rad and gyro noise 0.0054 rad/s'
  simulator: single rigid axis I*theta'' = tau, Iyy = 0.0175 kg m^2, motor lag 0.03 s, control 500 Hz (zero-order
    hold), physics 1 kHz, 2 ms measurement delay, no noise
  parametrization: 'speed: omega_c; omega_o/omega_c in [2, 10] set as high as the guards allow (the nominal ITAE
    does not depend on it)'
  tuned:
    omega_c: 15.6373
    omega_o/omega_c: 6.75335
  achieved:
    rise_time_s: 0.2
    overshoot_pct: 0.0
    itae_rad_s2: 0.00117076
    settling_2pct_s: 0.394
    final_error_pct: 0.0
  achieved_perturbed:
    rise_time_s: 0.1012
    overshoot_pct: 12.9614
    itae_rad_s2: 0.00640498
    settling_2pct_s: 1.887
    final_error_pct: 0.0092
  torque_jitter_nm: 0.04709
  evaluations: 11
  gains:
    torque_max_rp_nm: 1.5
    torque_max_yaw_nm: 0.2
    rate_limit_rp_rps: 3.5
    rate_limit_yaw_rps: 2.0
    actuator_tau_s: 0.03
    axis:
      omega_c: 15.6373
      omega_o: 105.604
      b0_scale: 1.0
pid:
  date: '2026-12-13'
  objective: undisturbed 5 deg pitch step; 10-90% rise time 0.2 s (solved for, within 0.5 ms), minimum ITAE over
    2.0 s
  constraints: 'the same for all: the nominal response settles (within 1% over the last quarter of the run); with
    inertia +25%, motor lag 0.045 s and a 4 ms delay it settles over 4 s with <= 20% overshoot; the torque command''s
    std is <= 0.05 N m with angle noise 0.0005 rad and gyro noise 0.0054 rad/s'
  simulator: single rigid axis I*theta'' = tau, Iyy = 0.0175 kg m^2, motor lag 0.03 s, control 500 Hz (zero-order
    hold), physics 1 kHz, 2 ms measurement delay, no noise
  parametrization: 'speed: angle_p_rp; shape: rate_rp.kp, rate_rp.kd; fixed: rate_rp.ki = 1.333*kp (PX4 default
    ratio), derivative low-pass 30 Hz (PX4 IMU_DGYRO_CUTOFF)'
  tuned:
    angle_p_rp: 9.32998
    rate_rp.kp: 104.056
    rate_rp.kd: 0.224049
  achieved:
    rise_time_s: 0.2
    overshoot_pct: 0.0
    itae_rad_s2: 0.000938203
    settling_2pct_s: 0.39
    final_error_pct: 0.02024
  achieved_perturbed:
    rise_time_s: 0.17299
    overshoot_pct: 5.0464
    itae_rad_s2: 0.00191738
    settling_2pct_s: 0.85
    final_error_pct: 8.0e-05
  torque_jitter_nm: 0.0166
  evaluations: 118
  gains:
    torque_max_rp_nm: 1.5
    torque_max_yaw_nm: 0.2
    rate_limit_rp_rps: 3.5
    rate_limit_yaw_rps: 2.0
    angle_p_rp: 9.32998
    angle_p_yaw: 3.0
    rate_rp:
      kp: 104.056
      ki: 138.741
      kd: 0.224049
      d_cutoff_hz: 30.0
      i_limit: 10.0
    rate_yaw:
      kp: 15.0
      ki: 5.0
      kd: 0.0
      i_limit: 5.0
adrc:
  date: '2026-12-13'
  objective: undisturbed 5 deg pitch step; 10-90% rise time 0.2 s (solved for, within 0.5 ms), minimum ITAE over
    2.0 s
  constraints: 'the same for all: the nominal response settles (within 1% over the last quarter of the run); with
    inertia +25%, motor lag 0.045 s and a 4 ms delay it settles over 4 s with <= 20% overshoot; the torque command''s
    std is <= 0.05 N m with angle noise 0.0005 rad and gyro noise 0.0054 rad/s'
  simulator: single rigid axis I*theta'' = tau, Iyy = 0.0175 kg m^2, motor lag 0.03 s, control 500 Hz (zero-order
    hold), physics 1 kHz, 2 ms measurement delay, no noise
  parametrization: 'speed: TD r0; shape: k1, k2, alpha1, alpha2 (three Nelder-Mead starts); fixed: ESO linear zone
    = linear ESO of the linear ADRC''s bandwidth 105.6 rad/s (both ADRCs get the same observer), ESO delta 0.01
    rad, NLSEF delta 0.01 rad, TD h0 = h'
  tuned:
    r0: 2.25174
    k1: 5.93932
    k2: 149.171
    alpha1: 0.490223
    alpha2: 1.5
  achieved:
    rise_time_s: 0.2
    overshoot_pct: 2.9993
    itae_rad_s2: 0.0024635
    settling_2pct_s: 0.471
    final_error_pct: 9.0e-05
  achieved_perturbed:
    rise_time_s: 0.18644
    overshoot_pct: 2.2282
    itae_rad_s2: 0.00260494
    settling_2pct_s: 0.646
    final_error_pct: 0.0
  torque_jitter_nm: 0.05
  evaluations: 559
  gains:
    torque_max_rp_nm: 1.5
    torque_max_yaw_nm: 0.2
    rate_limit_rp_rps: 3.5
    rate_limit_yaw_rps: 2.0
    actuator_tau_s: 0.03
    axis:
      r0: 2.25174
      k1: 5.93932
      k2: 149.171
      alpha1: 0.490223
      alpha2: 1.5
      delta: 0.01
      eso_delta: 0.01
      beta01: 316.812
      beta02: 3345.66
      beta03: 37242.8
      b0_scale: 1.0
height:
  date: '2026-12-13'
  objective: 1 m height step; minimum ITAE over 10 s summed over the nominal and a 10% heavier vehicle (the integrators
    must remove the hover-thrust error), each with <= 2% overshoot and <= 0.2% final error; in an 8 m climb the
    speed exceeds its limit by <= 5%
  simulator: point mass m*z'' = T - m*g, m = 1.5 kg (the controller assumes 1.5 kg), motor lag 0.03 s, control 100
    Hz, physics 1 kHz, exact z, vz, az
  parametrization: 'tuned: pos.kp in [0.2, 2], vel.kp in [0.5, 6], vel.ki, acc.ki; fixed: acc.kp 0.5 (ArduPilot),
    limits'
  achieved:
    nominal:
      rise_time_s: 0.78294
      overshoot_pct: 0.4487
      itae_m_s2: 0.221302
      settling_2pct_s: 1.337
      final_error_pct: 0.0016
    mass_plus_10pct:
      rise_time_s: 0.75899
      overshoot_pct: 0.5948
      itae_m_s2: 0.238975
      settling_2pct_s: 1.302
      final_error_pct: 0.00177
  climb_speed_overshoot_pct: 0.0
  evaluations: 174
  gains:
    pos:
      kp: 2.0
      ki: 0.0
      kd: 0.0
    vel:
      kp: 6.0
      ki: 0.001
      kd: 0.0
      i_limit: 3.0
    acc:
      kp: 0.5
      ki: 5.51305
      kd: 0.0
      i_limit: 3.0
    vz_max_up_mps: 2.5
    vz_max_down_mps: 1.5
    az_max_mps2: 5.0
    az_min_mps2: -5.0
    thrust_min_n: 0.0
    thrust_max_n: 32.0
    tilt_comp_max_rad: 0.7854
position:
  date: '2026-12-13'
  objective: 5 m waypoint step; minimum ITAE over 10 s summed over the nominal case, a steady 0.5 m/s^2 headwind
    and a twice slower attitude loop, each with <= 2% overshoot and <= 0.5% final error; tilt-setpoint noise <=
    1 deg with 0.02 m position and 0.05 m/s velocity noise
  simulator: point mass, thrust holding height, roll/pitch following setpoints with a 0.09 s first-order lag, control
    50 Hz, physics 1 kHz
  parametrization: 'tuned: pos_p, vel_p, vel_i/vel_p in [0.01, 1] 1/s, vel_i_zone_m; fixed: limits'
  achieved:
    nominal:
      rise_time_s: 1.94541
      overshoot_pct: 0.0
      itae_m_s2: 9.93933
      settling_2pct_s: 3.681
      final_error_pct: 0.0805
    headwind_0.5mps2:
      rise_time_s: 2.34038
      overshoot_pct: 0.0
      itae_m_s2: 15.1879
      settling_2pct_s: 6.112
      final_error_pct: 0.26036
    slow_attitude_0.18s:
      rise_time_s: 1.75593
      overshoot_pct: 1.9973
      itae_m_s2: 9.27278
      settling_2pct_s: 2.953
      final_error_pct: 0.02575
  tilt_jitter_deg: 0.9942
  evaluations: 250
  gains:
    pos_p: 0.940114
    vel_p: 3.15818
    vel_i: 1.95648
    vel_i_limit: 2.0
    vel_i_zone_m: 0.276802
    vel_max_mps: 3.0
    acc_max_mps2: 2.0
    tilt_max_rad: 0.5236
