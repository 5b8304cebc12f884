kind: stick_map
schema_version: 1
# RC / MANUAL_CONTROL -> pilot commands (the defaults): ArduCopter STABILIZE with ANGLE_MAX
# 30° and about 200°/s of yaw rate at full stick, channels AETR. Pass with --stick-map.
roll_channel: 1
pitch_channel: 2
throttle_channel: 3
yaw_channel: 4
pwm_min_us: 1000
pwm_trim_us: 1500
pwm_max_us: 2000
max_tilt_deg: 30
max_yaw_rate_deg_s: 200
reversed: []
