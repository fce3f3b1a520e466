"""The paper's frame <-> ours: round trips, eq. 3's axis, the worked example, and Table 5."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dockctl.host.errors import ReachError
from dockctl.host.planning import load_mechanism, load_scenario
from dockctl.host.planning.paper_frame import Frame, ours_to_paper, paper_to_ours
from dockctl.host.planning.kinematics import (
    check_move_reachable,
    inverse,
    zero_support_points_mm,
)
from dockctl.host.planning.plan import plan

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
poses = arrays(np.float64, (7, 6), elements=st.floats(-80.0, 80.0, allow_nan=False))


@settings(max_examples=200, deadline=None)
@given(poses)
def test_round_trips(p) -> None:
    assert np.array_equal(ours_to_paper(paper_to_ours(p)), p)
    assert np.array_equal(paper_to_ours(ours_to_paper(p)), p)


def test_worked_example_paper_start_pose() -> None:
    """docs/kinematics.md: the paper's P_ini in our frame."""
    ours = paper_to_ours(np.array([500.19, 158.33, 1220.00, 1.91, 1.15, 2.3]))
    assert ours.tolist() == [158.33, 500.19, 1220.00, 1.91, -1.15, 2.3]


@settings(max_examples=100, deadline=None)
@given(st.floats(-30, 30), st.floats(-30, 30), st.floats(-30, 30),
       st.floats(-500, 500), st.floats(-500, 500), st.floats(0, 1500))
def test_support_points_follow_paper_eq3(a, b, g, p1, p2, p3) -> None:
    """Eq. 3: the centre is the support point minus L1·(sα cβ, cα cβ, sβ) in (P1, P2, P3); the
    converted pose puts our support points exactly there (compared in the paper's axes)."""
    mech = load_mechanism(CONFIGS / "mechanism-paper-model.yaml")
    paper_pose = np.array([p1, p2, p3, a, b, g])
    ours = paper_to_ours(paper_pose)
    q = zero_support_points_mm(mech) + inverse(mech, ours).reshape(2, 4)[:, :3]
    a_rad, b_rad = np.radians(a), np.radians(b)
    axis_paper = np.array([np.sin(a_rad) * np.cos(b_rad), np.cos(a_rad) * np.cos(b_rad),
                           np.sin(b_rad)])
    for q_i, x_i in zip(q, mech.support_x_mm):
        q_paper = q_i[[1, 0, 2]]
        np.testing.assert_allclose(q_paper, paper_pose[:3] + x_i * axis_paper, atol=1e-7)


# Table 5 (paper frame) on each mechanism: None = planned; a joint = refused naming it.
TABLE5 = {
    "mechanism.yaml": {1: "J6", 2: "J6", 3: "J6", 4: "J6", 5: "J6"},
    "mechanism-paper-model.yaml": {1: "J7", 2: None, 3: None, 4: None, 5: "J7"},
    "studies/mechanism-table4-paper-frame.yaml": {1: "J7", 2: "J3", 3: "J6", 4: "J7", 5: "J7"},
    "studies/mechanism-paper-model-at-target.yaml": {1: None, 2: None, 3: None, 4: None, 5: None},
}


@pytest.mark.parametrize("mechanism", sorted(TABLE5))
def test_table5_planned_or_refused_naming_the_joint(mechanism: str) -> None:
    mech = load_mechanism(CONFIGS / mechanism)
    for k, joint in TABLE5[mechanism].items():
        sc = load_scenario(CONFIGS / "scenarios" / f"table5-{k}.yaml")
        assert sc.frame is Frame.PAPER
        if joint is None:
            r = plan(sc.start_pose, sc.goal_pose, mech, population=8, iterations=2, seed=k)
            assert r.selected.verification.ok
        else:
            with pytest.raises(ReachError, match=rf"^{joint} would need "):
                check_move_reachable(mech, sc.start_pose.as_array(), sc.goal_pose.as_array())
            with pytest.raises(ReachError, match=rf"^{joint} would need "):
                plan(sc.start_pose, sc.goal_pose, mech, population=8, iterations=1)


def test_paper_model_zero_pose_is_tilted() -> None:
    """No level zero pose with ±100 mm lifts reaches β = 6.10°: L·sin 6.10° = 122.2 mm per lift."""
    mech = load_mechanism(CONFIGS / "mechanism-paper-model.yaml")
    assert mech.zero_pose.pitch_deg == pytest.approx(-3.625)  # the paper's +3.625° (pitch up)
    goal = load_scenario(CONFIGS / "scenarios" / "paper.yaml").goal_pose.as_array()
    level = goal.copy()
    level[3:] = 0.0
    # from a level pose to the goal the two lifts move apart by 2·L·sin 6.10° = 244.4 mm; a
    # change of centre height moves both alike, so no level zero pose leaves both within ±100
    lift = inverse(mech, goal)[[2, 6]] - inverse(mech, level)[[2, 6]]
    assert abs(lift[0] - lift[1]) == pytest.approx(2 * 1150 * np.sin(np.radians(6.10)), abs=1e-6)
    assert abs(lift[0] - lift[1]) > 2 * mech.joints[2].half_stroke
