# rotor twin parameters (preset off); SI units
/**:
  ros__parameters:
    rotor:
      mass_kg: 3.0
      damping_ns_per_m: 51.0
      stiffness_n_per_m: 350000.0
      cubic_stiffness_n_per_m3: 70000000000.0
      stiffness_asymmetry_n_per_m: 17500.0
      cubic_stiffness_asymmetry_n_per_m3: 14000000000.0
      eccentricity_m: 0.000125
      spin_speed_rad_s: 410.0
      gravity_m_s2: 9.81
    amb:
      turns: 200
      pole_area_m2: 0.0003
      pole_angle_rad: 0.39269908169872414
      bias_current_a: 1.25
      air_gap_m: 0.0005
      force_model: maclaurin3
      saturate: false
      max_current_a: 5.0
      min_gap_fraction: 0.05
    contact:
      stiffness_n_per_m: 8750000.0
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
      kind: none
      mass_kg: 0.15
      damping_ns_per_m: 8.8
      stiffness_n_per_m: 8000.0
      cubic_stiffness_n_per_m3: 0.0
