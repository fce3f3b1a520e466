"""The plan pipeline: fine-grid verification with the minimal time stretch, seeding, plan()."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dockctl.host.errors import InputError, ReachError
from dockctl.host.planning import Evaluator, PlannerOptions, load_mechanism, load_scenario, scale_time
from dockctl.host.planning.bound import time_optimal_bound
from dockctl.host.planning.plan import plan, seed_population, verify_point
from dockctl.host.planning.seeding import refined_seed

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def demo():
    sc = load_scenario(ROOT / "configs" / "scenarios" / "demo.yaml")
    mech = load_mechanism(ROOT / "configs" / "mechanism.yaml")
    return sc, mech, Evaluator(mech, sc.start_pose, sc.goal_pose, PlannerOptions())


def test_seeds_are_feasible_and_cover_the_time_axis(demo) -> None:
    _, _, ev = demo
    bound = time_optimal_bound(ev.start_joints, ev.goal_joints, ev.limits)
    X, n_evaluated = seed_population(ev, 40, np.random.default_rng(0), bound)
    F, G = ev.evaluate(X)
    assert len(X) >= 30 and np.all(G <= 0)
    assert n_evaluated == 40 + 10 * 8
    assert F[:, 0].min() < 1.2 * bound.T_bound_s and F[:, 0].max() > 10 * bound.T_bound_s


def test_verify_point_stretches_minimally(demo) -> None:
    _, _, ev = demo
    bound = time_optimal_bound(ev.start_joints, ev.goal_joints, ev.limits)
    x = seed_population(ev, 8, np.random.default_rng(1), bound)[0][-1]  # a tight profile seed
    fast = scale_time(ev.layout, x, 0.97)[0]  # now breaks a limit
    point = verify_point(ev, fast)
    assert point is not None and point.verification.ok
    assert point.verification.period_s <= 0.001
    assert 1.0 < point.time_scale < 1.0 / 0.97 * 1.01
    assert point.T_total_s == pytest.approx(fast[ev.layout.time_slice].sum() * point.time_scale)
    assert point.T_total_s >= bound.T_bound_s
    already = verify_point(ev, point.x)
    assert already.time_scale == 1.0


def test_plan_small_budget(demo) -> None:
    sc, mech, _ = demo
    r = plan(sc.start_pose, sc.goal_pose, mech, "ssa", population=12, iterations=3, seed=2)
    assert r.selected.verification.ok and r.min_time.verification.ok
    assert r.min_time.T_total_s <= r.selected.T_total_s
    assert r.ratio >= 1.0 and r.t_max_s == 450.0
    # the initial population, 6 seeds, 8 profile-fit candidates and the refined seed's own
    refine = refined_seed(Evaluator(mech, sc.start_pose, sc.goal_pose), r.bound)[1]
    assert r.n_eval == 12 * 4 + 6 + 1 * 8 + refine
    assert r.selected.jerk_max <= 9.0


def test_plan_rejects_bad_input(demo) -> None:
    sc, mech, _ = demo
    with pytest.raises(InputError, match="unknown algorithm"):
        plan(sc.start_pose, sc.goal_pose, mech, "pso")
    with pytest.raises(InputError, match="population"):
        plan(sc.start_pose, sc.goal_pose, mech, population=2)
    paper = load_scenario(ROOT / "configs" / "scenarios" / "paper.yaml")
    with pytest.raises(ReachError, match="J6 would need"):
        plan(paper.start_pose, paper.goal_pose, mech, population=8, iterations=1)
