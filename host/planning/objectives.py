"""The three objectives, from joint and pose samples along a trajectory.

- f1 ``T_total_s``: total time ΣΔt, s.
- f2 ``jerk_max``: max over all eight joints and all samples of |jerk_j| · (J_ref / Jlim_j),
  with J_ref the jerk limit of J1 (mm/s³). Linear joints enter in mm/s³ scaled by their limit
  ratio (1 by default); the roll joints J4/J8 enter in proportion to their own deg/s³ limit. With
  the shipped limits (9 mm/s³ and 9 deg/s³) this is simply the largest jerk number of any joint
  in its own unit, and f2 <= J_ref exactly when every jerk limit holds.
- f3 (default) ``stroke_usage``: time-weighted mean over the trajectory of
  max_j |q_j(t)| / half_stroke_j, dimensionless in [0, 1] for a reachable trajectory: how close,
  on average over time, the worst joint is to the end of its stroke. Alternative
  ``n_act_jacobian``: time mean of the scaled IK Jacobian's condition number, which equals
  1/cos(pitch) for this mechanism (the paper's 1/cos β: cos β = cos(−pitch), docs/planner.md
  explains why it is not the default).
"""

from __future__ import annotations

import enum

import numpy as np
from dockctl.host.planning.kinematics import DEG


class Difficulty(enum.Enum):
    """Which third objective to use."""

    STROKE_USAGE = "stroke_usage"
    N_ACT_JACOBIAN = "n_act_jacobian"


OBJECTIVE_NAMES = ("T_total_s", "jerk_max", "n_act")
"""Column names of F (plan.json keys); ``n_act`` holds whichever Difficulty is selected."""


def jerk_max(jerk_abs_max: np.ndarray, jerk_limits: np.ndarray) -> np.ndarray:
    """f2 from per-joint maxima.

    Args:
        jerk_abs_max: (..., 8) max |jerk| per joint (mm/s³, J4/J8 deg/s³).
        jerk_limits: (8,) jerk limits in the same units.

    Returns:
        (...,) f2 in mm/s³ (J_ref = jerk_limits[0]).
    """
    return np.max(jerk_abs_max / jerk_limits, axis=-1) * jerk_limits[0]


def stroke_usage(
    abs_joints: np.ndarray, half_strokes: np.ndarray, weights: np.ndarray
) -> np.ndarray:
    """f3 default: time-weighted mean of the worst joint's stroke fraction.

    Args:
        abs_joints: (J, P, N) |joint| samples (mm, deg): J joints, P samples, N individuals.
        half_strokes: (J,) half strokes (mm, deg).
        weights: (P, N) quadrature weights, each column summing to 1.

    Returns:
        (N,) dimensionless.
    """
    usage = (abs_joints / half_strokes[:, None, None]).max(axis=0)
    return (usage * weights).sum(axis=0)


def n_act_jacobian(pitch_deg: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Paper-style difficulty: time mean of cond(scaled IK Jacobian) = 1/cos(pitch).

    Args:
        pitch_deg: (P, N) pitch samples, deg.
        weights: (P, N) quadrature weights, each column summing to 1.

    Returns:
        (N,) >= 1; 1 means an isotropic Jacobian.
    """
    return (weights / np.cos(pitch_deg * DEG)).sum(axis=0)
