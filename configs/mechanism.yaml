# KYCT test platform: strokes of the paper's Table 4, limits of its section 2.3.2.
# Units: mm and degrees (joint limits per second, s^2, s^3 in the joint's own unit).
# Joint table is fixed by the kinematics (docs/kinematics.md): J1 feed x, J2 lateral y,
# J3 lift z, J4 roll for stage 1; J5-J8 the same for stage 2. Every joint reads zero at zero_pose.
name: KYCT platform (paper Table 4 strokes)
support_points:            # on the segment axis, segment frame; 2300 mm apart
  stage1_x_mm: -1150.0
  stage2_x_mm: 1150.0
zero_pose:                 # segment centre, level
  x_mm: 478.0
  y_mm: 143.0
  z_mm: 1215.0
  yaw_deg: 0.0
  pitch_deg: 0.0
  roll_deg: 0.0
joints:                    # Table 4: ±100 mm, ±50 mm, ±50 mm, ±10°; |v|<=20, |a|<=11, |jerk|<=9
  - {name: J1, axis: x, half_stroke_mm: 100.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J2, axis: y, half_stroke_mm: 50.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J3, axis: z, half_stroke_mm: 50.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J4, axis: roll, half_stroke_deg: 10.0, max_velocity_deg_s: 20.0, max_accel_deg_s2: 11.0, max_jerk_deg_s3: 9.0}
  - {name: J5, axis: x, half_stroke_mm: 100.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J6, axis: y, half_stroke_mm: 50.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J7, axis: z, half_stroke_mm: 50.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J8, axis: roll, half_stroke_deg: 10.0, max_velocity_deg_s: 20.0, max_accel_deg_s2: 11.0, max_jerk_deg_s3: 9.0}
