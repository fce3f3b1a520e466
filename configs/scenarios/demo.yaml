# A reachable move on the default platform (configs/mechanism.yaml) that keeps the paper's
# translations (section 3.2) and changes as few angles as needed (docs/planner.md):
#   start yaw   1.91 -> 1.50 deg (J6 would need +53.7 mm at 1.91; now +45.4 mm of ±50)
#   goal  pitch 6.10 -> 2.00 deg (J7 would need -127.2 mm at 6.10; now -45.1 mm of ±50)
name: demo (paper translations, reachable on Table 4 strokes)
mechanism: ../mechanism.yaml
start_pose: [500.19, 158.33, 1220.00, 1.50, 1.15, 2.3]
goal_pose: [455.40, 128.25, 1210.00, 0.31, 2.00, 7.9]
