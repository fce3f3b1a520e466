# Virtual KYCT drives for the embedded no-hardware default (virtual_axes, docs/virtual_axes.md).
# The segment is mounted, so the power-up positions of paired joints are equal: the segment
# starts rigid (a pure translation and roll away from the zero pose), un-homed.
# The lifts J3/J7 carry the segment on ball screws: with the motor de-energised (FAULT, SWITCH ON
# DISABLED, READY TO SWITCH ON, SWITCHED ON) the load back-drives them downward at
# backdrive_speed_mm_s until the end stop; energised (OPERATION ENABLED, QUICK STOP ACTIVE) the
# motor holds them exactly. This is why the host keeps them in QUICK STOP ACTIVE after a stop.
# Each lift has a spring-applied holding brake (brake: true): it engages within
# brake_engage_time_s whenever the power stage turns off (a fault, SWITCH ON DISABLED, a node
# reset, a power loss), so a lift that loses torque sinks only during that time.
axes:
  J1: {initial_position_mm: 23.4}
  J5: {initial_position_mm: 23.4}
  J2: {initial_position_mm: -11.7}
  J6: {initial_position_mm: -11.7}
  J3: {initial_position_mm: 6.2, backdrive_speed_mm_s: 2.0, brake: true, brake_engage_time_s: 0.03}
  J7: {initial_position_mm: 6.2, backdrive_speed_mm_s: 2.0, brake: true, brake_engage_time_s: 0.03}
  J4: {initial_position_deg: 1.3}
  J8: {initial_position_deg: 1.3}
