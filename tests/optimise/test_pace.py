"""The dock's default rule (margins): the fastest shape timed to shares of every limit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dockctl.host.errors import InputError
from dockctl.host.planning import Evaluator, PlannerOptions, load_mechanism, load_scenario
from dockctl.host.planning.bound import time_optimal_bound
from dockctl.host.planning.constraints import fit_to_limits, verify
from dockctl.host.planning.pace import Margins, margin_durations, margins_point
from dockctl.host.planning.plan import plan
from dockctl.host.planning.seeding import profile_shapes
from dockctl.host.planning.trajectory import scale_time
from dockctl.host.planning.verified import LazyVerifier

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def demo():
    sc = load_scenario(ROOT / "configs" / "scenarios" / "demo.yaml")
    mech = load_mechanism(ROOT / "configs" / "mechanism.yaml")
    return sc, mech, Evaluator(mech, sc.start_pose, sc.goal_pose, PlannerOptions(t_max_s=100))


def test_margin_durations_on_a_synthetic_front() -> None:
    # row 0: fastest at the limits, but tight on jerk: 9 s · cbrt(1/0.8) = 9.695 s at the margins
    # row 1: 9.5 s, tight on velocity only (v at 100 % is allowed): stays 9.5 s -> the answer
    # row 2: slack everywhere, velocity binds first: 12 s · max(0.7, sqrt(0.3/0.9),
    #        cbrt(0.2/0.8)) = 12 · 0.7 = 8.4 s once sped up -> the answer
    # row 3: breaks a stroke: never
    T = np.array([9.0, 9.5, 12.0, 5.0])
    ratios = np.array([[0.5, 0.9, 0.95, 1.0],
                       [0.5, 1.0, 0.5, 0.5],
                       [0.5, 0.7, 0.3, 0.2],
                       [1.2, 0.1, 0.1, 0.1]])
    got = margin_durations(T, ratios, Margins())
    np.testing.assert_allclose(got[:3], [9.0 * (1 / 0.8) ** (1 / 3), 9.5, 8.4], rtol=1e-12)
    assert got[3] == np.inf
    assert int(np.argmin(got)) == 2
    # without row 2 the rule takes row 1 where "fastest at the limits" takes row 0
    assert int(np.argmin(got[:2])) == 1 and int(np.argmin(T[:2])) == 0
    # stricter margins on velocity move the answer back to row 0
    strict = margin_durations(T[:2], ratios[:2], Margins(velocity=0.8))
    np.testing.assert_allclose(strict, [9.0 * max(0.9 / 0.8, (1 / 0.8) ** (1 / 3)), 9.5 / 0.8])
    assert int(np.argmin(strict)) == 0


def test_margins_refuse_bad_fractions() -> None:
    for bad in (0.0, -0.1, 1.01, float("nan")):
        with pytest.raises(InputError, match="margin jerk"):
            Margins(jerk=bad)


def test_time_scaling_to_the_margins_keeps_the_verified_limits(demo) -> None:
    _, _, ev = demo
    bound = time_optimal_bound(ev.start_joints, ev.goal_joints, ev.limits)
    x = profile_shapes(ev, bound, 1, np.random.default_rng(0))[0]
    traj, check, k = fit_to_limits(ev.decode(x), allow_faster=True, fractions=(1.0, 0.9, 0.8))
    share = np.array([0.9, 0.8])
    assert check.ok and np.all(check.ratios[2:] <= share)
    assert np.max(check.ratios[1:] / np.array([1.0, 0.9, 0.8])) > 1.0 - 1e-4  # one is active
    again = verify(traj, 0.0005)  # a finer grid than the fit's own
    assert np.all(again.ratios[2:] <= share * (1 + 1e-6))
    np.testing.assert_allclose(again.abs_max[0], check.abs_max[0], rtol=1e-9)  # same path


def test_margins_point_ignores_how_the_rows_are_timed(demo) -> None:
    _, _, ev = demo
    bound = time_optimal_bound(ev.start_joints, ev.goal_joints, ev.limits)
    P = profile_shapes(ev, bound, 6, np.random.default_rng(3))
    stretched = scale_time(ev.layout, P, np.linspace(1.0, 4.0, len(P)))
    F, _ = ev.evaluate(P)
    a = margins_point(LazyVerifier(ev, P, F), Margins())
    b = margins_point(LazyVerifier(ev, stretched, ev.evaluate(stretched)[0]), Margins())
    assert a[0] == b[0]
    assert a[1].T_total_s == pytest.approx(b[1].T_total_s, rel=1e-4)
    ratios = a[1].verification.ratios
    assert ratios[2] <= 0.9 and ratios[3] <= 0.8 and a[1].verification.ok


def test_margins_point_checks_a_shape_the_archive_lost(demo) -> None:
    _, _, ev = demo
    bound = time_optimal_bound(ev.start_joints, ev.goal_joints, ev.limits)
    P = profile_shapes(ev, bound, 6, np.random.default_rng(3))
    F, _ = ev.evaluate(P)
    row, best = margins_point(LazyVerifier(ev, P, F), Margins())
    rest = np.delete(P, row, axis=0)
    lost = LazyVerifier(ev, rest, np.delete(F, row, axis=0))
    without = margins_point(lost, Margins())[1]
    assert without.T_total_s > best.T_total_s  # the others are slower at the margins
    source, again = margins_point(lost, Margins(), always=P[row])
    assert source == -1 and again.T_total_s == pytest.approx(best.T_total_s, rel=1e-9)
    kept = margins_point(LazyVerifier(ev, P, F), Margins(), always=P[row])
    assert kept[0] == row and kept[1].T_total_s == pytest.approx(best.T_total_s, rel=1e-9)


def test_default_dock_time_is_the_same_over_seeds(demo) -> None:
    sc, mech, _ = demo
    times = []
    for seed in (0, 1, 2):
        r = plan(sc.start_pose, sc.goal_pose, mech, "lcssa", population=12, iterations=3,
                 seed=seed, options=PlannerOptions(t_max_s=100), select="margins")
        assert r.selected_index == len(r.pareto_F) - 1 and r.verified[r.selected_index]
        assert r.selected.verification.ok
        assert r.selected.verification.ratios[3] <= 0.8
        assert r.selected.verification.ratios[2] <= 0.9
        assert r.ratio < 1.3
        times.append(r.selected.T_total_s)
    assert (max(times) - min(times)) / min(times) <= 0.02
