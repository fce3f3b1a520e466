"""The initial population every optimiser starts from: time-scaled feasible shapes.

``seed_population`` (half of the population, every algorithm alike), ``profile_shapes`` (straight
lines whose progress is fitted to the slowest joint's time-optimal profile) and
``refined_seed`` (one deterministic shape, refined to be fast: ``refine.py``). docs/planner.md,
Seeding.
"""

from __future__ import annotations

import numpy as np
from dockctl.host.planning.bound import TimeBound, time_optimal_profile
from dockctl.host.planning.constraints import time_scale_factor
from dockctl.host.planning.problem import Evaluator
from dockctl.host.planning.refine import refined_fast_shape
from dockctl.host.planning.trajectory import SHAPE_MIN, scale_time

SEED_FRACTION = 0.5
"""Share of the initial population seeded with time-scaled feasible shapes (every algorithm)."""

PROFILE_OVERSAMPLE = 8
"""Profile-fitted candidates drawn per profile seed kept (the fastest are kept)."""

REFINE_CANDIDATES = 64
"""Profile-fitted candidates the refined seed starts from (the tightest is refined)."""
REFINE_RNG = 20240501
"""Their fixed generator seed: the refined seed is the same whatever the plan's seed."""


def profile_shapes(evaluator: Evaluator, bound: TimeBound, n: int, rng: np.random.Generator
                   ) -> np.ndarray:
    """Straight-line shapes whose progress along the line is a least-squares fit of the slowest
    joint's time-optimal profile, on jittered knot spans (decision vectors, time not yet scaled;
    the first one on uniform spans).
    """
    from scipy.interpolate import BSpline

    layout = evaluator.layout
    j = bound.slowest_joint
    distance = float(evaluator.goal_joints[j] - evaluator.start_joints[j])
    limits = evaluator.limits[:, j]
    if abs(distance) < 1e-9:
        return np.empty((0, layout.n_var))
    t, frac = time_optimal_profile(distance, limits[1], limits[2], limits[3])
    T = float(t[-1])
    X = np.empty((n, layout.n_var))
    for i in range(n):
        dt = np.full(layout.n_spans, T / layout.n_spans)
        if i:
            dt *= rng.uniform(0.6, 1.4, layout.n_spans)
            dt *= T / dt.sum()
        knots = np.concatenate([np.zeros(6), np.cumsum(dt)[:-1], np.full(6, T)])
        basis = BSpline.design_matrix(np.clip(t, 0.0, T * (1 - 1e-12)), knots, 5).toarray()
        fixed = basis[:, -3:].sum(axis=1)  # the three goal points at fraction 1
        free = basis[:, 3:-3]
        c, *_ = np.linalg.lstsq(free, frac - fixed, rcond=None)
        c = np.clip(np.maximum.accumulate(np.clip(c, 1e-4, 1.0 - 1e-4)), 1e-4, 1.0 - 1e-4)
        inc = np.diff(np.concatenate([[0.0], c, [1.0]]))
        inc = np.maximum(inc, 1e-9)
        inc = np.maximum(inc / inc.max(), SHAPE_MIN)
        X[i, layout.shape_slice] = np.repeat(inc, 6)
        X[i, layout.time_slice] = dt
    return X


def seed_population(evaluator: Evaluator, n: int, rng: np.random.Generator,
                    bound: TimeBound | None = None) -> tuple[np.ndarray, int]:
    """Time-scaled feasible shapes for the initial population (given to every algorithm alike).

    Each shape is stretched or shrunk in time so that its binding v/a/jerk limit is exactly
    active (``time_scale_factor``); every second random shape is then stretched further by a
    log-uniform factor up to t_max, so the seeds cover the front from fast to smooth.

    Shapes: a quarter (with ``bound``) are straight lines in pose space whose progress is a
    least-squares fit of the slowest joint's time-optimal profile (``profile_shapes``: the
    fastest after time scaling of ``PROFILE_OVERSAMPLE`` times as many candidates; never
    stretched: they seed the fast end), the rest half "straight" (the same increments for all
    six pose coordinates) and half fully random. Shapes that break a stroke are dropped. Costs
    one evaluation per candidate.

    Returns:
        ``(X, n_evaluated)``: (m, n_var) decision vectors, m <= n, feasible on the evaluator's
        grid, and the number of evaluations spent.
    """
    if n <= 0:
        return np.empty((0, evaluator.n_var)), 0
    layout = evaluator.layout
    t_max = evaluator.options.t_max_s
    X = np.empty((n, layout.n_var))
    shape = rng.uniform(SHAPE_MIN, 1.0, (n, layout.n_spans, 6))
    straight = np.arange(n) < n // 2
    shape[straight] = shape[straight][:, :, :1]
    X[:, layout.shape_slice] = shape.reshape(n, -1)
    X[:, layout.time_slice] = rng.uniform(0.2, 1.0, (n, layout.n_spans))
    profile = np.zeros(n, dtype=bool)
    n_evaluated = n
    n_profile = n // 4 if bound is not None else 0
    P = X[:0]
    if n_profile:
        P = profile_shapes(evaluator, bound, n_profile * PROFILE_OVERSAMPLE, rng)
    if len(P):
        full = evaluator.evaluate_full(P)
        n_evaluated += len(P)
        k = time_scale_factor(full.ratios, allow_faster=True)
        fastest = np.argsort(P[:, layout.time_slice].sum(axis=1) * k, kind="stable")
        P = P[fastest[: min(n_profile, int(np.isfinite(k).sum()))]]
        X[n - len(P):] = P
        profile[n - len(P):] = True
    full = evaluator.evaluate_full(X)
    k = time_scale_factor(full.ratios, allow_faster=True) * (1.0 + 1e-6)
    ok = np.isfinite(k)
    X, k, profile = X[ok], k[ok], profile[ok]
    total = X[:, layout.time_slice].sum(axis=1) * k
    stretch = np.ones(X.shape[0])
    spread = (np.arange(X.shape[0]) % 2 == 1) & ~profile
    room = np.log(np.maximum(t_max * (1.0 - 1e-9) / np.maximum(total, 1e-9), 1.0))
    stretch[spread] = np.exp(rng.random(int(spread.sum())) * room[spread])
    X = scale_time(layout, X, k * stretch)
    keep = X[:, layout.time_slice].sum(axis=1) <= t_max
    return X[keep], n_evaluated


def refined_seed(evaluator: Evaluator, bound) -> tuple[np.ndarray | None, int]:
    """The deterministic refined fast shape (``refine.py``), or None if the move has none."""
    P = profile_shapes(evaluator, bound, REFINE_CANDIDATES, np.random.default_rng(REFINE_RNG))
    if len(P) == 0:
        return None, 0
    k = time_scale_factor(evaluator.evaluate_full(P).ratios, allow_faster=True)
    start = P[int(np.argmin(P[:, evaluator.layout.time_slice].sum(axis=1) * k))]
    x, n_evaluated = refined_fast_shape(evaluator, bound, start)
    n_evaluated += len(P)
    F, G = evaluator.evaluate(x[None])
    if np.any(G[0] > 0.0):
        return None, n_evaluated + 1
    return x, n_evaluated + 1


