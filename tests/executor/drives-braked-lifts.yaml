# Test drives near their home switches with the lifts loaded and braked, as the shipped
# configs/virtual-drives.yaml builds them: back-driven at 2 mm/s when de-energised, a holding
# brake engaging in 30 ms.
axes:
  J1: {initial_position_mm: 1.5}
  J5: {initial_position_mm: 1.5}
  J2: {initial_position_mm: -1.0}
  J6: {initial_position_mm: -1.0}
  J3: {initial_position_mm: 0.8, backdrive_speed_mm_s: 2.0, brake: true, brake_engage_time_s: 0.03}
  J7: {initial_position_mm: 0.8, backdrive_speed_mm_s: 2.0, brake: true, brake_engage_time_s: 0.03}
  J4: {initial_position_deg: 0.2}
  J8: {initial_position_deg: 0.2}
