"""Time the planner's vectorised evaluator on a population (paper scenario, paper-model mechanism).

Run: ``.venv/bin/python benchmarks/bench_evaluator.py [--population 300] [--repeats 200]``.
Prints ms per population evaluation (median and best of the repeats) and the machine load.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from dockctl.host.planning import Evaluator, PlannerOptions, load_mechanism, load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--samples-per-span", type=int, default=PlannerOptions.samples_per_span)
    parser.add_argument("--n-free", type=int, default=PlannerOptions.n_free)
    args = parser.parse_args()
    mech = load_mechanism(ROOT / "configs" / "mechanism-paper-model.yaml")
    sc = load_scenario(ROOT / "configs" / "scenarios" / "paper.yaml")
    opts = PlannerOptions(samples_per_span=args.samples_per_span, n_free=args.n_free)
    ev = Evaluator(mech, sc.start_pose, sc.goal_pose, opts)
    rng = np.random.default_rng(0)
    xl, xu = ev.bounds()
    X = rng.uniform(xl, xu, (args.population, ev.n_var))
    for _ in range(5):
        ev.evaluate(X)
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        ev.evaluate(X)
        times.append(time.perf_counter() - t0)
    med, best = statistics.median(times) * 1e3, min(times) * 1e3
    load = os.getloadavg()
    print(
        f"evaluate: population {args.population}, n_free {args.n_free}, "
        f"{args.samples_per_span} samples/span: median {med:.2f} ms, best {best:.2f} ms "
        f"({args.repeats} repeats; load avg {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})"
    )
    print(f"-> 500 iterations of this population: {med * 500 / 1e3:.2f} s of evaluation")


if __name__ == "__main__":
    main()
