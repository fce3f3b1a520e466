# dockctl machine configuration: how the host drives the eight KYCT axes.
# Lengths mm, angles deg, times s. Unknown keys are refused.
node_ids: [1, 2, 3, 4, 5, 6, 7, 8]        # J1..J8

stream:
  # Interpolation period 0x60C2 (0.002, 0.004 or 0.01). Docking moves are slow (<= 20 mm/s,
  # 11 mm/s^2): linear interpolation between 10 ms slots deviates a*T^2/8 = 0.14 um from the
  # curve, while 4 ms slots cost 2.5x the frames and, measured, saturate the embedded process.
  period_s: 0.01
  lookahead_s: 1.0         # setpoints sent this far ahead of the drives' clock (<= 0x60C4:02)

monitors:
  following_error:         # |setpoint - feedback| that trips E-STOP, per joint (mm / deg)
    J1: 1.0
    J2: 1.0
    J3: 1.0
    J4: 0.2
    J5: 1.0
    J6: 1.0
    J7: 1.0
    J8: 0.2
  rigid_tolerance_mm: 2.0  # support points must stay 2300 mm apart within this
  heartbeat_timeout_periods: 3   # a drive heartbeat older than 3 producer periods is a loss
  feedback_timeout_s: 0.25       # during a stream: no TPDO1 from a drive for this long is a loss
  receive_backlog_limit_s: 0.5   # the host handling frames this late has fallen behind: stop
  stream_margin_min_s: 0.05      # the drives holding less than this is the host falling behind

stop:
  # After an e-stop a joint either stays in QUICK STOP ACTIVE, holding its position, until
  # `dockctl reset` (true), or is disabled once it stands still (false). The lifts carry the
  # segment on ball screws, which its weight can back-drive: they must keep their torque.
  hold_after_stop: {J1: false, J2: false, J3: true, J4: false, J5: false, J6: false, J7: true, J8: false}
  # After every stop each joint's feedback (TPDO1) is watched this long: held by torque, held
  # by its brake, still (released), or NOT HELD when its positions spread more than still_mm /
  # still_deg (a 10 um grating line is 0.01 mm).
  hold_window_s: 0.5
  still_mm: 0.02
  still_deg: 0.005

timeouts:
  drive_heartbeat_period_s: 0.1  # written to 0x1017 of every drive
  host_heartbeat_period_s: 0.05  # the host's heartbeat (node 0x7F)
  host_heartbeat_timeout_s: 0.25 # 0x1016:01 on every drive: 5 host periods (Python hosts jitter)
  connect_s: 5.0
  state_s: 2.0
  estop_s: 1.0

segment_mounted: true      # paired joints (J1/J5, J2/J6, J3/J7, J4/J8) always move together

homing:
  sequence: [[J3, J7], [J2, J6], [J1, J5], [J4, J8]]   # lift first, feed last
  # park_pose: [478.0, 143.0, 1220.0, 0.0, 0.0, 0.0]   # optional: where homing leaves the
  #                                                     # segment (default: the zero pose)
  joints:
    J1: {method: 19, search_speed: 20.0, latch_speed: 2.0, acceleration: 10.0, offset: 0.0, timeout_s: 60.0}
    J2: {method: 19, search_speed: 20.0, latch_speed: 2.0, acceleration: 10.0, offset: 0.0, timeout_s: 60.0}
    J3: {method: 19, search_speed: 20.0, latch_speed: 2.0, acceleration: 10.0, offset: 0.0, timeout_s: 60.0}
    J4: {method: 19, search_speed: 10.0, latch_speed: 1.0, acceleration: 10.0, offset: 0.0, timeout_s: 60.0}
    J5: {method: 19, search_speed: 20.0, latch_speed: 2.0, acceleration: 10.0, offset: 0.0, timeout_s: 60.0}
    J6: {method: 19, search_speed: 20.0, latch_speed: 2.0, acceleration: 10.0, offset: 0.0, timeout_s: 60.0}
    J7: {method: 19, search_speed: 20.0, latch_speed: 2.0, acceleration: 10.0, offset: 0.0, timeout_s: 60.0}
    J8: {method: 19, search_speed: 10.0, latch_speed: 1.0, acceleration: 10.0, offset: 0.0, timeout_s: 60.0}

tolerances:
  final_pose_mm: 0.05      # dock verification: measured vs goal pose
  final_pose_deg: 0.01
  plan_start_mm: 0.5       # a given plan's start vs the measured pose
  plan_start_deg: 0.05
  jog_max_mm: 50.0         # largest single jog
  jog_max_deg: 5.0

planning:                  # how `dockctl dock` plans (LC-SSA from the measured pose)
  # The rule that picks the executed trajectory (docs/planner.md, Selection): `margins` takes
  # the fastest shape of the Pareto set timed so that every joint's peak |velocity|,
  # |acceleration| and |jerk| stay within these fractions of its limits (about 1.1 x the
  # time-optimal bound, the same for every seed); `average` is the paper's eq. 31 (its time
  # depends on t_max and the seed), `fastest` the fastest point at the limits themselves.
  # --select overrides.
  select: margins
  velocity_fraction: 1.0
  accel_fraction: 0.9
  jerk_fraction: 0.8
  # The upper time bound shapes the front, and so only the `average` rule (the paper's 450 s
  # puts that point at 70-170 s on these moves); `dockctl plan` keeps 450 s. --t-max-s.
  t_max_s: 100.0
  population: 100
  iterations: 150

fitting:                   # dock --goal-from FILE and align --measure CMD (docs/fitting.md)
  insertion_speed_mm_s: 1.0      # the final straight insertion along the segment axis
  residual_tolerance_mm: 0.2     # a target farther than this from its fit is refused
  encoder_tolerance_mm: 0.5      # fitted current pose vs the encoders' forward kinematics
  encoder_tolerance_deg: 0.05
  align_tolerance_mm: 0.02       # align: done within these
  align_tolerance_deg: 0.01
  align_max_iterations: 3        # measurements at most
  align_max_correction_mm: 2.0   # a larger correction is a fault (exit 3), never jogged
  align_max_correction_deg: 0.2
  measure_timeout_s: 120.0       # the measurement command is killed after this long
