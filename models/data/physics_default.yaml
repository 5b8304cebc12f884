# Default truth vehicle: a ~1 kg F450-class quad in plus layout. Values and their sources:
# models/quad_params.py (QuadParams defaults) and models/stability.py (StabilityGains defaults).
kind: physics
schema_version: 1
name: physics
params:
  mass_kg: 1.0
  ixx_kg_m2: 0.0095
  iyy_kg_m2: 0.0095
  izz_kg_m2: 0.0186
  arm_length_m: 0.225
  thrust_coeff_n_s2: 5.5e-06
  drag_coeff_n_m_s2: 1.1e-07
  rotor_speed_min_rad_s: 0.0
  rotor_speed_max_rad_s: 1000.0
  motor_time_constant_s: 0.02
  gravity_m_s2: 9.80665
stability:
  roll:
    kp: 120.0
    ki: 40.0
    kd: 18.0
    i_limit: 20.0
    out_limit: 400.0
  pitch:
    kp: 120.0
    ki: 40.0
    kd: 18.0
    i_limit: 20.0
    out_limit: 400.0
  yaw_rate:
    kp: 10.0
    ki: 5.0
    kd: 0.0
    i_limit: 5.0
    out_limit: 30.0
  tilt_max_rad: 0.7853981633974483
  yaw_rate_max_rad_s: 3.490658503988659
