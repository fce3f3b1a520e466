"""Fits of whole measurement files written by the virtual tracker."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dockctl.host.errors import ReachError
from dockctl.host.fitting import FitError, FitOptions, fit_measurement, load_measurement
from dockctl.host.fitting.fit import content_seed
from dockctl.host.fitting.rigid import pose_difference
from dockctl.host.planning import Pose
from fitting_helpers import (DEMO_MEASUREMENT, EXACT, FIXED_15UM, GOAL, MECHANISM, START,
                             fit_file, measure_file)


def test_noise_free_fit_is_exact(tmp_path: Path) -> None:
    """Without noise the fit returns the true pose and the goal the demo cell was built for."""
    fit = fit_file(measure_file(tmp_path))
    # the file rounds coordinates to 0.1 µm, the demo cell's mating pose too
    np.testing.assert_allclose(fit.current_pose.as_array(), START, atol=1e-4)
    np.testing.assert_allclose(fit.goal_pose.as_array(), GOAL, atol=1e-3)
    assert fit.moving.max_mm < 1e-3 and fit.mating.max_mm < 1e-3
    contact = fit.contact_pose.as_array()
    np.testing.assert_allclose(contact[3:], fit.goal_pose.as_array()[3:], atol=1e-12)
    step = contact[:3] - fit.goal_pose.as_array()[:3]
    np.testing.assert_allclose(step, 20.0 * np.array(fit.insertion_axis), atol=1e-9)
    # insertion -x: the segment travels along its own -x axis into the mating one
    u = Pose.from_sequence(GOAL)
    assert np.dot(fit.insertion_axis, [np.cos(np.radians(u.yaw_deg)), 0.0, 0.0]) < 0


def test_noisy_fit_within_its_sigma(tmp_path: Path) -> None:
    """The demo file (15 µm + 6 µm/m): truth within 4 sigma of every fitted component."""
    fit = fit_file(DEMO_MEASUREMENT, trials=200)
    for got, sigma, truth in ((fit.current_pose, fit.current_sigma, START),
                              (fit.goal_pose, fit.goal_sigma, GOAL)):
        err = np.abs(pose_difference(got.as_array(), np.array(truth)))
        assert np.all(err < 4 * np.array(sigma) + 1e-3), (err, sigma)
        assert np.all(np.array(sigma) > 0)


def test_monte_carlo_is_seeded(tmp_path: Path) -> None:
    m = load_measurement(DEMO_MEASUREMENT)
    a = fit_measurement(m, MECHANISM, FitOptions(trials=30, seed=3))
    b = fit_measurement(m, MECHANISM, FitOptions(trials=30, seed=3))
    c = fit_measurement(m, MECHANISM, FitOptions(trials=30, seed=4))
    assert a.goal_sigma == b.goal_sigma != c.goal_sigma


def test_monte_carlo_sigma_matches_the_spread(tmp_path: Path) -> None:
    """The 1 sigma predicts the spread of fits of independently noisy files (within 35 %)."""
    m0 = load_measurement(measure_file(tmp_path, FIXED_15UM, seed=0))
    sigma = np.array(fit_measurement(m0, MECHANISM, FitOptions(trials=200)).goal_sigma)
    goals = [fit_file(measure_file(tmp_path, FIXED_15UM, seed=s, name=f"{s}.yaml"))
             .goal_pose.as_array() for s in range(1, 61)]
    spread = np.std(pose_difference(np.array(goals), np.array(GOAL)), axis=0, ddof=1)
    np.testing.assert_allclose(sigma, spread, rtol=0.35)


@pytest.mark.parametrize("point, group", [("S3", "moving"), ("M6", "mating"),
                                          ("R2", "reference")])
def test_bumped_target_is_named(tmp_path: Path, point: str, group: str) -> None:
    config = replace(EXACT, bumped=(point, (0.0, 0.6, -0.5)))
    with pytest.raises(FitError) as err:
        fit_file(measure_file(tmp_path, config))
    assert f"{group} point {point} is 0.78" in str(err.value)  # |(0, 0.6, -0.5)| = 0.781
    assert "off the fit of the other points" in str(err.value)
    assert "tolerance 0.2 mm" in str(err.value)


def test_a_small_bump_passes_and_shows_in_the_residuals(tmp_path: Path) -> None:
    fit = fit_file(measure_file(tmp_path, replace(EXACT, bumped=("S5", (0.0, 0.0, 0.1)))))
    worst = max(fit.moving.residuals, key=lambda r: r.residual_mm)
    assert worst.name == "S5" and 0.05 < worst.residual_mm < 0.1


def test_unmeasured_points_are_left_out(tmp_path: Path) -> None:
    fit = fit_file(measure_file(tmp_path, replace(EXACT, missing=("S1", "S7"))))
    assert fit.moving.unused == ("S1", "S7") and len(fit.moving.residuals) == 6
    np.testing.assert_allclose(fit.current_pose.as_array(), START, atol=1e-4)


def test_too_few_usable_points(tmp_path: Path) -> None:
    missing = ("M1", "M2", "M3", "M5", "M6", "M7")
    with pytest.raises(FitError, match=r"mating points: 2 usable points \(M4, M8\), need at"):
        fit_file(measure_file(tmp_path, replace(EXACT, missing=missing)))


def test_collinear_targets_refused(tmp_path: Path) -> None:
    line = {f"S{i}": (-1300.0 + 370.0 * i, 215.0, 0.0) for i in range(1, 9)}
    with pytest.raises(FitError, match="moving points: the points S1, .* are collinear"):
        fit_file(measure_file(tmp_path, replace(EXACT, moving_points=line)))


def test_scale_error_of_the_instrument_is_refused(tmp_path: Path) -> None:
    """A uniform scale error is named with its ppm; one along a single axis is no similarity,
    and no single point's removal explains it."""
    with pytest.raises(FitError, match=r"reference points: the measured set is 1\.0003 times "
                       r"the size of the nominal one \(a scale error of \+300 ppm"):
        fit_file(measure_file(tmp_path, replace(EXACT, scale_error_ppm=(300.0,) * 3)))
    with pytest.raises(FitError, match="more than one point is off"):
        fit_file(measure_file(tmp_path, replace(EXACT, scale_error_ppm=(300.0, 0.0, 0.0))))
    fit = fit_file(measure_file(tmp_path, replace(EXACT, scale_error_ppm=(10.0, 10.0, 10.0))))
    assert 1e-3 < fit.moving.max_mm < 0.2


