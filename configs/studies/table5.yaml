# The paper's Table 5 (section 3.3) on the virtual axes: each of its five experiments docked
# five times with each of two selection rules, embedded (virtual drives in the dock's own
# process), each dock recorded. The mechanism is the paper's planner model with its zero pose at
# the docking target P_fin, where an integrator mounts the segment: every initial pose of
# Table 5 is then within the strokes (docs/kinematics.md, Table 5; the midpoint zero pose of
# mechanism-paper-model.yaml refuses experiments 1 and 5 on J7). The rules: margins, dock's
# default (the fastest trajectory within 80 % of the jerk and 90 % of the acceleration limits),
# and the paper's average-optimal point (eq. 31), side by side in the report.
# The virtual drives get the paper model's strokes (virtual-drives-paper-model.yaml); the host
# runs with configs/machine.yaml, its monitors unchanged. A dock task takes ~1 min here
# (homing, approach, plan, the dock itself): 50 docks ~50 min, run one at a time per host
# (docs/study.md). --repeats 1 for a look (10 docks).
name: paper Table 5 on the virtual axes
docks:
  experiments:
    - ../scenarios/table5-1.yaml
    - ../scenarios/table5-2.yaml
    - ../scenarios/table5-3.yaml
    - ../scenarios/table5-4.yaml
    - ../scenarios/table5-5.yaml
  mechanisms: [mechanism-paper-model-at-target.yaml]
  drive_config: virtual-drives-paper-model.yaml
  repeats: 5
  algorithm: lcssa
  population: 30
  iterations: 20
  seed: 0
  t_max_s: 100
  select: [margins, average]
