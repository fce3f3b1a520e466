"""Fine-grid verification of Pareto points, done lazily: only the points a selection needs.

Verifying one point on the <= 1 ms grid costs about 0.65 s for a 200 s move here (measured on
the demo front: 65 s for 100 points), so a plan never verifies its whole archive. Instead a
selection rule is *settled*: pick the best row by the rule over the current objectives, verify
it (which may stretch it in time by ``k >= 1`` and so change its objectives, or refuse it on a
stroke), replace its row by the verified values, and pick again, until the best row is a
verified one. The objectives reported for the Pareto set (``Verified.objectives``) are then the
verified values for every verified row and the optimiser's values for the others, so the
selected and the minimum-time point are always rows of that list and the best of it by their
rule.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from dockctl.host.errors import PlanningError, ReachError
from dockctl.host.optimise.selection import DEFAULT_WEIGHTS, rule_scores
from dockctl.host.planning.constraints import Verification, fit_to_limits
from dockctl.host.planning.objectives import jerk_max
from dockctl.host.planning.problem import Evaluator
from dockctl.host.planning.trajectory import Trajectory, scale_time

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class VerifiedPoint:
    """One Pareto point after fine-grid verification (and minimal time stretch if needed).

    Attributes:
        x: decision vector (shape increments, Δt in s), after any time stretch.
        trajectory: its trajectory.
        verification: the <= 1 ms grid check (``ok`` is always True here).
        time_scale: the factor k >= 1 applied to every Δt (1.0: none needed).
        T_total_s: total time, s.
        jerk_max: f2 on the fine grid, mm/s³ (roll joints scaled by their jerk-limit ratio).
        n_act: f3 of the evaluator (coarse-grid quadrature).
    """

    x: np.ndarray
    trajectory: Trajectory
    verification: Verification
    time_scale: float
    T_total_s: float
    jerk_max: float
    n_act: float

    @property
    def objectives(self) -> tuple[float, float, float]:
        """(T_total_s, jerk_max, n_act)."""
        return (self.T_total_s, self.jerk_max, self.n_act)


def verify_point(evaluator: Evaluator, x: np.ndarray, allow_faster: bool = False,
                 fractions: tuple[float, float, float] = (1.0, 1.0, 1.0)
                 ) -> VerifiedPoint | None:
    """Verify one decision vector on the <= 1 ms grid, stretching time minimally if needed
    (``constraints.fit_to_limits``: k from the fine-grid ratios, re-verified, 1e-5 head-room).

    Args:
        evaluator: the plan's evaluator.
        x: the decision vector.
        allow_faster: also shrink time where the shape has slack (the tightest timing).
        fractions: the share of the velocity, acceleration and jerk limits to time it to.

    Returns:
        The verified point, or None if a stroke is broken or t_max would be exceeded.
    """
    try:
        traj, check, k_total = fit_to_limits(evaluator.decode(x), allow_faster=allow_faster,
                                             fractions=fractions)
    except (ReachError, PlanningError) as err:
        logger.info("point refused by the fine-grid check: %s", err)
        return None
    if traj.duration_s > evaluator.options.t_max_s * (1.0 + 1e-9):
        return None
    x = scale_time(evaluator.layout, x, k_total)[0]
    limits = evaluator.limits
    n_act = float(evaluator.evaluate(x[None])[0][0, 2])
    return VerifiedPoint(
        x=x,
        trajectory=traj,
        verification=check,
        time_scale=k_total,
        T_total_s=traj.duration_s,
        jerk_max=float(jerk_max(check.abs_max[3], limits[3])),
        n_act=n_act,
    )


class LazyVerifier:
    """The archive with the verified rows known so far (see the module docstring).

    Args:
        evaluator: the plan's evaluator (decodes and re-evaluates points).
        X, F: the archive, row-aligned (the optimiser's decision vectors and objectives).
    """

    def __init__(self, evaluator: Evaluator, X: np.ndarray, F: np.ndarray) -> None:
        self.evaluator = evaluator
        self.X = X
        self.F = F
        self.points: dict[int, VerifiedPoint] = {}
        self.refused: set[int] = set()

    def check(self, i: int) -> VerifiedPoint | None:
        """Verify row ``i`` once (cached); None if it breaks a stroke or t_max."""
        if i in self.points:
            return self.points[i]
        if i in self.refused:
            return None
        point = verify_point(self.evaluator, self.X[i])
        if point is None:
            logger.info("Pareto point %d fails the fine-grid check on a stroke; next", i)
            self.refused.add(i)
        else:
            self.points[i] = point
        return point

    def objectives(self) -> np.ndarray:
        """(n, 3): verified values for the verified rows, the optimiser's for the rest."""
        F = np.array(self.F, dtype=float, copy=True)
        for i, p in self.points.items():
            F[i] = p.objectives
        return F

    def verified_mask(self) -> np.ndarray:
        """(n,) True for the rows verified so far."""
        mask = np.zeros(len(self.F), dtype=bool)
        mask[list(self.points)] = True
        return mask

    def settle(self, rule: str | int, weights: Sequence[float] = DEFAULT_WEIGHTS
               ) -> tuple[int, VerifiedPoint]:
        """The best verified row by ``rule`` (a name of ``SELECT_RULES`` or a row index).

        Raises:
            PlanningError: every row breaks a stroke, or the named row does (or is missing).
        """
        if isinstance(rule, int):
            if not 0 <= rule < len(self.F):
                raise PlanningError(f"select index:{rule}: the Pareto set has {len(self.F)} "
                                    f"points (0..{len(self.F) - 1})")
            point = self.check(rule)
            if point is None:
                raise PlanningError(f"select index:{rule}: that point breaks a stroke or t_max "
                                    "on the 1 ms grid")
            return rule, point
        while True:
            alive = np.array([i for i in range(len(self.F)) if i not in self.refused])
            if alive.size == 0:
                raise PlanningError("no Pareto point holds every limit on the 1 ms grid")
            scores = rule_scores(self.objectives()[alive], rule, weights)
            i = int(alive[int(np.argmin(scores))])
            if i in self.points:
                return i, self.points[i]
            self.check(i)
