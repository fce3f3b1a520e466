"""The dock's default selection rule: the fastest trajectory within margins of every limit.

``select="margins"``: every point of the Pareto set is a shape that exact time scaling can make
as fast as its binding limit allows (``constraints``: the same path k times slower divides
velocity by k, acceleration by k², jerk by k³). The rule times each shape so that its peak
|velocity|, |acceleration| and |jerk| stay within the ``Margins`` fractions of every joint's
limit, and takes the shortest result; that time-scaled trajectory is verified on the 1 ms grid
and executed. Because the timing is fitted to the margins rather than chosen from where the
front happens to end, the dock time is a property of the move, the limits and the margins
(docs/planner.md, Selection).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from dockctl.host.errors import InputError, PlanningError
from dockctl.host.planning.constraints import time_scale_factor

if TYPE_CHECKING:  # the evaluator pulls in pymoo: only when planning
    from dockctl.host.planning.verified import LazyVerifier, VerifiedPoint

DOCK_FREE_POINTS = 7
"""Free control points of the dock's trajectories (8 knot spans; the paper's layout has 5, 6
spans). Six spans of a quintic cannot follow a time-optimal profile closely: the fastest
verified point is 1.02-1.06 x the time-optimal bound with them, 1.01-1.02 x with eight
(docs/planner.md, "Dock pace"). ``dockctl plan`` keeps the paper's layout."""

MARGINS_CHECKED = 4
"""Shapes verified on the 1 ms grid, the best by the optimiser's coarse-grid estimate first."""


@dataclass(frozen=True)
class Margins:
    """Shares of every joint's limits a trajectory may use (each in (0, 1]).

    Attributes:
        velocity: of |v| (default 1.0: the velocity limit itself).
        accel: of |a| (default 0.9).
        jerk: of |jerk| (default 0.8).
    """

    velocity: float = 1.0
    accel: float = 0.9
    jerk: float = 0.8

    def __post_init__(self) -> None:
        for name in ("velocity", "accel", "jerk"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 < value <= 1.0):
                raise InputError(f"margin {name} must be a fraction in (0, 1], got {value!r}")

    @property
    def fractions(self) -> tuple[float, float, float]:
        """(velocity, accel, jerk)."""
        return (float(self.velocity), float(self.accel), float(self.jerk))

    def describe(self) -> str:
        """One line for the operator."""
        return (f"fastest within {self.jerk:.0%} of the jerk, {self.accel:.0%} of the "
                f"acceleration and {self.velocity:.0%} of the velocity limit of every joint")

    def to_json(self) -> dict[str, float]:
        return {"velocity": self.velocity, "accel": self.accel, "jerk": self.jerk}


def margin_durations(T_s: np.ndarray, ratios: np.ndarray, margins: Margins) -> np.ndarray:
    """Each shape's duration once timed to the margins (exact time scaling, faster or slower).

    Args:
        T_s: (n,) durations as the shapes are timed now, s.
        ratios: (n, 4) their peak |q|, |v|, |a|, |jerk| as shares of the limits.
        margins: the shares allowed.

    Returns:
        (n,) ``T · max(r_v / f_v, sqrt(r_a / f_a), cbrt(r_j / f_j))``; inf where a stroke is
        broken (no timing fixes that).
    """
    share = np.array([1.0, *margins.fractions])
    k = time_scale_factor(np.asarray(ratios, dtype=float) / share, allow_faster=True)
    return np.asarray(T_s, dtype=float) * k


def margins_point(lazy: LazyVerifier, margins: Margins, always: np.ndarray | None = None
                  ) -> tuple[int, VerifiedPoint]:
    """The Pareto shape that is fastest when timed to ``margins``, timed so and verified.

    Args:
        lazy: the archive.
        margins: the shares of the limits.
        always: a decision vector checked as well, whether or not it is still in the archive
            (the plan's refined seed: a swarm point that dominates it on the optimiser's coarse
            grid can push it out of the archive and still be slower once verified).

    Returns:
        ``(row, point)``: the row of the shape in the archive (-1: ``always``, no longer in the
        archive) and the time-scaled, 1 ms-verified trajectory (``point.time_scale``: its
        factor against that shape as given, < 1 when it had slack).

    Raises:
        PlanningError: no shape holds the strokes and t_max once timed to the margins.
    """
    from dockctl.host.planning.verified import verify_point

    ev = lazy.evaluator
    estimate = margin_durations(lazy.X[:, ev.layout.time_slice].sum(axis=1),
                                ev.evaluate_full(lazy.X).ratios, margins)
    rows = [int(i) for i in np.argsort(estimate, kind="stable")[:MARGINS_CHECKED]
            if np.isfinite(estimate[i])]
    shapes = [(i, lazy.X[i]) for i in rows]
    if always is not None:
        same = np.flatnonzero(np.all(lazy.X == always, axis=1))
        if not len(same):
            shapes.append((-1, always))
        elif int(same[0]) not in rows:
            shapes.append((int(same[0]), lazy.X[same[0]]))
    best: tuple[int, VerifiedPoint] | None = None
    for i, x in shapes:
        point = verify_point(ev, x, allow_faster=True, fractions=margins.fractions)
        if point is not None and (best is None or point.T_total_s < best[1].T_total_s):
            best = (i, point)
    if best is None:
        raise PlanningError("no Pareto shape holds the strokes and t_max when timed to the "
                            f"margins ({margins.describe()})")
    return best


def peak_fractions(point: VerifiedPoint) -> dict[str, float]:
    """The verified point's peak |v|, |a|, |jerk| as the largest share of any joint's limit."""
    ratios = point.verification.ratios
    return {"velocity": float(ratios[1]), "accel": float(ratios[2]), "jerk": float(ratios[3])}
