# The limits the paper's planner used (section 2.3.2), to compare with its Tables 2-3.
# Units: mm and degrees (joint limits per second, s^2, s^3 in the joint's own unit).
# Joint table is fixed by the kinematics (docs/kinematics.md): J1 feed x, J2 lateral y,
# J3 lift z, J4 roll for stage 1; J5-J8 the same for stage 2. Every joint reads zero at zero_pose.
name: paper planner model (section 2.3.2 half-strokes)
support_points:            # on the segment axis, segment frame; 2300 mm apart
  stage1_x_mm: -1150.0
  stage2_x_mm: 1150.0
zero_pose:                 # midpoint of the paper's P_ini and P_fin (section 3.2), tilted:
  frame: paper             # the paper's axes and signs (docs/kinematics.md), like scenarios/paper.yaml
  x_mm: 477.795
  y_mm: 143.29
  z_mm: 1215.0
  yaw_deg: 1.11
  pitch_deg: 3.625      # frame: paper, so the paper's P1 P2 P3 α β γ in key order (ours: pitch = -β)
  roll_deg: 5.1
joints:                    # section 2.3.2: |q1|<=100, |q2|<=200, |q3|<=100 mm, |q4|<=20°; |v|<=20, |a|<=11, |jerk|<=9
  - {name: J1, axis: x, half_stroke_mm: 100.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J2, axis: y, half_stroke_mm: 200.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J3, axis: z, half_stroke_mm: 100.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J4, axis: roll, half_stroke_deg: 20.0, max_velocity_deg_s: 20.0, max_accel_deg_s2: 11.0, max_jerk_deg_s3: 9.0}
  - {name: J5, axis: x, half_stroke_mm: 100.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J6, axis: y, half_stroke_mm: 200.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J7, axis: z, half_stroke_mm: 100.0, max_velocity_mm_s: 20.0, max_accel_mm_s2: 11.0, max_jerk_mm_s3: 9.0}
  - {name: J8, axis: roll, half_stroke_deg: 20.0, max_velocity_deg_s: 20.0, max_accel_deg_s2: 11.0, max_jerk_deg_s3: 9.0}
