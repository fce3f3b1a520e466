"""The batched span-polynomial B-spline against scipy.interpolate.BSpline (values, 1st-3rd derivatives)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from dockctl.host.planning import bspline


def _reference(knots: np.ndarray, ctrl: np.ndarray, t: np.ndarray, k: int) -> np.ndarray:
    spline = BSpline(knots, ctrl, bspline.DEGREE)
    return spline.derivative(k)(t) if k else spline(t)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 9))
def test_span_grid_matches_scipy(seed: int, n_free: int) -> None:
    rng = np.random.default_rng(seed)
    n, n_spans = 4, n_free + 1
    inc = rng.uniform(0.05, 50.0, (n, n_spans))  # very uneven spans, each individual its own
    knots = bspline.clamped_knots(inc)
    ctrl = rng.normal(0, 100, (n, n_spans + 5, 3))
    coef, h = bspline.span_polynomials(knots, ctrl)
    sigma = tuple(np.linspace(0, 1, 6))
    ours = bspline.evaluate_on_span_grid(coef, h, sigma)
    for i in range(n):
        t = (knots[i, 5 : 5 + n_spans, None] + np.outer(h[i], sigma)).ravel()
        for k in range(4):
            ref = _reference(knots[i], ctrl[i], t, k)
            scale = np.abs(ref).max() + 1e-12
            assert np.abs(ours[k][i].reshape(-1, 3) - ref).max() <= 1e-9 * scale


def test_arbitrary_times_match_scipy() -> None:
    rng = np.random.default_rng(7)
    knots = bspline.clamped_knots(rng.uniform(1, 10, (1, 6)))[0]
    ctrl = rng.normal(0, 10, (11, 6))
    coef, _ = bspline.span_polynomials(knots[None], ctrl[None])
    t = np.concatenate([np.linspace(0, knots[-1], 777), knots[5:12]])
    ours = bspline.evaluate_at_times(coef[0], knots, t)
    for k in range(4):
        assert ours[k] == pytest.approx(_reference(knots, ctrl, t, k), rel=1e-9, abs=1e-9)


def test_clamped_ends_start_and_stop_at_rest() -> None:
    knots = bspline.clamped_knots(np.array([[2.0, 3.0, 4.0, 5.0, 6.0, 7.0]]))
    assert knots.shape == (1, 17)
    assert knots[0, :6].tolist() == [0.0] * 6 and knots[0, -6:].tolist() == [27.0] * 6
    ctrl = np.concatenate([np.zeros((3, 1)), np.arange(1, 6)[:, None], np.full((3, 1), 6.0)])
    coef, h = bspline.span_polynomials(knots, ctrl[None])
    ends = bspline.evaluate_on_span_grid(coef, h, (0.0, 1.0))
    assert ends[0][0, 0, 0, 0] == 0.0 and ends[0][0, -1, 1, 0] == pytest.approx(6.0)
    for k in (1, 2):  # triple end control points: zero velocity and acceleration at both ends
        assert ends[k][0, 0, 0, 0] == pytest.approx(0.0, abs=1e-12)
        assert ends[k][0, -1, 1, 0] == pytest.approx(0.0, abs=1e-12)
