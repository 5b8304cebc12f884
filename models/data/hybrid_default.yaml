kind: hybrid
schema_version: 1
name: px4_s250aq
notes: 'Identified from px4_s250aq_2016-12-13.csv.gz (kd0aij/impulse-response, GPL-3.0
  data, not shipped), its airborne MANUAL time to 278.8 s (airborne found from the
  data), by tools/make_default_model.py = mavquad fit ... --mode MANUAL --airborne
  --window 0:278.8 --rate-hz 100 --roll pm --pitch pm --yaw-rate pm --thrust pm --mass-kg
  0.5 --tilt-max-deg 35 --yaw-rate-max-deg-s 120. Thrust is -m f_z with m = 0.5 kg
  chosen (the log has no thrust); no GPS/mocap, so translation is pure kinematics
  without drag. flagged: thrust: the free fit gives 1.36 ± 0.021 N at zero command
  (28 % of the weight; K 9.85 N/unit): flatter than rotor thrust, which is ~0 at zero
  command (closed-loop data: the command follows the disturbance it corrects); flying
  the map through zero, K 13.5 N/unit.'
mass_kg: 0.5
gravity_m_s2: 9.80665
tilt_max_rad: 0.6108652381980153
yaw_rate_max_rad_s: 2.0943951023931953
subsystems:
  roll:
    use: pm
    pm:
      type: fopdt
      k: 0.9871147228901737
      tp_s: 0.04970486513060792
      td_s: 0.052626908318390966
      bias: 0.00015149756504102696
    arx:
      a1: -1.7593112290254969
      a2: 0.7902492598070168
      b: 0.030246539229872145
      c: -3.172011650466944e-05
      nk: 4
      dt_s: 0.01
  pitch:
    use: pm
    pm:
      type: fopdt
      k: 0.9498424158823273
      tp_s: 0.03814320595615933
      td_s: 0.06315434595908169
      bias: 0.0024912608018983822
    arx:
      a1: -1.8676204804042682
      a2: 0.8827077146234918
      b: 0.014000106343092454
      c: 4.093739752699721e-05
      nk: 1
      dt_s: 0.01
  yaw_rate:
    use: pm
    pm:
      type: fopdt
      k: 1.0035846452126977
      tp_s: 0.14194528543054832
      td_s: 0.007450300439662749
      bias: 0.00104777155505982
    arx:
      a1: -1.8793658292927045
      a2: 0.8924168306518143
      b: 0.012806459940245384
      c: -0.0001217710069132303
      nk: 3
      dt_s: 0.01
  thrust:
    use: pm
    pm:
      type: static
      k: 13.498009088955257
      bias: 0.0
    arx:
      a1: -1.7628791558741013
      a2: 0.7743382176894266
      b: 0.12549180379479793
      c: 0.010858285486039985
      nk: 1
      dt_s: 0.01
training_range:
  roll_ref_rad:
  - -0.611239
  - 0.6110169999999999
  pitch_ref_rad:
  - -0.612007
  - 0.614105
  yaw_rate_ref_rad_s:
  - -2.0944
  - 2.0944
  thrust_ref_norm:
  - 0.175349
  - 0.874152
