# The paper's scenario (section 3.2, P_ini -> P_fin), in the paper's own frame (eq. 3: first
# coordinate lateral, second along the segment, pitch positive up; signs as printed, see
# docs/planner.md). dockctl converts it to its frame (x along the segment, docs/kinematics.md):
#   start [158.33, 500.19, 1220.00, 1.91, -1.15, 2.3], goal [128.25, 455.40, 1210.00, 0.31, -6.10, 7.9].
# Not reachable on the default platform (configs/mechanism.yaml, Table 4 strokes): the pitch
# change alone needs 109.1 mm of lift travel (J3), more than a +-50 mm stroke allows from any
# zero pose. Plan it with --mechanism configs/mechanism-paper-model.yaml to compare with Tables 2-3.
name: paper section 3.2
frame: paper
start_pose: [500.19, 158.33, 1220.00, 1.91, 1.15, 2.3]
goal_pose: [455.40, 128.25, 1210.00, 0.31, 6.10, 7.9]