def test_frame_round_trips(tmp_path: Path) -> None:
    """The instrument frame given as a transform or fitted from reference points: same poses;
    the fitted frame is the configured one."""
    via_refs = fit_file(measure_file(tmp_path, EXACT, name="refs.yaml"))
    via_pose = fit_file(measure_file(tmp_path, replace(EXACT, write_reference_points=False),
                                     name="pose.yaml"))
    np.testing.assert_allclose(via_refs.instrument_pose, EXACT.instrument_pose, atol=1e-6)
    assert via_pose.reference is None and via_refs.reference is not None
    for a, b in ((via_refs.current_pose, via_pose.current_pose),
                 (via_refs.goal_pose, via_pose.goal_pose)):
        np.testing.assert_allclose(a.as_array(), b.as_array(), atol=1e-6)


def test_unreachable_goal_names_the_joint(tmp_path: Path) -> None:
    far = np.array(EXACT.mating_pose) - [150.0, 0, 0, 0, 0, 0]
    with pytest.raises(ReachError, match=r"J[15] would need .* \(fitted goal pose\)"):
        fit_file(measure_file(tmp_path, replace(EXACT, mating_pose=tuple(far))))


def test_unreachable_contact_names_the_joint(tmp_path: Path) -> None:
    # goal just inside the J1/J5 stroke, contact 20 mm further along -x beyond it
    near = np.array(EXACT.mating_pose) - [70.0, 0, 0, 0, 0, 0]
    with pytest.raises(ReachError, match=r"would need .* \(fitted contact pose\)"):
        fit_file(measure_file(tmp_path, replace(EXACT, mating_pose=tuple(near))))


def test_encoder_pose_cross_check(tmp_path: Path) -> None:
    path = measure_file(tmp_path)
    agree = Pose.from_sequence(np.array(START) + [0.1, 0, 0, 0, 0.01, 0])
    fit = fit_file(path, encoder_pose=agree)
    assert fit.encoder_difference_mm == pytest.approx(0.1, abs=1e-4)
    assert fit.encoder_difference_deg == pytest.approx(0.01, abs=1e-4)
    off = Pose.from_sequence(np.array(START) + [0, 0.8, 0, 0, 0, 0])
    with pytest.raises(FitError) as err:
        fit_file(path, encoder_pose=off)
    text = str(err.value)
    assert f"fitted current pose {fit.current_pose}" in text and f"encoder pose {off}" in text
    assert "0.800 mm" in text


def test_to_json_is_the_whole_result() -> None:
    fit = fit_file(DEMO_MEASUREMENT, trials=20)
    doc = json.loads(json.dumps(fit.to_json(), allow_nan=False))
    assert doc["goal_pose"]["x_mm"] == fit.goal_pose.x_mm
    assert doc["goal_sigma"]["roll_deg"] == fit.goal_sigma[5]
    assert [p["name"] for p in doc["moving"]["points"]] == [f"S{i}" for i in range(1, 9)]
    assert doc["reference"]["rms_mm"] == fit.reference.rms_mm
    assert doc["monte_carlo"] == {"trials": 20, "seed": content_seed(load_measurement(
        DEMO_MEASUREMENT)), "seed_from": "content"}
    assert [t["name"] for t in doc["detectability"]["targets"]][:2] == ["R1", "R2"]
    assert doc["moving"]["points"][0]["instrument_delta_mm"] is not None
    no_mc = fit_file(DEMO_MEASUREMENT, trials=0).to_json()
    assert set(no_mc["goal_sigma"].values()) == {None}


@pytest.mark.parametrize("pitch_deg", [90.0, -90.0, 89.5])
def test_an_instrument_pitched_ninety_degrees(tmp_path: Path, pitch_deg: float) -> None:
    """A camera looking along x has its frame pitched ±90°: fine for an instrument, given or
    fitted (only a segment pose is singular there)."""
    config = replace(EXACT, instrument_pose=(-800.0, -3600.0, 450.0, 75.0, pitch_deg, -0.5))
    for write_refs in (False, True):
        path = measure_file(tmp_path, replace(config, write_reference_points=write_refs))
        fit = fit_file(path)
        np.testing.assert_allclose(fit.current_pose.as_array(), START, atol=1e-4)
        json.dumps(fit.to_json(), allow_nan=False)
