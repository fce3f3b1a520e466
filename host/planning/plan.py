"""The plan pipeline: evaluator -> optimiser -> Pareto set -> average-optimal point -> verified
trajectory, with the time-optimal lower bound.

``plan(start_pose, goal_pose, mechanism, ...)`` returns a frozen ``PlanResult``. Every returned
trajectory is verified on a grid of at most 1 ms (``constraints.verify``). The optimiser checks
limits on a coarse grid, so a chosen point may overshoot a v/a/jerk limit by a hair between the
coarse samples; it is then stretched in time by the minimal exact factor
``k = max(r_v, sqrt(r_a), cbrt(r_j))`` of the fine-grid ratios (the same path, k times slower:
v/k, a/k², jerk/k³), re-verified, and ``time_scale`` records k. A point whose *positions* break a
stroke cannot be fixed by time and is passed over for the next best.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from dockctl.host.errors import InputError, PlanningError
from dockctl.host.optimise import (
    DEFAULT_ARCHIVE_SIZE,
    DEFAULT_ITERATIONS,
    DEFAULT_POPULATION,
    DEFAULT_WEIGHTS,
    OptimiseResult,
    make_algorithm,
    normalised_scores,
    run,
)
from dockctl.host.optimise.base import ProgressFn
from dockctl.host.optimise.selection import parse_select
from dockctl.host.planning.bound import TimeBound, time_optimal_bound
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.planning.pace import Margins, margins_point
from dockctl.host.planning.pose import Pose
from dockctl.host.planning.problem import Evaluator, PlannerOptions, TrajectoryProblem
from dockctl.host.planning.seeding import (
    SEED_FRACTION,
    profile_shapes,
    refined_seed,
    seed_population,
)
from dockctl.host.planning.trajectory import Trajectory
from dockctl.host.planning.verified import LazyVerifier, VerifiedPoint, verify_point

__all__ = ["PlanResult", "VerifiedPoint", "plan", "profile_shapes", "seed_population",
           "verify_point"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlanResult:
    """A finished plan: the selected trajectory, the whole Pareto set, the bound.

    Attributes:
        start_pose, goal_pose: the move, mm and deg.
        mechanism: the platform used.
        algorithm, seed, population, iterations: optimiser settings.
        options: evaluator settings (t_max_s, n_free, ...).
        weights: selection weights c_i.
        start_joints, goal_joints: (8,) joints, mm / deg.
        selected: the point picked by ``select``, verified.
        selected_index: its row in ``pareto_F``.
        min_time: the minimum-time Pareto point, verified (for the bound comparison).
        pareto_X, pareto_F: the optimiser's archive (feasible on the coarse grid), as found.
        bound: the ruckig time-optimal lower bound.
        n_eval: evaluations, including the seeding evaluations.
        optimise_wall_s: wall time of the optimiser run, s.
        seeding: whether the initial population was seeded (``seed_population``).
        select: the selection rule (``average``, ``fastest``, ``smoothest``, ``easiest`` or
            ``index:K``).
        archive_size: the archive bound (0: unbounded).
        min_time_index: the row of ``min_time``.
        verified: every row verified on the 1 ms grid so far, by row (``verified.py``).
        extremes: rule name -> row of the verified single-objective optimum (``fastest``
            always; ``smoothest`` and ``easiest`` with ``plan(verify_extremes=True)``).
        margins: with ``select="margins"``, the margins the selected point was timed to (the
            selected point is then the last row: row ``margins_source_index``'s shape timed to
            the margins, ``host/planning/pace.py``); None otherwise.
        margins_source_index: that source row (-1 without margins, or when the shape is the
            refined seed, which the margins rule always checks, no longer in the archive).
    """

    start_pose: Pose
    goal_pose: Pose
    mechanism: Mechanism
    algorithm: str
    seed: int
    population: int
    iterations: int
    options: PlannerOptions
    weights: tuple[float, ...]
    start_joints: np.ndarray
    goal_joints: np.ndarray
    selected: VerifiedPoint
    selected_index: int
    min_time: VerifiedPoint
    pareto_X: np.ndarray
    pareto_F: np.ndarray
    bound: TimeBound
    n_eval: int
    optimise_wall_s: float
    seeding: bool = True
    select: str = "average"
    archive_size: int = DEFAULT_ARCHIVE_SIZE
    min_time_index: int = 0
    verified: Mapping[int, VerifiedPoint] = field(default_factory=dict)
    extremes: Mapping[str, int] = field(default_factory=dict)
    margins: Margins | None = None
    margins_source_index: int = -1

    @property
    def pareto_objectives(self) -> np.ndarray:
        """(n, 3) objectives of the Pareto set as reported: the verified (time-stretched) values
        for every verified row, the optimiser's coarse-grid values for the others. The selected
        and minimum-time points are rows of it."""
        F = np.array(self.pareto_F, dtype=float, copy=True)
        for i, p in self.verified.items():
            F[i] = p.objectives
        return F

    @property
    def pareto_verified(self) -> np.ndarray:
        """(n,) True for the rows verified on the 1 ms grid."""
        mask = np.zeros(len(self.pareto_F), dtype=bool)
        mask[list(self.verified)] = True
        return mask

    @property
    def t_max_s(self) -> float:
        """Upper time bound used (it shapes the front and so the selection), s."""
        return self.options.t_max_s

    @property
    def ratio(self) -> float:
        """T_total / T_bound of the selected trajectory."""
        return self.selected.T_total_s / self.bound.T_bound_s

    @property
    def trajectory(self) -> Trajectory:
        """The selected trajectory."""
        return self.selected.trajectory


def _settle_all(lazy: LazyVerifier, rule: str | int, names: Sequence[str],
                weights: Sequence[float]) -> tuple[tuple[int, VerifiedPoint], dict[str, int]]:
    """Settle ``rule`` and every rule in ``names`` until one pass verifies nothing new, so that
    each winner is the best of the final reported objectives by its rule (a row verified for one
    rule can change another rule's ranking, e.g. the min-max range of the average score)."""
    while True:
        n_before = len(lazy.points) + len(lazy.refused)
        chosen = lazy.settle(rule, weights)
        extremes = {name: lazy.settle(name)[0] for name in names}
        if len(lazy.points) + len(lazy.refused) == n_before:
            return chosen, extremes


def plan(start_pose: Pose, goal_pose: Pose, mechanism: Mechanism, algorithm: str = "lcssa",
         population: int = DEFAULT_POPULATION, iterations: int = DEFAULT_ITERATIONS,
         seed: int = 0, options: PlannerOptions | None = None,
         weights: Sequence[float] = DEFAULT_WEIGHTS, seeding: bool = True,
         progress: ProgressFn | None = None, archive_size: int = DEFAULT_ARCHIVE_SIZE,
         select: str = "average", verify_extremes: bool = False,
         margins: Margins | None = None) -> PlanResult:
    """Plan a docking move.

    Args:
        start_pose, goal_pose: the move, mm and deg.
        mechanism: the platform (strokes and limits).
        algorithm: ``lcssa``, ``ssa`` or ``nsga2``.
        population, iterations: optimiser budget (evaluations ≈ population · (iterations + 1)).
        seed: every random draw derives from it (same seed, same plan).
        options: evaluator settings (t_max_s default 450 s, n_free, grid).
        weights: selection weights of (T_total, jerk_max, n_act).
        seeding: seed half of the initial population with time-scaled feasible shapes.
        progress: ``progress(t, iterations, n_eval)`` after every iteration.
        archive_size: bound of the Pareto archive (0: unbounded).
        select: which Pareto point becomes ``selected``: ``margins`` (the fastest shape timed
            to ``margins``, appended as the last row), ``average`` (eq. 31), ``fastest``,
            ``smoothest``, ``easiest`` or ``index:K`` (row K of the archive).
        verify_extremes: also verify the smoothest and easiest points (``extremes``).
        margins: the margins of ``select="margins"`` (default ``Margins()``: 100 % of the
            velocity, 90 % of the acceleration, 80 % of the jerk limit).

    Raises:
        ReachError: the start or goal pose is outside a stroke (one line naming the joint).
        InputError: a bad budget, seed, weights or algorithm name.
        PlanningError: no feasible trajectory was found.
    """
    weights = tuple(float(w) for w in weights)
    rule, algo = _rule_and_algorithm(select, algorithm, population, iterations, seed,
                                     archive_size, weights)
    evaluator = Evaluator(mechanism, start_pose, goal_pose, options)
    bound = _move_bound(evaluator)
    seeds, seed_evals, refined = _seeds(evaluator, bound, population, seed, seeding)
    result: OptimiseResult = run(TrajectoryProblem(evaluator), algo, iterations, seed, seeds,
                                 progress)
    if len(result.F) == 0:
        raise PlanningError(f"{algorithm} found no feasible trajectory in {iterations} iterations "
                            f"of {population}; raise --iterations or --population")
    lazy = LazyVerifier(evaluator, result.X, result.F)
    names = ("fastest", "smoothest", "easiest") if verify_extremes else ("fastest",)
    c = _choose(lazy, rule, names, weights, margins, result.X, result.F, refined)
    return PlanResult(
        start_pose=start_pose, goal_pose=goal_pose, mechanism=mechanism,
        algorithm=result.algorithm, seed=seed, population=population, iterations=iterations,
        options=evaluator.options, weights=weights, start_joints=evaluator.start_joints.copy(),
        goal_joints=evaluator.goal_joints.copy(), selected=c.selected, selected_index=c.index,
        min_time=lazy.points[c.fastest], pareto_X=c.X, pareto_F=c.F, bound=bound,
        n_eval=result.n_eval + seed_evals, optimise_wall_s=result.wall_s, seeding=seeding,
        select=select, archive_size=archive_size, min_time_index=c.fastest,
        verified=dict(lazy.points), extremes=c.extremes, margins=c.margins,
        margins_source_index=c.source,
    )


@dataclass(frozen=True)
class _Choice:
    """The selected point and the archive it is a row of (with a paced point appended)."""

    index: int
    selected: VerifiedPoint
    extremes: dict[str, int]
    fastest: int
    X: np.ndarray
    F: np.ndarray
    source: int  # the row a paced point was timed from (-1: not paced)
    margins: Margins | None


def _choose(lazy: LazyVerifier, rule: str | int, names: tuple[str, ...], weights: tuple[float, ...],
            margins: Margins | None, X: np.ndarray, F: np.ndarray,
            refined: np.ndarray | None) -> _Choice:
    """Verify until the rule's choice and the named extremes are stable; for ``margins``,
    time the fastest verified shape (the refined seed always among those checked) to the
    margins and append it as the archive's last row."""
    paced = rule == "margins"
    (index, selected), extremes = _settle_all(lazy, "fastest" if paced else rule, names,
                                              weights)
    source = -1
    if paced:
        margins = margins or Margins()
        source, selected = margins_point(lazy, margins, always=refined)
        index = len(F)
        X, F = np.vstack([X, selected.x[None]]), np.vstack([F, [selected.objectives]])
        lazy.points[index] = selected
    else:
        margins = None
    return _Choice(index, selected, extremes, extremes["fastest"], X, F, source, margins)


def _seeds(evaluator: Evaluator, bound, population: int, seed: int,
           seeding: bool) -> tuple[np.ndarray, int, np.ndarray | None]:
    """The seeded part of the initial population, the evaluations it cost and the refined
    seed (None without one)."""
    if not seeding:
        return np.empty((0, evaluator.n_var)), 0, None
    seed_rng = np.random.default_rng([seed, 1])
    X, n_evaluated = seed_population(evaluator, int(population * SEED_FRACTION), seed_rng, bound)
    refined, n_refine = refined_seed(evaluator, bound)
    if refined is None:
        return X, n_evaluated + n_refine, None
    return np.vstack([refined[None], X]), n_evaluated + n_refine, refined


def _rule_and_algorithm(select: str, algorithm: str, population: int, iterations: int,
                        seed: int, archive_size: int, weights: tuple[float, ...]):
    """The selection rule and the optimiser, after checking every setting.

    Raises:
        InputError: a bad budget, seed, archive size, weights, rule or algorithm name.
    """
    _check_budget(population, iterations, seed, archive_size)
    try:
        rule = parse_select(select)
        algo = make_algorithm(algorithm, population, archive_size)
        normalised_scores(np.zeros((1, 3)), weights)
    except ValueError as err:
        raise InputError(str(err)) from err
    return rule, algo


def _check_budget(population: int, iterations: int, seed: int, archive_size: int) -> None:
    """Raises InputError on a budget, seed or archive size the optimiser cannot take."""
    if not isinstance(population, int) or population < 4:
        raise InputError(f"population must be an integer >= 4, got {population!r}")
    if not isinstance(iterations, int) or iterations < 1:
        raise InputError(f"iterations must be an integer >= 1, got {iterations!r}")
    if not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    if not isinstance(archive_size, int) or archive_size < 0 or 0 < archive_size < 3:
        raise InputError(f"archive size must be 0 (unbounded) or an integer >= 3, "
                         f"got {archive_size!r}")


def _move_bound(evaluator: Evaluator):
    """The move's time-optimal bound; InputError if there is nothing to plan or t_max is short."""
    bound = time_optimal_bound(evaluator.start_joints, evaluator.goal_joints, evaluator.limits)
    if bound.T_bound_s <= 0.0:
        raise InputError("start and goal pose give the same joint values: nothing to plan")
    if evaluator.options.t_max_s < bound.T_bound_s:
        raise InputError(f"t_max {evaluator.options.t_max_s:g} s is below the time-optimal bound "
                         f"{bound.T_bound_s:.3f} s of this move: no trajectory can make it")
    return bound
