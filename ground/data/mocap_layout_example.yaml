kind: mocap_layout
schema_version: 1
# Example marker layout for `mavquad mocap`: five markers as in the thesis set-up (§V), on a
# quad of about 0.7 m span. Replace the coordinates with your own (measure them on the vehicle,
# or average a few static mocap frames). An asymmetric set (different radii and heights)
# keeps every subset of three markers non-degenerate.
body_frame: flu        # marker coordinates below: x forward, y left, z up
unit: mm
markers:
  front: [350, 0, 20]
  left: [0, 350, 30]
  back: [-350, 0, 20]
  right: [0, -300, 40]
  mast: [100, -60, 150]
tracks:
  world: nwu           # Qualisys / Vicon lab frame, z up; x taken as north
  unit: mm
  time_column: Time    # or Frame with frame_rate_hz: 100
  time_unit: s
