"""The refined seed with the dock's layout: within 1.03 x the time-optimal bound, verified."""

from __future__ import annotations

from pathlib import Path

import pytest

from dockctl.host.errors import InputError
from dockctl.host.executor.requests import check_time_bound
from dockctl.host.planning import Evaluator, PlannerOptions, Pose, load_mechanism
from dockctl.host.planning.bound import time_optimal_bound
from dockctl.host.planning.pace import DOCK_FREE_POINTS
from dockctl.host.planning.seeding import refined_seed
from dockctl.host.planning.verified import verify_point

ROOT = Path(__file__).resolve().parents[2]
ZERO = (478.0, 143.0, 1215.0, 0.0, 0.0, 0.0)


def _offset(d: tuple[float, ...]) -> Pose:
    return Pose.from_sequence([z + v for z, v in zip(ZERO, d, strict=True)])


@pytest.mark.parametrize("start, goal", [
    ((-95, 0, 0, 0, 0, 0), (95, 0, 0, 0, 0, 0)),  # 190 mm of feed: a long cruise at 20 mm/s
    ((0, 0, 0, 0, 0, 0), (0.5, 0, 0, 0, 0, 0)),  # 0.5 mm: jerk-limited throughout
], ids=["x190", "x0.5"])
def test_refined_seed_is_within_1_03_of_the_bound_with_the_dock_layout(start, goal) -> None:
    mech = load_mechanism(ROOT / "configs" / "mechanism.yaml")
    ev = Evaluator(mech, _offset(start), _offset(goal),
                   PlannerOptions(t_max_s=100.0, n_free=DOCK_FREE_POINTS))
    bound = time_optimal_bound(ev.start_joints, ev.goal_joints, ev.limits)
    x, _ = refined_seed(ev, bound)
    point = verify_point(ev, x, allow_faster=True)  # the 1 ms check every plan gets
    assert point is not None and point.verification.ok
    assert point.verification.ratios[1:].max() <= 1.0
    assert 1.0 <= point.T_total_s / bound.T_bound_s <= 1.03


def test_the_dock_time_bound_check_counts_the_dock_spans() -> None:
    spans = DOCK_FREE_POINTS + 1
    with pytest.raises(InputError, match=f"its {spans} spans"):
        check_time_bound(0.01 * spans)
