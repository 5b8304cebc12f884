# Default emulator configuration (sitl/config.py documents every key; CLI flags override).
kind: sitl_config
schema_version: 1
model: default            # 'default' = models.loader.default_model_path(); else a model YAML path
rate_hz: 400.0            # physics/control rate; t = tick / rate_hz
speedup: 1.0              # real-time multiple (sleep-debt pacing)
lockstep: false           # step as fast as the CPU allows (ignores speedup)
duration_s: 0.0           # stop after this much simulated time; 0 = run until interrupted
seed: 0                   # numpy Generator seed: sensor noise
system_id: 1
personality: ardupilot    # ardupilot | px4
home: {lat_deg: 38.736946, lon_deg: -9.142685, alt_m: 100.0}   # WGS-84, alt above ellipsoid
link:
  bind: 127.0.0.1:14560   # the vehicle's UDP port; 0.0.0.0 only when asked
  targets: [127.0.0.1:14550, 127.0.0.1:14540]   # pushed telemetry (GCS, MAVSDK-style APIs)
  mavlink_version: 2      # 2, or 1 (reads both)
  max_peers: 32
  signing_key: ''         # MAVLink 2 signing secret file (64 hex digits or a passphrase); '' = off
  signing_strict: false   # with a key: also refuse unsigned RADIO_STATUS (HEARTBEAT always passes)
  gcs_sysids: []          # only these source system ids may command the vehicle; [] = any
noise:
  gyro_rad_s: 0.002       # 1-sigma white noise on HIGHRES_IMU
  accel_m_s2: 0.02
  gps_m: 0.0              # GPS_RAW_INT position noise (GLOBAL_POSITION_INT is the estimate)
log: ''                   # .tlog of everything sent and received ('' = none)
params_file: ''           # PREFLIGHT_STORAGE writes here; read at start when it exists
script: ''                # timed input messages (kind sitl_script) injected as if received
params: {}                # NAME: value overrides of the parameter defaults (sitl/params.py)
