# Paper Table 5, experiment 1: a random initial pose docked to the simulation's target
# (section 3.3: "the target attitude vector is consistent with the simulation experiment",
# P_fin of section 3.2). The paper's frame (docs/kinematics.md); the paper measured 32.14 s
# (mean of the five: 31.426 s). Whether each mechanism can make it: docs/planner.md, Table 5.
name: paper Table 5 experiment 1
frame: paper
start_pose: [521.4, 136.25, 1227.66, 0.25, 9.1, 6.2]
goal_pose: [455.40, 128.25, 1210.00, 0.31, 6.10, 7.9]
