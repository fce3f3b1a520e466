"""NSGA-II from pymoo as the reference optimiser, on the same evaluator and archive.

pymoo's own defaults (SBX crossover, polynomial mutation, binary tournament, rank and crowding
survival, duplicate elimination). The initial population is the one every algorithm gets (the
same random draw plus the same seeded rows), passed as pymoo's sampling. Every evaluated point
also goes into the shared bounded archive, so all three algorithms return the same kind of set.
"""

from __future__ import annotations

import numpy as np
from dockctl.host.optimise.base import Algorithm, CountingProblem, problem_bounds
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.problem import Problem


class _PymooProblem(Problem):
    """Vectorised pymoo view of the counting evaluator."""

    def __init__(self, evaluate: CountingProblem) -> None:
        p = evaluate.problem
        xl, xu = problem_bounds(p)
        super().__init__(n_var=p.n_var, n_obj=p.n_obj, n_ieq_constr=p.n_ieq_constr, xl=xl, xu=xu)
        self._eval = evaluate

    def _evaluate(self, X, out, *args, **kwargs):
        F, G = self._eval(np.asarray(X, dtype=float))
        out["F"] = F
        if self.n_ieq_constr:
            out["G"] = G


class Nsga2(Algorithm):
    """pymoo's NSGA-II behind the common ``setup``/``step`` interface."""

    name = "nsga2"

    def _initialise(self, X: np.ndarray) -> None:
        seed = int(self.rng.integers(0, 2**31 - 1))
        self._algo = NSGA2(pop_size=self.population, sampling=X)
        self._algo.setup(_PymooProblem(self.evaluate), termination=("n_gen", 10**9), seed=seed,
                         verbose=False)
        self._algo.next()  # evaluates the initial population

    def step(self, t: int, t_max: int) -> None:
        self._algo.next()
