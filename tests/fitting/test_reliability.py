"""Each target's minimal detectable bias (Baarda) and its effect on the goal; the residuals in
both frames; the Monte Carlo seed from the file's content."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from fitting_helpers import DEMO_MEASUREMENT, EXACT, MECHANISM, START, measure_file
from scipy import stats

from dockctl.host.fitting import FitOptions, fit_measurement, load_measurement
from dockctl.host.fitting.fit import content_seed
from dockctl.host.fitting.reliability import ALPHA, POWER, delta0, redundancy_numbers
from dockctl.host.fitting.rigid import Transform

TRACKER = DEMO_MEASUREMENT.with_name("demo-tracker.yaml")


def test_delta0_is_baardas_4_13() -> None:
    assert (ALPHA, POWER) == (0.001, 0.8)
    assert delta0() == pytest.approx(4.1321, abs=1e-4)
    assert delta0() == pytest.approx(stats.norm.isf(ALPHA / 2) + stats.norm.ppf(POWER))


def test_redundancy_numbers_sum_to_the_degrees_of_freedom() -> None:
    m = load_measurement(DEMO_MEASUREMENT)
    for points in (m.reference_points, m.mating_points, m.moving_points):
        measured = np.array([p.measured_mm for p in points])
        r = redundancy_numbers(measured, m.accuracy.sigma_mm(measured))
        assert r.sum() == pytest.approx(3 * len(points) - 6, abs=1e-9)
        assert np.all((r > 0) & (r < 1))


@pytest.mark.parametrize(("attr", "index"), [("reference_points", 1), ("mating_points", 2)])
def test_a_bump_of_the_mdb_gives_a_standardised_residual_of_delta0(tmp_path, attr: str,
                                                                    index: int) -> None:
    """On exact data, a bias of MDB_j on coordinate j leaves the residual r_j · MDB_j there
    (instrument frame): its standardised value r_j·MDB_j / (σ_j·sqrt(r_j)) is δ0."""
    m = load_measurement(measure_file(tmp_path, EXACT))
    fit0 = fit_measurement(m, MECHANISM, FitOptions(trials=0))
    group = attr.split("_")[0]
    target = next(d for d in fit0.detectability if d.group == group
                  and d.name == getattr(m, attr)[index].name)
    points = getattr(m, attr)
    measured = np.array([p.measured_mm for p in points])
    sigma = m.accuracy.sigma_mm(measured)
    r = redundancy_numbers(measured, sigma)[index]
    j = int(np.argmax(delta0() * sigma[index] / np.sqrt(r)))
    mdb = delta0() * sigma[index] / np.sqrt(r[j])
    assert mdb == pytest.approx(target.mdb_mm)
    bumped = list(measured[index])
    bumped[j] += mdb
    m2 = replace(m, **{attr: points[:index] + (replace(points[index],
                                                       measured_mm=tuple(bumped)),)
                       + points[index + 1:]})
    fit = fit_measurement(m2, MECHANISM, FitOptions(trials=0, residual_tolerance_mm=10.0))
    g = getattr(fit, group)
    res = next(x for x in g.residuals if x.name == points[index].name)
    w = res.instrument_delta_mm[j] / (sigma[index] * np.sqrt(r[j]))
    assert w == pytest.approx(delta0(), rel=1e-3)
    shift = np.linalg.norm(fit.goal_pose.as_array()[:3] - fit0.goal_pose.as_array()[:3])
    assert shift <= target.goal_shift_mm * (1 + 1e-4)  # σ moves with the bumped point


def test_moving_targets_do_not_move_the_goal_and_the_warning_flags() -> None:
    fit = fit_measurement(load_measurement(DEMO_MEASUREMENT), MECHANISM, FitOptions(trials=0))
    assert len(fit.detectability) == 21
    moving = [d for d in fit.detectability if d.group == "moving"]
    assert all(d.goal_shift_mm < 1e-9 and not d.exceeds_tolerance for d in moving)
    for d in fit.detectability:
        assert d.exceeds_tolerance == (d.goal_shift_mm > 0.05 or d.goal_shift_deg > 0.01)
    assert any(d.exceeds_tolerance for d in fit.detectability)


def test_residuals_in_the_instrument_and_group_frames() -> None:
    fit = fit_measurement(load_measurement(DEMO_MEASUREMENT), MECHANISM, FitOptions(trials=0))
    instrument = Transform.from_pose(fit.instrument_pose)
    moving = Transform.from_pose(fit.moving.pose)
    for res in fit.moving.residuals:
        world = np.array(res.delta_mm)
        np.testing.assert_allclose(instrument.rotation.apply(res.instrument_delta_mm), world,
                                   atol=1e-9)
        np.testing.assert_allclose(moving.rotation.apply(res.group_delta_mm), world, atol=1e-9)
        assert np.linalg.norm(res.group_delta_mm) == pytest.approx(res.residual_mm)
    for res in fit.reference.residuals:
        assert res.group_delta_mm == res.delta_mm  # the reference points' own frame: world


def test_the_seed_comes_from_the_content(tmp_path) -> None:
    demo, tracker = load_measurement(DEMO_MEASUREMENT), load_measurement(TRACKER)
    assert content_seed(demo) == content_seed(tracker)  # the same points, another file
    a = fit_measurement(demo, MECHANISM, FitOptions(trials=20))
    b = fit_measurement(tracker, MECHANISM, FitOptions(trials=20))
    assert a.seed == b.seed and a.goal_sigma == b.goal_sigma and a.seed_from_content
    other = load_measurement(measure_file(tmp_path, EXACT, pose=START, seed=3))
    assert content_seed(other) != content_seed(demo)
    given = fit_measurement(demo, MECHANISM, FitOptions(trials=20, seed=7))
    assert given.seed == 7 and not given.seed_from_content and given.goal_sigma != a.goal_sigma
