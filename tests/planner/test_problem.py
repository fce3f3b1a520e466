"""The vectorised evaluator and its pymoo Problem."""

from __future__ import annotations

import numpy as np
import pytest

from dockctl.host.planning import (
    Difficulty,
    Evaluator,
    PlannerOptions,
    TrajectoryProblem,
    time_scale_factor,
    verify,
)


@pytest.fixture(scope="module")
def ev(paper_mech, paper):
    return Evaluator(paper_mech, paper.start_pose, paper.goal_pose)


def _population(ev, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xl, xu = ev.bounds()
    X = rng.uniform(xl, xu, (n, ev.n_var))
    X[:, ev.layout.time_slice] = rng.uniform(1.0, 30.0, (n, ev.layout.n_spans))
    return X


def test_shapes_and_objectives(ev) -> None:
    X = _population(ev, 17)
    F, G = ev.evaluate(X)
    assert F.shape == (17, 3) and G.shape == (17, 5)
    assert F[:, 0] == pytest.approx(X[:, ev.layout.time_slice].sum(axis=1))
    assert G[:, 4] == pytest.approx(F[:, 0] / 450.0 - 1.0)
    assert np.all((F[:, 2] > 0) & (F[:, 2] < 1))
    # row i of a batch equals evaluating row i alone (no cross-talk between individuals)
    F3, G3 = ev.evaluate(X[3:4])
    assert F3[0] == pytest.approx(F[3]) and G3[0] == pytest.approx(G[3])


def test_jerk_objective_matches_fine_verification(ev) -> None:
    X = _population(ev, 5, seed=1)
    F, _ = ev.evaluate(X)
    for i in range(5):
        fine = verify(ev.decode(X[i])).abs_max[3]
        expected = np.max(fine / ev.limits[3]) * ev.limits[3, 0]
        assert F[i, 1] == pytest.approx(expected, rel=0.03)


def test_stroke_usage_depends_on_shape_and_timing(ev) -> None:
    x = np.concatenate([np.full(36, 0.5), [5.0, 5, 5, 5, 5, 5]])
    early = x.copy()
    early[-6:] = [1.0, 1, 1, 1, 1, 25]  # rush to the goal, then settle slowly
    late = x.copy()
    late[-6:] = [25.0, 1, 1, 1, 1, 1]
    f3 = ev.evaluate(np.stack([x, early, late]))[0][:, 2]
    assert len({round(v, 4) for v in f3}) == 3
    shape = x.copy()
    shape[:6] = 1.0  # a big first step in every coordinate
    assert ev.evaluate(shape[None])[0][0, 2] != pytest.approx(f3[0], abs=1e-4)


def test_n_act_jacobian_barely_varies(paper_mech, paper) -> None:
    ev = Evaluator(
        paper_mech,
        paper.start_pose,
        paper.goal_pose,
        PlannerOptions(difficulty=Difficulty.N_ACT_JACOBIAN),
    )
    f3 = ev.evaluate(_population(ev, 200, seed=2))[0][:, 2]
    lo, hi = 1 / np.cos(np.radians(1.15)), 1 / np.cos(np.radians(6.10))
    assert np.all((f3 > lo) & (f3 < hi))
    assert hi - lo < 0.006


def test_invalid_rows_are_infeasible_not_crashes(ev) -> None:
    X = _population(ev, 3)
    X[1, -1] = -2.0
    X[2, 0] = np.nan
    F, G = ev.evaluate(X)
    assert np.all(np.isfinite(F[0])) and np.all(np.isinf(F[1:])) and np.all(G[1:] > 0)
    full = ev.evaluate_full(X)
    assert np.all(np.isinf(time_scale_factor(full.ratios)[1:]))


def test_pymoo_problem(ev) -> None:
    problem = TrajectoryProblem(ev)
    assert (problem.n_var, problem.n_obj, problem.n_ieq_constr) == (42, 3, 5)
    X = _population(ev, 8)
    out = problem.evaluate(X, return_as_dictionary=True)
    F, G = ev.evaluate(X)
    assert out["F"] == pytest.approx(F) and out["G"] == pytest.approx(G)


def test_more_free_points(paper_mech, paper) -> None:
    ev = Evaluator(paper_mech, paper.start_pose, paper.goal_pose, PlannerOptions(n_free=8))
    X = _population(ev, 4)
    assert ev.n_var == 63 and ev.evaluate(X)[0].shape == (4, 3)
