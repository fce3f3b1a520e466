# The paper's Table 5 (section 3.3) on the virtual axes: each of its five experiments docked
# five times, embedded (virtual drives in the dock's own process), each dock recorded. Only
# experiments 2-4 fit the paper-model mechanism (docs/kinematics.md, Table 5); 1 and 5 need
# +121.8 / +111.9 mm of J7 against its +-100 mm and are recorded as refused, naming the joint.
# The virtual drives get the paper model's strokes (virtual-drives-paper-model.yaml); the host
# runs with configs/machine.yaml, its monitors unchanged. A dock
# task takes ~1.5 min here (homing, approach, plan, 31-40 s dock): 15 docks ~25 min, run one
# at a time per host (docs/study.md). --repeats 1 for a look.
name: paper Table 5 on the virtual axes
docks:
  experiments:
    - ../scenarios/table5-1.yaml
    - ../scenarios/table5-2.yaml
    - ../scenarios/table5-3.yaml
    - ../scenarios/table5-4.yaml
    - ../scenarios/table5-5.yaml
  mechanisms: [../mechanism-paper-model.yaml]
  drive_config: virtual-drives-paper-model.yaml
  repeats: 5
  algorithm: lcssa
  population: 30
  iterations: 20
  seed: 0
  t_max_s: 100
  select: average
