"""The optimiser split, after pymoo: problem (what a point costs), algorithm (how the swarm moves),
termination (an iteration count) and result.

The problem is a pymoo ``Problem`` (vectorised; the planner's ``TrajectoryProblem``, or any of
pymoo's test problems such as ZDT1): one problem type, no adapter of our own.
``Algorithm.setup`` evaluates the initial population, ``Algorithm.step`` runs one iteration;
``run`` drives both and returns a frozen ``OptimiseResult``. Every random draw comes from one
``numpy.random.Generator`` seeded once, so the same seed gives the same result bit for bit.

Why the swarms are not pymoo ``Algorithm`` subclasses run by ``pymoo.optimize.minimize``:
measured, MSSA's moves on the same archive cost 2.7× more per iteration that way
(``benchmarks/bench_pymoo_swarm.py``, docs/planner.md "Optimisers"): pymoo's ``Population``
objects, its evaluator and its own optimum archive on every generation.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from dockctl.host.optimise.archive import Archive
from pymoo.core.problem import Problem

EvaluateFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
ProgressFn = Callable[[int, int, int], None]

DEFAULT_ARCHIVE_SIZE = 100
DEFAULT_POPULATION = 300
DEFAULT_ITERATIONS = 500
"""Default budget = the paper's (§3.1): ``dockctl plan`` on the demo scenario takes about 5 s
here on a quiet machine, 10–12 s at load 2–3 (docs/planner.md)."""


def problem_bounds(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """``(xl, xu)`` of a pymoo problem as float arrays of shape (n_var,)."""
    xl, xu = problem.bounds()
    return (np.broadcast_to(np.asarray(xl, dtype=float), (problem.n_var,)).copy(),
            np.broadcast_to(np.asarray(xu, dtype=float), (problem.n_var,)).copy())


class CountingProblem:
    """Counts evaluations and feeds every evaluated point into the shared archive."""

    def __init__(self, problem: Problem, archive: Archive, rng: np.random.Generator) -> None:
        self.problem = problem
        self.archive = archive
        self.rng = rng
        self.n_eval = 0

    def __call__(self, X: np.ndarray, update_archive: bool = True
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate a batch; with ``update_archive=False`` the caller merges it later
        (``self.archive.update``), e.g. once per iteration."""
        out = self.problem.evaluate(X, return_values_of=["F", "G"], return_as_dictionary=True)
        F = np.asarray(out["F"], dtype=float)
        G = out.get("G")
        if G is None or self.problem.n_ieq_constr == 0:
            G = np.zeros((X.shape[0], 0))
        G = np.asarray(G, dtype=float).reshape(X.shape[0], -1)
        self.n_eval += X.shape[0]
        if update_archive:
            self.archive.update(X, F, G, self.rng)
        return F, G


@dataclass(frozen=True)
class OptimiseResult:
    """The archive (feasible non-dominated points) after the last iteration.

    ``X``, ``F``, ``G`` are row-aligned; they are empty when no feasible point was found.
    ``wall_s`` is informational and not part of the determinism contract.
    """

    algorithm: str
    seed: int
    population: int
    iterations: int
    n_eval: int
    X: np.ndarray
    F: np.ndarray
    G: np.ndarray
    wall_s: float


class Algorithm(ABC):
    """One population-based optimiser; subclasses move the swarm in ``step``."""

    name: str = ""

    def __init__(self, population: int, archive_size: int = DEFAULT_ARCHIVE_SIZE) -> None:
        if population < 4:
            raise ValueError(f"population must be >= 4, got {population}")
        self.population = population
        self.archive_size = archive_size

    def setup(self, problem: Problem, seed: int, initial_X: np.ndarray | None = None) -> None:
        """Seed the generator, draw the initial population (after ``initial_X`` rows) and
        evaluate it."""
        self.problem = problem
        self.xl, self.xu = problem_bounds(problem)
        self.rng = np.random.default_rng(seed)
        self.archive = Archive(self.archive_size, problem.n_var, problem.n_obj,
                               problem.n_ieq_constr)
        self.evaluate = CountingProblem(problem, self.archive, self.rng)
        X = self.rng.random((self.population, problem.n_var)) * (self.xu - self.xl)
        X += self.xl
        if initial_X is not None and len(initial_X):
            n0 = min(len(initial_X), self.population)
            X[:n0] = np.clip(initial_X[:n0], self.xl, self.xu)
        self._initialise(X)

    @abstractmethod
    def _initialise(self, X: np.ndarray) -> None:
        """Evaluate the initial population ``X`` and set up the algorithm's state."""

    @abstractmethod
    def step(self, t: int, t_max: int) -> None:
        """Run iteration ``t`` (1-based) of ``t_max``."""

    # --- helpers shared by the swarms ---------------------------------------------------
    def to_unit(self, X: np.ndarray) -> np.ndarray:
        return (X - self.xl) / (self.xu - self.xl)

    def from_unit(self, U: np.ndarray) -> np.ndarray:
        return self.xl + np.clip(U, 0.0, 1.0) * (self.xu - self.xl)


def run(
    problem: Problem,
    algorithm: Algorithm,
    iterations: int,
    seed: int,
    initial_X: np.ndarray | None = None,
    progress: ProgressFn | None = None,
) -> OptimiseResult:
    """Optimise ``problem`` for ``iterations`` iterations (termination by iteration count).

    Args:
        progress: called as ``progress(t, iterations, n_eval)`` after each iteration.
    Returns:
        The archive as an ``OptimiseResult``.
    """
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    start = time.perf_counter()
    algorithm.setup(problem, seed, initial_X)
    for t in range(1, iterations + 1):
        algorithm.step(t, iterations)
        if progress is not None:
            progress(t, iterations, algorithm.evaluate.n_eval)
    archive = algorithm.archive
    return OptimiseResult(
        algorithm=algorithm.name,
        seed=seed,
        population=algorithm.population,
        iterations=iterations,
        n_eval=algorithm.evaluate.n_eval,
        X=archive.X.copy(),
        F=archive.F.copy(),
        G=archive.G.copy(),
        wall_s=time.perf_counter() - start,
    )
