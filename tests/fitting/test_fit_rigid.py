"""Rigid transforms and fits: the pose convention, known transforms, degenerate geometries."""

from __future__ import annotations

import numpy as np
import pytest

from dockctl.host.fitting import FitError, Transform, check_geometry, fit_rigid
from dockctl.host.planning import Pose, inverse, load_mechanism
from dockctl.host.planning.kinematics import zero_support_points_mm
from dockctl.virtual_axes.tracker import rotation_matrix, to_world

RNG = np.random.default_rng(7)
POSES = [np.concatenate([RNG.uniform(-3000, 3000, 3), RNG.uniform(-170, 170, 1),
                         RNG.uniform(-80, 80, 1), RNG.uniform(-170, 170, 1)]) for _ in range(50)]


@pytest.mark.parametrize("pose", POSES[:20])
def test_pose_round_trip(pose: np.ndarray) -> None:
    np.testing.assert_allclose(Transform.from_pose(pose).pose_array(), pose, atol=1e-9)


def test_compose_and_inverse_round_trip() -> None:
    a, b = Transform.from_pose(POSES[0]), Transform.from_pose(POSES[1])
    pts = RNG.uniform(-1000, 1000, (5, 3))
    np.testing.assert_allclose(a.compose(b).apply(pts), a.apply(b.apply(pts)), atol=1e-9)
    np.testing.assert_allclose(a.inverse().apply(a.apply(pts)), pts, atol=1e-9)


def test_convention_is_the_kinematics_one() -> None:
    """The support points of the IK are where the fit's transform puts (x_i, 0, 0)."""
    mech = load_mechanism()
    for pose in ([500.19, 158.33, 1220.0, 1.5, 1.15, 2.3], [455.4, 128.25, 1210.0, -3, 4, 7.9]):
        joints = inverse(mech, np.array(pose))
        support = zero_support_points_mm(mech) + joints[[0, 1, 2, 4, 5, 6]].reshape(2, 3)
        axis_points = np.array([[x, 0.0, 0.0] for x in mech.support_x_mm])
        np.testing.assert_allclose(Transform.from_pose(pose).apply(axis_points), support,
                                   atol=1e-9)


@pytest.mark.parametrize("pose", POSES)
def test_tracker_rotation_agrees_with_the_host(pose: np.ndarray) -> None:
    """virtual_axes has its own pose -> rotation: it must be the host's convention."""
    host = Transform.from_pose(pose)
    np.testing.assert_allclose(rotation_matrix(*pose[3:6]), host.rotation.as_matrix(),
                               atol=1e-12)
    pts = RNG.uniform(-1500, 1500, (4, 3))
    np.testing.assert_allclose(to_world(tuple(pose), pts), host.apply(pts), atol=1e-9)


def test_rotation_matches_the_documented_matrix() -> None:
    a, b, g = np.radians([20.0, -30.0, 50.0])
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    rz = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rx = np.array([[1, 0, 0], [0, cg, -sg], [0, sg, cg]])
    got = Transform.from_pose([0, 0, 0, 20.0, -30.0, 50.0]).rotation.as_matrix()
    np.testing.assert_allclose(got, rz @ ry @ rx, atol=1e-12)


def _cloud(n: int = 8) -> np.ndarray:
    return RNG.uniform(-1300, 1300, (n, 3))


@pytest.mark.parametrize("pose", POSES[:10])
def test_fit_recovers_a_known_transform_exactly(pose: np.ndarray) -> None:
    nominal = _cloud()
    truth = Transform.from_pose(pose)
    fitted = fit_rigid(nominal, truth.apply(nominal), np.ones(len(nominal)))
    np.testing.assert_allclose(fitted.pose_array(), pose, atol=1e-7)


def test_fit_with_noise_is_within_its_statistics() -> None:
    """15 µm noise on 8 points over ±1.3 m: errors stay within 5 sigma of the expected."""
    sigma_mm = 0.015
    pose = np.array([480.0, 140.0, 1215.0, 2.0, -1.0, 5.0])
    truth = Transform.from_pose(pose)
    errors = []
    for _ in range(200):
        nominal = _cloud()
        measured = truth.apply(nominal) + RNG.normal(0, sigma_mm, nominal.shape)
        errors.append(fit_rigid(nominal, measured, np.ones(8)).pose_array() - pose)
    rms = np.sqrt(np.mean(np.square(errors), axis=0))
    assert np.all(rms[:3] < 5 * sigma_mm / np.sqrt(8)), rms
    assert np.all(rms[:3] > 0.2 * sigma_mm / np.sqrt(8)), rms  # noise does reach the fit
    assert np.all(rms[3:] < 0.002), rms


def test_weights_discount_a_noisy_point() -> None:
    nominal = _cloud()
    truth = Transform.from_pose([0, 0, 0, 10, 5, -3])
    measured = truth.apply(nominal)
    measured[0] += [0.5, -0.5, 0.5]
    even = fit_rigid(nominal, measured, np.ones(8)).pose_array()
    weighted = fit_rigid(nominal, measured, np.array([1e-6] + [1.0] * 7)).pose_array()
    exact = truth.pose_array()
    assert np.abs(weighted - exact).max() < 1e-3 < np.abs(even - exact).max()


@pytest.mark.parametrize("points, words", [
    ([], "0 usable points, need at least 3"),
    ([[0, 0, 0], [100, 0, 0]], "2 usable points (P0, P1), need at least 3"),
    ([[0, 0, 0], [100, 0, 0], [300, 0, 0], [-250, 0, 0]], "are collinear"),
    ([[0, 0, 0], [1000, 0, 0], [2000, 5, 0], [-500, 0, 3]], "nearly collinear"),
    ([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], "coincident"),
])
def test_degenerate_geometry_refused(points, words: str) -> None:
    names = [f"P{i}" for i in range(len(points))]
    with pytest.raises(FitError) as err:
        check_geometry("moving points", names, np.array(points, dtype=float).reshape(-1, 3))
    assert words in str(err.value)
    assert str(err.value).startswith("moving points: ")


def test_a_ring_of_targets_is_accepted() -> None:
    angles = np.radians([30, 150, 210, 330])
    ring = np.stack([np.full(4, 1300.0), 215 * np.cos(angles), 215 * np.sin(angles)], axis=1)
    check_geometry("mating points", ["a", "b", "c", "d"], ring)
    check_geometry("three", ["a", "b", "c"], ring[:3])
    assert Pose.from_sequence(Transform.from_pose([1, 2, 3, 4, 5, 6]).pose_array()).x_mm == 1
