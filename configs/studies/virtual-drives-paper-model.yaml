# Virtual KYCT drives with the strokes of the paper's planner model (section 2.3.2, the
# mechanism configs/mechanism-paper-model.yaml): J1/J5 +-100 mm, J2/J6 +-200 mm, J3/J7 +-100 mm,
# J4/J8 +-20 deg. The limit switches sit just beyond these ends, so the Table 5 docks of the
# paper-model mechanism (docs/kinematics.md) fit on the virtual axes; everything else is as in
# configs/virtual-drives.yaml (the same power-up positions, the lifts back-driven by the load).
# Used by configs/studies/table5.yaml (docs/study.md).
axes:
  J1: {initial_position_mm: 23.4, stroke_mm: [-100.0, 100.0]}
  J5: {initial_position_mm: 23.4, stroke_mm: [-100.0, 100.0]}
  J2: {initial_position_mm: -11.7, stroke_mm: [-200.0, 200.0]}
  J6: {initial_position_mm: -11.7, stroke_mm: [-200.0, 200.0]}
  J3: {initial_position_mm: 6.2, backdrive_speed_mm_s: 2.0, stroke_mm: [-100.0, 100.0]}
  J7: {initial_position_mm: 6.2, backdrive_speed_mm_s: 2.0, stroke_mm: [-100.0, 100.0]}
  J4: {initial_position_deg: 1.3, stroke_deg: [-20.0, 20.0]}
  J8: {initial_position_deg: 1.3, stroke_deg: [-20.0, 20.0]}
