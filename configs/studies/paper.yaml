# The paper's simulation study (section 3.2, Tables 2-3, Figs. 4 and 6): LC-SSA against SSA on
# the paper scenario (its frame) with the paper's planner model, at the paper's budget, the
# archive bounded at 500, far above the paper's Pareto counts of 79 and 52 (unbounded, 0, is
# impractical at this budget: docs/study.md), with our
# ruckig-fitted seeding on and off, over 20 seeds. 2 x 2 x 20 = 80 plans: about 10 CPU minutes,
# 5.3 min of wall on this 2-core machine with 2 workers (docs/study.md); --seeds 0-1
# --population 30 --iterations 20 for a look in seconds.
name: paper replication (Tables 2-3, Figs. 4 and 6)
scenarios: [../scenarios/paper.yaml]
mechanisms: [../mechanism-paper-model.yaml]
algorithms: [lcssa, ssa]
seeds: 0-19
budgets:
  - {population: 300, iterations: 500}
seeding: [ruckig, none]
archive_size: [500]
t_max_s: [450]
select: average
weights: [1, 1, 1]
