"""Kinematics: round trips, Jacobian, the 1/cos β claim, and the paper scenario's reachability."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dockctl.host.errors import ReachError
from dockctl.host.planning import (
    Evaluator,
    Pose,
    check_reachable,
    condition_number,
    forward,
    inverse,
    inverse_jets,
    jacobian,
    travel_mm_deg,
)

pose_strategy = st.tuples(
    st.floats(350, 600),
    st.floats(50, 250),
    st.floats(1100, 1300),
    st.floats(-15, 15),
    st.floats(-15, 15),
    st.floats(-20, 20),
)


@settings(max_examples=200, deadline=None)
@given(pose_strategy)
def test_forward_inverse_round_trip(mech, paper_mech, pose) -> None:
    p = np.array(pose)
    lopsided = dataclasses.replace(mech, support_x_mm=(-900.0, 1400.0))
    for m in (mech, paper_mech, lopsided):
        fk = forward(m, inverse(m, p))
        assert fk.poses == pytest.approx(p, abs=1e-9)
        assert abs(fk.span_error_mm) < 1e-9 and fk.roll_mismatch_deg < 1e-12


def test_forward_reports_inconsistent_joints(mech) -> None:
    q = inverse(mech, np.array([478.0, 143.0, 1215.0, 0.0, 0.0, 0.0]))
    q[0] += 3.0  # stage 1 feed moved alone: support points 3 mm closer
    q[7] += 0.5
    fk = forward(mech, q)
    assert fk.span_error_mm == pytest.approx(-3.0)
    assert fk.roll_mismatch_deg == pytest.approx(0.5)


def test_zero_pose_is_all_zero(mech, paper_mech) -> None:
    for m in (mech, paper_mech):
        assert inverse(m, m.zero_pose.as_array()) == pytest.approx(np.zeros(8), abs=1e-12)


def test_vectorised_shapes(mech) -> None:
    rng = np.random.default_rng(0)
    p = rng.normal([478, 143, 1215, 0, 0, 0], [30, 30, 30, 3, 3, 3], size=(4, 5, 6))
    assert inverse(mech, p).shape == (4, 5, 8)
    assert jacobian(mech, p).shape == (4, 5, 8, 6)
    assert forward(mech, inverse(mech, p)).poses.shape == (4, 5, 6)
    assert inverse(mech, p)[2, 3] == pytest.approx(inverse(mech, p[2, 3]))


def test_jacobian_against_finite_differences(mech) -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        p = rng.normal([478, 143, 1215, 0, 0, 0], [50, 50, 50, 8, 8, 8])
        jac = jacobian(mech, p)
        fd = np.empty((8, 6))
        for c in range(6):
            step = 1e-3
            e = np.zeros(6)
            e[c] = step
            fd[:, c] = (inverse(mech, p + e) - inverse(mech, p - e)) / (2 * step)
        assert jac == pytest.approx(fd, rel=1e-6, abs=1e-7)


def test_condition_number_is_one_over_cos_beta(mech, paper_mech, paper) -> None:
    rng = np.random.default_rng(2)
    p = rng.normal([478, 143, 1215, 0, 0, 0], [50, 50, 50, 10, 10, 10], size=(200, 6))
    for m in (mech, paper_mech):
        assert condition_number(m, p) == pytest.approx(1 / np.cos(np.radians(p[:, 4])), rel=1e-12)
    # on the paper's move (the paper's β 1.15° -> 6.10°) the index barely moves
    ends = np.stack([paper.start_pose.as_array(), paper.goal_pose.as_array()])
    kappa = condition_number(mech, ends)
    assert 1.0 < kappa[0] < 1.0003 and 1.005 < kappa[1] < 1.006


def test_paper_scenario_needs_109_mm_of_lift(mech, paper) -> None:
    travel = travel_mm_deg(mech, paper.start_pose.as_array(), paper.goal_pose.as_array())
    # in our frame the paper's pitch-up is pitch < 0, so J3 (stage 1) drops: more than a full
    # ±50 mm stroke
    assert travel[2] == pytest.approx(-109.12, abs=0.01)
    assert travel[6] == pytest.approx(89.12, abs=0.01)
    # every sign reading of the two pitch angles still needs > 100 mm on one lift joint
    for sb0 in (1, -1):
        for sb1 in (1, -1):
            s = paper.start_pose.as_array()
            g = paper.goal_pose.as_array()
            s[4] *= sb0
            g[4] *= sb1
            t = travel_mm_deg(mech, s, g)
            assert max(abs(t[2]), abs(t[6])) > 100.0


def test_paper_scenario_refused_naming_joint(mech, paper) -> None:
    with pytest.raises(ReachError) as info:
        Evaluator(mech, paper.start_pose, paper.goal_pose)
    # the default platform's zero pose sits at the paper's printed numbers read in our frame
    # (x 478 along, y 143 lateral), ~350 mm from the paper-frame scenario laterally
    assert str(info.value) == "J6 would need +395.5 mm, stroke is ±50 mm (start pose)"
    with pytest.raises(ReachError, match=r"^J6 would need \+318\.6 mm, stroke is ±50 mm"):
        check_reachable(mech, paper.goal_pose.as_array())


def test_paper_scenario_reachable_on_paper_model(paper_mech, paper) -> None:
    Evaluator(paper_mech, paper.start_pose, paper.goal_pose)


def test_demo_reachable_with_margin(mech, demo) -> None:
    q = check_reachable(mech, np.stack([demo.start_pose.as_array(), demo.goal_pose.as_array()]))
    assert np.all(np.abs(q) / mech.limits_array()[0] < 0.95)


def test_roll_stroke_message_in_degrees(mech) -> None:
    with pytest.raises(ReachError, match=r"^J4 would need \+12\.0 deg, stroke is ±10 deg$"):
        check_reachable(mech, np.array([478.0, 143.0, 1215.0, 0.0, 0.0, 12.0]))


def test_inverse_jets_match_finite_differences(mech) -> None:
    # a smooth pose path p(t) with known derivatives (polynomial), pushed through the IK
    t = np.linspace(0.0, 10.0, 41)
    c = np.array(
        [
            [478, 143, 1215, 0.5, -1.0, 2.0],
            [3, -2, 1, 0.4, 0.6, -0.3],
            [-0.2, 0.1, 0.05, -0.03, 0.02, 0.01],
            [0.004, -0.003, 0.002, 0.001, -0.001, 0.0005],
        ]
    )

    def path(tt: np.ndarray, k: int) -> np.ndarray:
        out = np.zeros(tt.shape + (6,))
        for n in range(k, 4):
            coef = np.prod(np.arange(n, n - k, -1)) if k else 1
            out += coef * c[n] * tt[..., None] ** (n - k)
        return out

    jets = inverse_jets(mech, tuple(path(t, k) for k in range(4)))
    assert jets[0] == pytest.approx(inverse(mech, path(t, 0)), abs=1e-12)
    h = 1e-3
    for k in range(1, 4):
        fd = (
            inverse_jets(mech, tuple(path(t + h, j) for j in range(4)))[k - 1]
            - inverse_jets(mech, tuple(path(t - h, j) for j in range(4)))[k - 1]
        ) / (2 * h)
        assert jets[k] == pytest.approx(fd, rel=1e-5, abs=1e-7)


def test_pose_rejects_nan() -> None:
    from dockctl.host.errors import InputError

    with pytest.raises(InputError, match="finite"):
        Pose(1, 2, 3, 4, float("nan"), 6)
    with pytest.raises(InputError, match="6 numbers"):
        Pose.from_sequence([1, 2, 3])


def test_packed_jets_equal_general_jets(paper_mech) -> None:
    from dockctl.host.planning.kinematics import joint_jets_packed

    rng = np.random.default_rng(11)
    base = np.array([478, 143, 1215, 1.0, 3.0, 5.0])
    jets = [base + rng.normal(0, 5, (7, 3, 6))] + [rng.normal(0, 1, (7, 3, 6)) for _ in range(3)]
    general = inverse_jets(paper_mech, tuple(jets))
    packed = joint_jets_packed(paper_mech, [np.moveaxis(j, -1, 0) for j in jets])
    for k in range(4):
        assert np.moveaxis(packed[k], 0, -1) == pytest.approx(
            general[k][..., :7], rel=1e-12, abs=1e-12
        )
        assert general[k][..., 7] == pytest.approx(general[k][..., 3])
