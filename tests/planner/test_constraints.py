"""The fine-grid verifier catches each kind of limit violation; time scaling is exact."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dockctl.host.errors import InputError, PlanningError, ReachError
from dockctl.host.planning import (
    Evaluator,
    Trajectory,
    fit_to_limits,
    scaled,
    time_scale_factor,
    verify,
)

KINDS = ("position", "velocity", "accel", "jerk")
FIELDS = ("half_stroke", "max_velocity", "max_accel", "max_jerk")


@pytest.fixture(scope="module")
def ev(paper_mech, paper):
    return Evaluator(paper_mech, paper.start_pose, paper.goal_pose)


@pytest.fixture(scope="module")
def traj(ev):
    """A feasible trajectory: the paper's shape, slow enough."""
    x = np.concatenate([np.full(36, 0.5), [8.0, 6, 6, 6, 6, 8]])
    t = ev.decode(x)
    assert verify(t).ok
    return t


def _tighten(mech, joint: int, order: int, value: float):
    joints = list(mech.joints)
    joints[joint] = dataclasses.replace(joints[joint], **{FIELDS[order]: value})
    return dataclasses.replace(mech, joints=tuple(joints))


@pytest.mark.parametrize("order", range(4))
def test_each_limit_violation_is_caught(traj, order: int) -> None:
    report = verify(traj)
    worst = report.checks[order]
    j = traj.mechanism.joints.index(next(s for s in traj.mechanism.joints if s.name == worst.joint))
    tight = _tighten(traj.mechanism, j, order, 0.9 * worst.worst_abs)
    bad = dataclasses.replace(traj, mechanism=tight)
    report = verify(bad)
    assert [c.kind for c in report.violations()] == [KINDS[order]]
    assert report.violations()[0].joint == worst.joint
    assert report.violations()[0].ratio == pytest.approx(1 / 0.9, rel=1e-9)
    expected = ReachError if order == 0 else PlanningError
    with pytest.raises(expected, match=worst.joint):
        report.raise_if_violated()


def test_position_overshoot_in_the_middle_is_caught(traj) -> None:
    ctrl = traj.control_mm_deg.copy()
    ctrl[5, 2] += 400.0  # lift the middle control point: both lift joints overshoot mid-move
    bad = Trajectory(traj.mechanism, ctrl, traj.knots_s)
    report = verify(bad)
    pos = report.checks[0]
    assert not pos.ok and pos.joint in ("J3", "J7")
    assert 0.0 < pos.time_s < bad.duration_s
    assert abs(pos.worst_value) == pos.worst_abs and pos.worst_value > 0
    with pytest.raises(
        ReachError, match=rf"^{pos.joint} would need \+\d+\.\d mm, stroke is ±100 mm \(at t="
    ):
        report.raise_if_violated()
    with pytest.raises(ReachError):
        fit_to_limits(bad)  # no time scaling fixes a stroke


def test_evaluator_constraints_flag_the_same_kinds(ev, traj, paper_mech, paper) -> None:
    x = np.concatenate([np.full(36, 0.5), [8.0, 6, 6, 6, 6, 8]])
    fine = verify(traj).ratios
    full = ev.evaluate_full(x[None])
    # the coarse grid may only miss a little of each maximum
    assert np.all(full.ratios[0] <= fine + 1e-12) and np.all(full.ratios[0] >= 0.97 * fine)
    assert np.all(full.G[0, :4] < 0)
    fast = x.copy()
    fast[-6:] /= 4.0
    G = ev.evaluate(fast[None])[1][0]
    assert G[1] > 0 or G[2] > 0 or G[3] > 0


def test_time_scaling_is_exact(traj) -> None:
    r = verify(traj).ratios
    for k in (0.5, 2.0, 3.7):
        r2 = verify(scaled(traj, k)).ratios
        expected = r / np.array([1.0, k, k**2, k**3])
        assert r2 == pytest.approx(expected, rel=2e-3)
    k = time_scale_factor(r, allow_faster=True)
    assert k < 1
    assert time_scale_factor(r) == 1.0
    assert time_scale_factor(np.array([[1.5, 0.1, 0.1, 0.1]]))[0] == np.inf


def test_fit_to_limits_is_tight_and_verified(traj) -> None:
    fast, report, k = fit_to_limits(traj, allow_faster=True)
    assert report.ok and k < 1
    assert fast.duration_s == pytest.approx(traj.duration_s * k)
    assert max(report.ratios[1:]) == pytest.approx(1.0, abs=2e-5)
    assert max(report.ratios[1:]) <= 1.0 / (1.0 + 1e-5)
    slow = scaled(traj, 0.3)
    assert not verify(slow).ok
    _fixed, report, k = fit_to_limits(slow)
    assert report.ok and k > 1 and max(report.ratios[1:]) == pytest.approx(1.0, abs=2e-5)


def test_verify_rejects_coarse_grid(traj) -> None:
    with pytest.raises(InputError):
        verify(traj, period_s=0.002)


def test_chunked_verification_is_identical(traj) -> None:
    whole = verify(traj)
    chunked = verify(traj, chunk=997)
    assert np.array_equal(whole.abs_max, chunked.abs_max)
    assert [c.time_s for c in whole.checks] == [c.time_s for c in chunked.checks]
    assert whole.n_samples == round(traj.duration_s / 0.001) + 1


def test_a_move_that_does_not_move(paper_mech, paper) -> None:
    ev = Evaluator(paper_mech, paper.start_pose, paper.start_pose)
    x = np.concatenate([np.full(36, 0.5), [1.0] * 6])
    full = ev.evaluate_full(x[None])
    assert np.all(full.ratios[0, 1:] < 1e-9) and np.all(full.G[0, :4] < 0)
    assert time_scale_factor(full.ratios, allow_faster=True)[0] == 1.0
    _traj, report, k = fit_to_limits(ev.decode(x), allow_faster=True)
    assert report.ok and k == 1.0
