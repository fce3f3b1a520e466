"""Planner benchmark: speed, quality and hypervolume of LC-SSA, SSA and NSGA-II, side by side.

Run (full, about 15 min on 2 cores): ``.venv/bin/python benchmarks/bench_planner.py``
Quick check (about 1 min): ``.venv/bin/python benchmarks/bench_planner.py --quick``
Options: ``--seeds 0,1,2,3,4``, ``--algorithms lcssa,ssa,nsga2``, ``--population 300``,
``--iterations 500``, ``--no-unseeded`` (skip the runs without population seeding),
``--json-out FILE`` (all numbers as JSON), ``--tmax-sweep`` (only: where the average-optimal
point lands for t_max = 450, 100, 40 s), ``--overhead`` (only: each optimiser's own cost per
iteration on a nearly free problem).

Per scenario (paper scenario on the paper-model mechanism; demo scenario on the default
mechanism), per algorithm and seed, one ``plan()`` at the same budget, reporting:

- wall time of the optimiser (``optimise_wall_s``) and of the whole ``plan()`` call,
- the minimum-time point of the front after 1 ms verification, as T / T_bound (target <= 1.05),
- the average-optimal point (weights 1, 1, 1) and the front's extent in T and jerk,
- the hypervolume of the front in normalised objectives with a fixed reference point:
  T in [T_bound, t_max] s, jerk_max in [0, 9] mm/s³, n_act in [0, 1] each mapped to [0, 1],
  reference point (1.1, 1.1, 1.1) (pymoo.indicators.hv.HV).

The machine load (``os.getloadavg``) is printed before and after: numbers from a loaded machine
are not comparable.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from pymoo.indicators.hv import HV  # noqa: E402

from dockctl.host.planning import PlannerOptions, load_mechanism, load_scenario  # noqa: E402
from dockctl.host.planning.plan import plan  # noqa: E402

SCENARIOS = (
    ("paper", "configs/scenarios/paper.yaml", "configs/mechanism-paper-model.yaml"),
    ("demo", "configs/scenarios/demo.yaml", "configs/mechanism.yaml"),
)
HV_REFERENCE = np.array([1.1, 1.1, 1.1])
PAPER = {"table2_min_T_s": 27.126, "table2_min_T_jerk": 86.6, "table3_lcssa_T_s": 30.479,
         "table3_lcssa_jerk": 8.574, "table3_ssa_T_s": 47.231, "table3_ssa_jerk": 5.276}


def normalised_hv(F: np.ndarray, T_bound_s: float, t_max_s: float, jerk_ref: float) -> float:
    """Hypervolume of a front in the fixed normalisation described in the module docstring."""
    lo = np.array([T_bound_s, 0.0, 0.0])
    hi = np.array([t_max_s, jerk_ref, 1.0])
    return float(HV(ref_point=HV_REFERENCE).do((F - lo) / (hi - lo)))


def one_run(name: str, scenario: str, mechanism: str, algorithm: str, population: int,
            iterations: int, seed: int, seeding: bool) -> dict:
    sc = load_scenario(ROOT / scenario)
    mech = load_mechanism(ROOT / mechanism)
    options = PlannerOptions()
    start = time.perf_counter()
    r = plan(sc.start_pose, sc.goal_pose, mech, algorithm, population, iterations, seed,
             options=options, seeding=seeding)
    wall = time.perf_counter() - start
    F = r.pareto_F
    return {
        "scenario": name, "algorithm": algorithm, "seed": seed, "seeding": seeding,
        "population": population, "iterations": iterations, "n_eval": r.n_eval,
        "optimise_wall_s": r.optimise_wall_s, "plan_wall_s": wall,
        "T_bound_s": r.bound.T_bound_s,
        "min_T_s": r.min_time.T_total_s, "min_T_ratio": r.min_time.T_total_s / r.bound.T_bound_s,
        "min_T_jerk": r.min_time.jerk_max, "min_T_time_scale": r.min_time.time_scale,
        "avg_T_s": r.selected.T_total_s, "avg_jerk": r.selected.jerk_max,
        "avg_n_act": r.selected.n_act, "avg_ratio": r.ratio,
        "front_size": int(len(F)), "front_T_s": [float(F[:, 0].min()), float(F[:, 0].max())],
        "front_jerk": [float(F[:, 1].min()), float(F[:, 1].max())],
        "front_n_act": [float(F[:, 2].min()), float(F[:, 2].max())],
        "hv": normalised_hv(F, r.bound.T_bound_s, options.t_max_s,
                            float(mech.limits_array()[3, 0])),
        "t_max_s": options.t_max_s,
    }


def seeds_only(scenario: str, mechanism: str, population: int, seed: int) -> dict:
    """The initial seeds alone (no optimiser): their fastest point after 1 ms verification."""
    from dockctl.host.planning import Evaluator
    from dockctl.host.planning.bound import time_optimal_bound
    from dockctl.host.planning.plan import SEED_FRACTION, seed_population, verify_point

    sc = load_scenario(ROOT / scenario)
    ev = Evaluator(load_mechanism(ROOT / mechanism), sc.start_pose, sc.goal_pose)
    bound = time_optimal_bound(ev.start_joints, ev.goal_joints, ev.limits)
    X, _ = seed_population(ev, int(population * SEED_FRACTION),
                           np.random.default_rng([seed, 1]), bound)
    F, G = ev.evaluate(X)
    ok = np.all(G <= 0, axis=1)
    best = verify_point(ev, X[ok][np.argmin(F[ok, 0])])
    return {"seed": seed, "min_T_s": best.T_total_s,
            "min_T_ratio": best.T_total_s / bound.T_bound_s}


def tmax_sweep(seed: int, population: int, iterations: int,
               t_max_values: tuple[float, ...] = (450.0, 100.0, 40.0)) -> None:
    """Where the average-optimal point lands as t_max changes (LC-SSA, paper scenario)."""
    name, scenario, mechanism = SCENARIOS[0]
    sc = load_scenario(ROOT / scenario)
    mech = load_mechanism(ROOT / mechanism)
    print(f"\nt_max sweep (lcssa, {name} scenario, seed {seed}, {population} x {iterations}):")
    for t_max in t_max_values:
        r = plan(sc.start_pose, sc.goal_pose, mech, "lcssa", population, iterations, seed,
                 options=PlannerOptions(t_max_s=t_max))
        F = r.pareto_F
        print(f"  t_max {t_max:g} s: average optimal T {r.selected.T_total_s:.3f} s, jerk "
              f"{r.selected.jerk_max:.3f} mm/s³, n_act {r.selected.n_act:.3f} (T/T_bound "
              f"{r.ratio:.3f}); front T {F[:, 0].min():.2f}–{F[:, 0].max():.1f} s, jerk "
              f"{F[:, 1].min():.4f}–{F[:, 1].max():.2f}; min T {r.min_time.T_total_s:.3f} s")


def overhead(population: int, iterations: int = 100) -> None:
    """Per-iteration cost of each optimiser itself, on a nearly free 3-objective problem."""
    from pymoo.core.problem import Problem

    from dockctl.host.optimise import make_algorithm, run

    class Trivial(Problem):
        def __init__(self) -> None:
            super().__init__(n_var=42, n_obj=3, n_ieq_constr=5, xl=0.0, xu=1.0)

        def _evaluate(self, X, out, *args, **kwargs):
            out["F"] = np.stack([X[:, 0], 1 - np.sqrt(X[:, 0]) + X[:, 1:].mean(1), X[:, 2]],
                                axis=1)
            out["G"] = np.full((len(X), 5), -1.0)

    problem = Trivial()
    print(f"\noptimiser overhead (trivial evaluator, population {population}, 42 variables):")
    for name in ("ssa", "lcssa", "nsga2"):
        start = time.perf_counter()
        run(problem, make_algorithm(name, population), iterations, seed=0)
        ms = (time.perf_counter() - start) / iterations * 1e3
        print(f"  {name}: {ms:.2f} ms per iteration")


def _fmt_stats(values: list[float], fmt: str = "{:.3f}") -> str:
    if len(values) == 1:
        return fmt.format(values[0])
    return (fmt.format(statistics.mean(values)) + " ± " + fmt.format(statistics.stdev(values))
            + " [" + fmt.format(min(values)) + ", " + fmt.format(max(values)) + "]")


def report(runs: list[dict]) -> None:
    keys = sorted({(r["scenario"], r["seeding"], r["algorithm"]) for r in runs},
                  key=lambda k: (k[0], not k[1], k[2]))
    print("\n| scenario | seeding | algorithm | opt wall s | min T / T_bound | min T s "
          "| avg-opt T s | avg-opt jerk | front T s | front jerk | HV |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for scen, seeding, algo in keys:
        rs = [r for r in runs if (r["scenario"], r["seeding"], r["algorithm"]) == (scen, seeding,
                                                                                   algo)]
        front_T = (f"{min(r['front_T_s'][0] for r in rs):.2f}–"
                   f"{max(r['front_T_s'][1] for r in rs):.1f}")
        front_j = (f"{min(r['front_jerk'][0] for r in rs):.3g}–"
                   f"{max(r['front_jerk'][1] for r in rs):.2f}")
        print(f"| {scen} | {'yes' if seeding else 'no'} | {algo} "
              f"| {_fmt_stats([r['optimise_wall_s'] for r in rs], '{:.1f}')} "
              f"| {_fmt_stats([r['min_T_ratio'] for r in rs], '{:.4f}')} "
              f"| {_fmt_stats([r['min_T_s'] for r in rs], '{:.3f}')} "
              f"| {_fmt_stats([r['avg_T_s'] for r in rs], '{:.1f}')} "
              f"| {_fmt_stats([r['avg_jerk'] for r in rs], '{:.3f}')} "
              f"| {front_T} | {front_j} "
              f"| {_fmt_stats([r['hv'] for r in rs], '{:.4f}')} |")
    print("\nper run: scenario algorithm seed seeding: min T (ratio, jerk, stretch k) | "
          "average optimal T, jerk, n_act")
    for r in runs:
        print(f"  {r['scenario']:5s} {r['algorithm']:5s} seed {r['seed']} "
              f"{'seeded  ' if r['seeding'] else 'unseeded'}: min T {r['min_T_s']:.3f} s "
              f"({r['min_T_ratio']:.4f}, jerk {r['min_T_jerk']:.3f}, k {r['min_T_time_scale']:.6f})"
              f" | avg {r['avg_T_s']:.2f} s, {r['avg_jerk']:.3f} mm/s³, {r['avg_n_act']:.3f}"
              f" | front {r['front_size']} | opt {r['optimise_wall_s']:.1f} s"
              f" plan {r['plan_wall_s']:.1f} s")
    print(f"\npaper (Tables 2-3, its own 9 mm/s³ limit broken at the minimum-time point): {PAPER}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small budget, two seeds")
    parser.add_argument("--seeds", default=None)
    parser.add_argument("--algorithms", default="lcssa,ssa,nsga2")
    parser.add_argument("--scenarios", default="paper,demo")
    parser.add_argument("--population", type=int, default=None)
    parser.add_argument("--iterations", type=int, default=None)
    parser.add_argument("--no-unseeded", action="store_true")
    parser.add_argument("--json-out", default=None)
    parser.add_argument("--overhead", action="store_true",
                        help="only: per-iteration cost of the optimisers on a trivial problem")
    parser.add_argument("--tmax-sweep", action="store_true",
                        help="only: average-optimal point vs t_max (450, 100, 40 s), LC-SSA seed 0")
    args = parser.parse_args()
    population = args.population or (60 if args.quick else 300)
    iterations = args.iterations or (60 if args.quick else 500)
    seeds = [int(s) for s in (args.seeds or ("0,1" if args.quick else "0,1,2,3,4")).split(",")]
    algorithms = args.algorithms.split(",")
    wanted = args.scenarios.split(",")
    if args.overhead:
        print(f"load before: {os.getloadavg()}")
        overhead(population)
        print(f"load after: {os.getloadavg()}")
        return
    if args.tmax_sweep:
        print(f"load before: {os.getloadavg()}")
        tmax_sweep(seeds[0], population, iterations)
        return
    print(f"load before: {os.getloadavg()}  (cpus: {os.cpu_count()})")
    print(f"budget: population {population}, iterations {iterations}, seeds {seeds}")
    runs = []
    for name, scenario, mechanism in SCENARIOS:
        if name not in wanted:
            continue
        for seeding in (True, False):
            if not seeding and (args.no_unseeded or name != "paper"):
                continue
            for algorithm in algorithms:
                for seed in seeds:
                    r = one_run(name, scenario, mechanism, algorithm, population, iterations,
                                seed, seeding)
                    print(f"  done {name} {algorithm} seed {seed} seeding={seeding}: "
                          f"opt {r['optimise_wall_s']:.1f} s, min T ratio {r['min_T_ratio']:.4f},"
                          f" HV {r['hv']:.4f}  load {os.getloadavg()[0]:.2f}", flush=True)
                    runs.append(r)
    print(f"load after: {os.getloadavg()}")
    report(runs)
    print("\nseeds alone (no optimiser; the seeded runs' initial population), min T / T_bound:")
    for name, scenario, mechanism in SCENARIOS:
        if name in wanted:
            base = [seeds_only(scenario, mechanism, population, s) for s in seeds]
            print(f"  {name}: " + ", ".join(f"seed {b['seed']} {b['min_T_ratio']:.4f}"
                                            for b in base))
    if args.json_out:
        Path(args.json_out).write_text(json.dumps({"runs": runs, "paper": PAPER}, indent=1))


if __name__ == "__main__":
    main()
