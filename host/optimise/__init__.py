"""Multi-objective optimisers on one vectorised evaluator: LC-SSA, plain SSA (MSSA), NSGA-II.

Usage::

    problem = TrajectoryProblem(evaluator)      # any pymoo Problem (vectorised)
    result = run(problem, make_algorithm("lcssa", population=300), iterations=500, seed=0)
    i = average_optimal_index(result.F)

Every algorithm returns the same bounded archive of feasible non-dominated points
(``OptimiseResult``); the same seed gives the same archive bit for bit.
"""

from __future__ import annotations

from enum import Enum

from dockctl.host.optimise.base import (
    DEFAULT_ARCHIVE_SIZE,
    DEFAULT_ITERATIONS,
    DEFAULT_POPULATION,
    Algorithm,
    OptimiseResult,
    run,
)
from dockctl.host.optimise.lcssa import LevyCauchySalpSwarm
from dockctl.host.optimise.selection import (
    DEFAULT_WEIGHTS,
    average_optimal_index,
    normalised_scores,
)
from dockctl.host.optimise.ssa import SalpSwarm


class AlgorithmName(Enum):
    """The optimisers ``dockctl plan --algorithm`` accepts."""

    LCSSA = "lcssa"
    SSA = "ssa"
    NSGA2 = "nsga2"


def _nsga2() -> type[Algorithm]:
    # imported on use: pymoo's NSGA-II costs ~0.35 s of import time, which every dockctl verb
    # would otherwise pay when the CLI builds its parser
    from dockctl.host.optimise.nsga2 import Nsga2

    return Nsga2


ALGORITHMS: dict[AlgorithmName, type[Algorithm] | None] = {
    AlgorithmName.LCSSA: LevyCauchySalpSwarm,
    AlgorithmName.SSA: SalpSwarm,
    AlgorithmName.NSGA2: None,  # see _nsga2
}


def make_algorithm(name: str | AlgorithmName, population: int,
                   archive_size: int = DEFAULT_ARCHIVE_SIZE) -> Algorithm:
    """Build an optimiser by name.

    Raises:
        ValueError: unknown name (the message lists the known ones).
    """
    try:
        key = name if isinstance(name, AlgorithmName) else AlgorithmName(name)
    except ValueError:
        known = ", ".join(a.value for a in AlgorithmName)
        raise ValueError(f"unknown algorithm {name!r} (known: {known})") from None
    cls = ALGORITHMS[key] or _nsga2()
    return cls(population, archive_size)


__all__ = [
    "ALGORITHMS",
    "DEFAULT_ARCHIVE_SIZE",
    "DEFAULT_ITERATIONS",
    "DEFAULT_POPULATION",
    "DEFAULT_WEIGHTS",
    "Algorithm",
    "AlgorithmName",
    "OptimiseResult",
    "average_optimal_index",
    "make_algorithm",
    "normalised_scores",
    "run",
]
