"""Does running the swarm as a pymoo ``Algorithm`` (``_setup``/``_infill``/``_advance`` through
``pymoo.optimize.minimize``, the way ``pymoo/algorithms/moo/mopso_cd.py`` does) cost speed?

Run: ``.venv/bin/python benchmarks/bench_pymoo_swarm.py [--population 300] [--iterations 100]``

Both variants do MSSA's moves (``host/optimise/ssa.py``: leaders around a food source drawn
from the archive, followers in a chain) with the same archive (``host/optimise/archive.py``) on
the same nearly free 3-objective, 42-variable problem (the one of ``bench_planner.py
--overhead``), so the difference is the framework: pymoo's ``Population``/``Individual``
objects, its ``Evaluator`` and ``Problem.evaluate`` checks, ``minimize``'s termination and
callback, against ``host/optimise/base.py: run`` (which takes the same pymoo ``Problem``).
Prints ms per iteration of each.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from pymoo.core.algorithm import Algorithm as PymooAlgorithm
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.optimize import minimize

from dockctl.host.optimise import make_algorithm, run
from dockctl.host.optimise.archive import Archive
from dockctl.host.optimise.ssa import c1_coefficient, follow_chain


def _evaluate(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    F = np.stack([X[:, 0], 1 - np.sqrt(X[:, 0]) + X[:, 1:].mean(1), X[:, 2]], axis=1)
    return F, np.full((len(X), 5), -1.0)


class Trivial(Problem):
    def __init__(self) -> None:
        super().__init__(n_var=42, n_obj=3, n_ieq_constr=5, xl=0.0, xu=1.0)

    def _evaluate(self, X, out, *args, **kwargs):
        out["F"], out["G"] = _evaluate(X)


class PymooSalpSwarm(PymooAlgorithm):
    """MSSA as a pymoo Algorithm: the swarm and the archive as plain arrays, like mopso_cd."""

    def __init__(self, pop_size: int, archive_size: int = 100, **kwargs) -> None:
        super().__init__(**kwargs)
        self.pop_size = pop_size
        self.archive_size = archive_size

    def _setup(self, problem, **kwargs):
        self.rng = np.random.default_rng(self.seed)
        self.front = Archive(self.archive_size, problem.n_var, problem.n_obj,
                               problem.n_ieq_constr)
        self.n_leaders = self.pop_size // 2

    def _initialize_infill(self):
        return Population.new(X=self.rng.random((self.pop_size, self.problem.n_var)))

    def _initialize_advance(self, infills=None, **kwargs):
        self.U = infills.get("X").copy()
        self.front.update(self.U, infills.get("F"), infills.get("G"), self.rng)
        self.pop = infills

    def _infill(self):
        t, t_max = self.n_iter, self.termination.n_max_gen
        food = self.front.select_food(self.rng)[0]
        n, d = self.n_leaders, self.problem.n_var
        step = c1_coefficient(t, t_max) * self.rng.random((n, d))
        c3 = self.rng.random((n, d))
        U = self.U
        U[:n] = np.clip(np.where(c3 >= 0.5, food + step, food - step), 0.0, 1.0)
        follow_chain(U, n)
        return Population.new(X=U.copy())

    def _advance(self, infills=None, **kwargs):
        self.front.update(infills.get("X"), infills.get("F"), infills.get("G"), self.rng)
        self.pop = infills

    def _set_optimum(self):
        self.opt = Population.new(X=self.front.X, F=self.front.F)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--population", type=int, default=300)
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"load before {os.getloadavg()}")
    box = Trivial()
    ours, theirs = [], []
    for rep in range(args.repeats):
        t0 = time.perf_counter()
        run(box, make_algorithm("ssa", args.population), args.iterations, seed=rep)
        ours.append((time.perf_counter() - t0) / args.iterations * 1e3)
        t0 = time.perf_counter()
        minimize(Trivial(), PymooSalpSwarm(args.population), ("n_gen", args.iterations + 1),
                 seed=rep, verbose=False)
        theirs.append((time.perf_counter() - t0) / args.iterations * 1e3)
    print(f"ssa, ours (host/optimise/base.py run): {min(ours):.2f} ms/iteration (best of "
          f"{args.repeats}; all {', '.join(f'{v:.2f}' for v in ours)})")
    print(f"ssa as a pymoo Algorithm through minimize: {min(theirs):.2f} ms/iteration (all "
          f"{', '.join(f'{v:.2f}' for v in theirs)})")
    print(f"load after {os.getloadavg()}")


if __name__ == "__main__":
    main()
