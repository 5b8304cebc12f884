kind: hybrid
schema_version: 1
name: px4_s250aq
notes: Identified from px4_s250aq_2016-12-13.csv.gz (kd0aij/impulse-response, GPL-3.0
  data, not shipped), MANUAL airborne 4.1-278.8 s, by tools/make_default_model.py
  = mavquad fit ... --mode MANUAL --airborne --window 0:278.8 --rate-hz 100 --roll
  pm --pitch pm --yaw-rate pm --thrust pm --mass-kg 0.5 --tilt-max-deg 35 --yaw-rate-max-deg-s
  120. Thrust is -m f_z with m = 0.5 kg chosen (the log has no thrust); no GPS/mocap,
  so translation is pure kinematics without drag.
mass_kg: 0.5
gravity_m_s2: 9.80665
tilt_max_rad: 0.6108652381980153
yaw_rate_max_rad_s: 2.0943951023931953
subsystems:
  roll:
    use: pm
    pm:
      type: fopdt
      k: 0.9878905047554282
      tp_s: 0.05029023253249396
      td_s: 0.05191572100838194
      bias: 0.00029505942698805393
    arx:
      a1: -1.760653351532185
      a2: 0.7913951174233931
      b: 0.030070791924923294
      c: -2.557533732069422e-05
      nk: 4
      dt_s: 0.01
  pitch:
    use: pm
    pm:
      type: fopdt
      k: 0.9461510324508839
      tp_s: 0.045743652982161744
      td_s: 0.05452117888088142
      bias: 0.0029529862659868557
    arx:
      a1: -1.8678648933781608
      a2: 0.88292371540168
      b: 0.013970831329064418
      c: 3.908883792449839e-05
      nk: 1
      dt_s: 0.01
  yaw_rate:
    use: pm
    pm:
      type: fopdt
      k: 1.0021941420517237
      tp_s: 0.1493163131215197
      td_s: 0.0027016866880459427
      bias: 0.0008995651757776145
    arx:
      a1: -1.878535058767239
      a2: 0.891636300054458
      b: 0.012859443921062145
      c: -0.00011807627352535739
      nk: 3
      dt_s: 0.01
  thrust:
    use: pm
    pm:
      type: static
      k: 9.131316090839768
      bias: 1.6631071493198049
    arx:
      a1: -1.7664367989087733
      a2: 0.7767822428519262
      b: 0.10662826083491662
      c: 0.012753677863865503
      nk: 1
      dt_s: 0.01
