# rotor twin parameters (preset off_chaos_tmd); SI units
/**:
  ros__parameters:
    rotor:
      mass_kg: 3.0
      damping_ns_per_m: 132.85019914284607
      stiffness_n_per_m: 588305.8470764618
      cubic_stiffness_n_per_m3: 117661169415.29236
      stiffness_asymmetry_n_per_m: 88245.87706146926
      cubic_stiffness_asymmetry_n_per_m3: 23532233883.05847
      eccentricity_m: 8.0e-05
      spin_speed_rad_s: 420.24946328853633
      gravity_m_s2: 9.81
    amb:
      turns: 200
      pole_area_m2: 0.0003
      pole_angle_rad: 0.39269908169872414
      bias_current_a: 1.6206064879341326
      air_gap_m: 0.0005
      force_model: maclaurin3
      saturate: false
      max_current_a: 5.0
      min_gap_fraction: 0.05
    contact:
      stiffness_n_per_m: 14707646.176911544
      friction: 0.1
    controller:
      mode: 'off'
      kp_a_per_m: 0.0
      kd_as_per_m: 5.0
      rate_hz: 1000.0
      delay_periods: 1
    numerics:
      step_s: 5.0e-05
      poincare_phase_rad: 0.0
    motor:
      radius_m: 0.04
      length_m: 0.04
      air_gap_m: 0.001
      field_current_a: 0.0
      mmf_coefficient: 50.0
      variation_coefficient: 1.0
    stator:
      offset_x_m: 0.0
      offset_y_m: 0.0
    absorber:
      kind: tmd
      mass_kg: 0.15
      damping_ns_per_m: 16.1
      stiffness_n_per_m: 26700.0
      cubic_stiffness_n_per_m3: 0.0
