"""A deterministic fast shape for every move: the time-optimal profile fitted, then refined.

``refined_fast_shape(evaluator, bound)`` starts from the straight line in pose space whose
progress is the least-squares fit of the slowest joint's time-optimal (ruckig) profile on
uniform knot spans (``plan.profile_shapes``' first candidate, which draws nothing at random),
and minimises its *tight* duration — the total time after the exact time scaling that makes its
binding velocity, acceleration or jerk limit active — over the shared progress increments and
the knot spans with Nelder–Mead (scipy), on a grid of ``REFINE_SAMPLES_PER_SPAN`` samples per
span (the optimiser's 8 underestimate an acceleration peak by up to 3 %), in
``REFINE_ROUNDS`` rounds, each restarted from the last one's best on a fresh simplex (an
adaptive simplex in 16 dimensions shrinks before it has found the narrow valley; a restart
finds more of it for the same evaluations). Nothing in it depends
on the optimiser's seed, so the same move always gives the same shape; ``plan`` adds it to the
seeded part of the initial population (docs/planner.md, Selection).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
from dockctl.host.planning.bound import TimeBound
from dockctl.host.planning.constraints import time_scale_factor
from dockctl.host.planning.pose import Pose
from dockctl.host.planning.problem import Evaluator
from dockctl.host.planning.trajectory import SHAPE_MIN, scale_time
from scipy.optimize import minimize

logger = logging.getLogger(__name__)

REFINE_SAMPLES_PER_SPAN = 29
"""Grid of the refinement's cost: 4·7 + 1 samples per span contain the optimiser's 8 (so a
shape tight here is feasible there); the 1 ms check verifies the result anyway."""
REFINE_MAX_EVALUATIONS = 1200
"""Nelder–Mead's budget over all rounds: about 1.2 CPU s with 8 knot spans (the dock's layout).
(3,000 in one round gained 0.1–0.3 % of time for 2.5 × the cost.)"""
REFINE_ROUNDS = 2
"""Rounds the budget is split into (2 × 600 beat 1 × 1,200 and 800 + 400 on every move of
``benchmarks/bench_pace.py`` that was tried: docs/planner.md, "Dock pace")."""


def _decision(evaluator: Evaluator, z: np.ndarray) -> np.ndarray:
    """``z`` (log progress increments, log Δt) -> a straight-line decision vector."""
    layout = evaluator.layout
    n = layout.n_spans
    x = np.empty(layout.n_var)
    inc = np.exp(np.clip(z[:n], np.log(SHAPE_MIN), 0.0))
    x[layout.shape_slice] = np.repeat(inc, 6)
    x[layout.time_slice] = np.exp(np.clip(z[n:], -30.0, np.log(evaluator.options.t_max_s)))
    return x


def refined_fast_shape(evaluator: Evaluator, bound: TimeBound, start: np.ndarray
                       ) -> tuple[np.ndarray, int]:
    """The refined straight-line shape, timed tight against every limit.

    Args:
        evaluator: the plan's evaluator.
        bound: the move's time-optimal bound.
        start: a straight-line decision vector to start from (same increments for all six
            coordinates), e.g. ``profile_shapes``' first row.

    Returns:
        ``(x, n_evaluated)``: the decision vector (Δt already scaled so that the binding limit
        is active on the refinement's grid) and the evaluations spent.
    """
    layout = evaluator.layout
    fine = Evaluator(evaluator.mechanism, Pose.from_sequence(evaluator.start),
                     Pose.from_sequence(evaluator.goal),
                     replace(evaluator.options, samples_per_span=REFINE_SAMPLES_PER_SPAN))

    def tight_s(z: np.ndarray) -> float:
        x = _decision(evaluator, z)
        k = float(time_scale_factor(fine.evaluate_full(x[None]).ratios, allow_faster=True)[0])
        return float(x[layout.time_slice].sum() * k) if np.isfinite(k) else 1e9

    x, n_evaluated = start, 0
    for _ in range(REFINE_ROUNDS):  # each round from the last one's shape, timed tight
        inc = x[layout.shape_slice].reshape(layout.n_spans, 6)[:, 0]
        z0 = np.concatenate([np.log(inc), np.log(x[layout.time_slice])])
        res = minimize(tight_s, z0, method="Nelder-Mead",
                       options={"maxfev": REFINE_MAX_EVALUATIONS // REFINE_ROUNDS,
                                "xatol": 1e-6, "fatol": 1e-7, "adaptive": True})
        x = _decision(evaluator, res.x if res.fun <= tight_s(z0) else z0)
        k = time_scale_factor(fine.evaluate_full(x[None]).ratios, allow_faster=True)
        x = scale_time(layout, x[None], k * (1.0 + 1e-6))[0]
        n_evaluated += int(res.nfev) + 2
    logger.info("refined fast shape: %.4f s (bound %.4f s, %d evaluations)",
                float(x[layout.time_slice].sum()), bound.T_bound_s, n_evaluated)
    return x, n_evaluated
