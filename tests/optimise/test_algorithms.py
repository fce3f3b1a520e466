"""Optimisers: same seed same result, a known front reached, the archive's invariants."""

from __future__ import annotations

import numpy as np
import pytest
from pymoo.indicators.igd import IGD
from pymoo.problems import get_problem

from pymoo.core.problem import Problem

from dockctl.host.optimise import AlgorithmName, make_algorithm, run
from dockctl.host.optimise.archive import Archive, non_dominated_mask
from dockctl.host.optimise.lcssa import levy_steps, mantegna_sigma_u, selection_probability
from dockctl.host.optimise.ssa import c1_coefficient

NAMES = [a.value for a in AlgorithmName]


def _zdt1() -> tuple[Problem, np.ndarray]:
    problem = get_problem("zdt1", n_var=10)
    return problem, problem.pareto_front()


class _Constrained(Problem):
    """Two objectives with one constraint cutting the box: x0 + x1 >= 0.5."""

    def __init__(self) -> None:
        super().__init__(n_var=5, n_obj=2, n_ieq_constr=1, xl=np.zeros(5), xu=np.ones(5))

    def _evaluate(self, X, out, *args, **kwargs):
        out["F"] = np.stack([X[:, 0], 1.0 - np.sqrt(np.clip(X[:, 0], 0, 1)) + X[:, 2:].sum(1)],
                            axis=1)
        out["G"] = (0.5 - X[:, 0] - X[:, 1])[:, None]


def _constrained() -> Problem:
    return _Constrained()


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_result_bit_for_bit(name: str) -> None:
    problem = _constrained()
    a = run(problem, make_algorithm(name, 20), 15, seed=7)
    b = run(problem, make_algorithm(name, 20), 15, seed=7)
    c = run(problem, make_algorithm(name, 20), 15, seed=8)
    assert a.X.tobytes() == b.X.tobytes() and a.F.tobytes() == b.F.tobytes()
    assert a.n_eval == b.n_eval == 20 * 16
    assert a.X.shape != c.X.shape or a.X.tobytes() != c.X.tobytes()


@pytest.mark.parametrize("name", NAMES)
def test_zdt1_front_reached(name: str) -> None:
    problem, front = _zdt1()
    result = run(problem, make_algorithm(name, 50), 250 if name == "ssa" else 100, seed=1)
    igd = IGD(front).do(result.F)
    assert igd < (0.05 if name == "ssa" else 0.02), igd


@pytest.mark.parametrize("name", NAMES)
def test_archive_feasible_and_non_dominated(name: str) -> None:
    result = run(_constrained(), make_algorithm(name, 20), 20, seed=3)
    assert len(result.F) > 0
    assert np.all(result.G <= 0.0)
    assert np.all(non_dominated_mask(result.F))
    assert len(result.F) <= 100


def test_initial_rows_are_used() -> None:
    problem = _constrained()
    seed_row = np.full((1, 5), 0.25)
    seed_row[0, 2:] = 0.0
    algo = make_algorithm("lcssa", 10)
    algo.setup(problem, seed=0, initial_X=seed_row)
    assert np.any(np.all(algo.archive.X == seed_row[0], axis=1))


def test_archive_bounded_keeps_extremes() -> None:
    rng = np.random.default_rng(0)
    archive = Archive(10, 1, 2, 0)
    f0 = np.linspace(0.0, 1.0, 200)
    F = np.stack([f0, 1.0 - f0], axis=1)
    archive.update(f0[:, None], F, np.zeros((200, 0)), rng)
    assert len(archive) == 10
    assert archive.F[:, 0].min() == 0.0 and archive.F[:, 1].min() == 0.0


def test_unknown_algorithm_named() -> None:
    with pytest.raises(ValueError, match="unknown algorithm 'pso'.*lcssa"):
        make_algorithm("pso", 10)


def test_coefficients() -> None:
    assert c1_coefficient(0, 500) == 2.0
    assert c1_coefficient(500, 500) == pytest.approx(2 * np.exp(-16))
    assert selection_probability(0, 100) == pytest.approx(1.05)
    assert selection_probability(100, 100) == pytest.approx(0.05, abs=1e-8)
    assert mantegna_sigma_u(1.5) == pytest.approx(0.6966, abs=1e-4)
    steps = levy_steps(np.random.default_rng(0), (20000,))
    assert abs(np.median(steps)) < 0.05 and np.mean(np.abs(steps) > 5) > 0.005  # heavy tail


def test_unbounded_archive_keeps_every_non_dominated_point() -> None:
    from dockctl.host.optimise.archive import UNBOUNDED

    rng = np.random.default_rng(0)
    f1 = np.linspace(0.0, 1.0, 500)
    F = np.column_stack([f1, 1.0 - f1])  # 500 mutually non-dominated points
    X = f1[:, None]
    G = np.zeros((500, 0))
    unbounded = Archive(UNBOUNDED, 1, 2, 0)
    unbounded.update(X, F, G, rng)
    bounded = Archive(100, 1, 2, 0)
    bounded.update(X, F, G, rng)
    assert len(unbounded) == 500 and len(bounded) == 100
    dominated = np.column_stack([f1 + 0.1, 1.1 - f1])
    unbounded.update(X, dominated, G, rng)
    assert len(unbounded) == 500


def test_crowding_ranks_tree_counts_like_the_dense_test() -> None:
    from dockctl.host.optimise import archive as arch

    rng = np.random.default_rng(3)
    F = np.column_stack([rng.random(1500), rng.integers(0, 40, 1500) / 7.0, np.zeros(1500)])
    tree = arch.crowding_ranks(F)
    span = F.max(axis=0) - F.min(axis=0)
    close = np.ones((1500, 1500), dtype=bool)
    for k in range(2):
        close &= np.abs(F[:, k, None] - F[None, :, k]) < span[k] * arch.RANK_RADIUS_FRACTION
    dense = close.sum(axis=1)
    assert np.array_equal(tree, dense)
