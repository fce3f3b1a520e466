"""Average-optimal selection rule and the ruckig time-optimal bound."""

from __future__ import annotations

import numpy as np
import pytest

from dockctl.host.errors import ReachError
from dockctl.host.optimise import average_optimal_index, normalised_scores
from dockctl.host.planning.bound import joint_time_optimal_s, time_optimal_bound

LIMITS = np.array([[100.0] * 8, [20.0] * 8, [11.0] * 8, [9.0] * 8])


def test_selection_min_max_normalised_sum() -> None:
    F = np.array([[10.0, 5.0, 1.0], [20.0, 1.0, 1.0], [15.0, 2.0, 1.0], [40.0, 0.5, 1.0]])
    scores = normalised_scores(F)
    # (f - min) / (max - min) per column; the constant third column contributes 0
    expected = (F[:, 0] - 10) / 30 + (F[:, 1] - 0.5) / 4.5
    np.testing.assert_allclose(scores, expected)
    assert average_optimal_index(F) == 1
    assert average_optimal_index(F, weights=(1.0, 0.0, 0.0)) == 0
    assert average_optimal_index(F, weights=(0.0, 1.0, 0.0)) == 3


def test_selection_depends_on_the_front_extent() -> None:
    F = np.array([[30.0, 8.0, 1.0], [60.0, 2.0, 1.0], [120.0, 0.5, 1.0]])
    stretched = np.vstack([F, [[450.0, 0.1, 1.0]]])  # a far low-jerk end (t_max = 450 s)
    assert average_optimal_index(F) != average_optimal_index(stretched)


def test_selection_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="empty"):
        normalised_scores(np.empty((0, 3)))
    with pytest.raises(ValueError, match="weights"):
        normalised_scores(np.ones((2, 3)), weights=(1.0, 1.0))
    with pytest.raises(ValueError, match=">= 0"):
        normalised_scores(np.ones((2, 3)), weights=(1.0, -1.0, 1.0))


@pytest.mark.parametrize("distance_mm", [61.0, 80.0, 100.0, 200.0])
def test_bound_matches_closed_form(distance_mm: float) -> None:
    # docs/testing.md: with 20 mm/s, 11 mm/s², 9 mm/s³ a rest-to-rest move of d >= 61 mm takes
    # d/20 + 3.04 s
    duration, lo, hi = joint_time_optimal_s(distance_mm, 20.0, 11.0, 9.0)
    t_acc = 2 * 11.0 / 9.0 + (20.0 - 11.0**2 / 9.0) / 11.0  # 3.0404...
    assert duration == pytest.approx(distance_mm / 20.0 + t_acc, abs=1e-9)
    assert duration == pytest.approx(distance_mm / 20.0 + 3.04, abs=1e-3)
    assert lo == pytest.approx(0.0, abs=1e-9) and hi == pytest.approx(distance_mm, abs=1e-9)


def test_bound_takes_the_slowest_joint() -> None:
    start = np.zeros(8)
    goal = np.array([10.0, -80.0, 5.0, 1.0, 0.0, 30.0, 0.0, -2.0])
    bound = time_optimal_bound(start, goal, LIMITS)
    assert bound.slowest_joint == 1
    assert bound.T_bound_s == pytest.approx(80.0 / 20.0 + 3.0404, abs=1e-3)
    assert bound.per_joint_s[4] == 0.0
    assert all(t <= bound.T_bound_s for t in bound.per_joint_s)


def test_bound_refuses_a_move_out_of_stroke() -> None:
    goal = np.zeros(8)
    goal[6] = 121.9
    with pytest.raises(ReachError, match=r"J7 would need \+121.9 mm, stroke is ±100 mm"):
        time_optimal_bound(np.zeros(8), goal, LIMITS)
