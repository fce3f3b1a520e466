# Paper Table 5, experiment 4: a random initial pose docked to the simulation's target
# (section 3.3: "the target attitude vector is consistent with the simulation experiment",
# P_fin of section 3.2). The paper's frame (docs/kinematics.md); the paper measured 32.42 s
# (mean of the five: 31.426 s). Whether each mechanism can make it: docs/planner.md, Table 5.
name: paper Table 5 experiment 4
frame: paper
start_pose: [497.76, 102.45, 1235.41, 1.21, 5.76, 4.82]
goal_pose: [455.40, 128.25, 1210.00, 0.31, 6.10, 7.9]
