# Paper Table 5, experiment 5: a random initial pose docked to the simulation's target
# (section 3.3: "the target attitude vector is consistent with the simulation experiment",
# P_fin of section 3.2). The paper's frame (docs/kinematics.md); the paper measured 30.25 s
# (mean of the five: 31.426 s). Whether each mechanism can make it: docs/planner.md, Table 5.
name: paper Table 5 experiment 5
frame: paper
start_pose: [497.41, 126.46, 1217.73, 0.25, 9.1, 16.21]
goal_pose: [455.40, 128.25, 1210.00, 0.31, 6.10, 7.9]
