kind: csv_column_map
schema_version: 1
description: >-
  The CSV that `mavquad convert LOG --to csv` and `mavquad mocap --out` write: one column per
  canonical signal (SI, world NED, body FRD), empty where a signal has no sample, plus mode
  (name), armed and airborne (0/1). Columns a file lacks are reported as missing signals.
match_columns: [time_s, mode, armed, airborne]
time: {column: time_s, unit: s}
frame: {world: ned, body: frd}
columns:
  roll_ref_rad: {signal: roll_ref_rad, unit: rad}
  pitch_ref_rad: {signal: pitch_ref_rad, unit: rad}
  yaw_rate_ref_rad_s: {signal: yaw_rate_ref_rad_s, unit: rad/s}
  thrust_ref_norm: {signal: thrust_ref_norm, unit: "1"}
  roll_rad: {signal: roll_rad, unit: rad}
  pitch_rad: {signal: pitch_rad, unit: rad}
  yaw_rad: {signal: yaw_rad, unit: rad}
  p_rad_s: {signal: p_rad_s, unit: rad/s}
  q_rad_s: {signal: q_rad_s, unit: rad/s}
  r_rad_s: {signal: r_rad_s, unit: rad/s}
  yaw_rate_rad_s: {signal: yaw_rate_rad_s, unit: rad/s}
  x_ned_m: {signal: x_ned_m, unit: m}
  y_ned_m: {signal: y_ned_m, unit: m}
  z_ned_m: {signal: z_ned_m, unit: m}
  vx_ned_m_s: {signal: vx_ned_m_s, unit: m/s}
  vy_ned_m_s: {signal: vy_ned_m_s, unit: m/s}
  vz_ned_m_s: {signal: vz_ned_m_s, unit: m/s}
  ax_ned_m_s2: {signal: ax_ned_m_s2, unit: m/s2}
  ay_ned_m_s2: {signal: ay_ned_m_s2, unit: m/s2}
  az_ned_m_s2: {signal: az_ned_m_s2, unit: m/s2}
  fx_frd_m_s2: {signal: fx_frd_m_s2, unit: m/s2}
  fy_frd_m_s2: {signal: fy_frd_m_s2, unit: m/s2}
  fz_frd_m_s2: {signal: fz_frd_m_s2, unit: m/s2}
  thrust_n: {signal: thrust_n, unit: N}
modes: {column: mode, text: true}
armed: {column: armed, values: [1]}
airborne: {column: airborne, values: [1]}
