"""The paper's pose frame and ours: one mapping, both directions (docs/kinematics.md).

Here alone α, β, γ are the paper's angles; ours are yaw, pitch, roll (``yaw_deg`` … of
:data:`~dockctl.host.planning.pose.POSE_FIELDS`). The paper (Liu et al. 2024, eq. 3) writes the
segment centre as

    P1 = d2 − L1·sα·cβ          (d2: the lateral joint)
    P2 = d1 + h0 − L1·cα·cβ     (d1: the feed joint, along the segment)
    P3 = d3 + g1 + g2 + g3 + g4 − L1·sβ   (d3: the lift)

so its first coordinate is lateral, its second along the segment, its third up, and the segment
axis (from the centre towards a support point, eqs. 5–6: q_i = R r_i + T) points along
``(sα cβ, cα cβ, sβ)`` in (P1, P2, P3). Ours: x along the segment, y lateral, z up, axis
``u = (cos yaw cos pitch, sin yaw cos pitch, −sin pitch)``. Equating the two axis directions
component by component:

    x = P2,   y = P1,   z = P3,   yaw = α,   pitch = −β,   roll = γ

Yaw keeps its sign (both tilt the axis towards +lateral for α > 0); pitch changes sign (in the
paper β > 0 raises the axis, in ours a right-handed turn about +y lowers +x). Roll is what the
roll tables J4/J8 read in both: the paper's eqs. 3 and 5–6 do not fix a sense for it beyond
that (its printed rotation matrix is garbled: rows of Ry·Rx·Rz permuted, det −1), so it is kept.

The mapping swaps two coordinates and negates one angle: it is its own inverse.
"""

from __future__ import annotations

from enum import Enum

import numpy as np
from dockctl.host.errors import InputError
from dockctl.host.planning.pose import Pose


class Frame(Enum):
    """Which axes and angle signs a file's poses are written in."""

    OURS = "ours"
    PAPER = "paper"


_PERMUTATION = np.array([1, 0, 2, 3, 4, 5])
_SIGNS = np.array([1.0, 1.0, 1.0, 1.0, -1.0, 1.0])


def paper_to_ours(values: np.ndarray) -> np.ndarray:
    """Pose array(s) (..., 6) in the paper's frame -> ours (mm, deg)."""
    v = np.asarray(values, dtype=float)
    return v[..., _PERMUTATION] * _SIGNS


def ours_to_paper(values: np.ndarray) -> np.ndarray:
    """Pose array(s) (..., 6) in our frame -> the paper's (mm, deg)."""
    v = np.asarray(values, dtype=float)
    return (v * _SIGNS)[..., _PERMUTATION]


def pose_from_frame(values: list[float] | np.ndarray, frame: Frame) -> Pose:
    """Six numbers written in ``frame`` -> our Pose.

    Raises:
        InputError: a value that is not a number or does not fit a float (a 400-digit
            integer), besides Pose's own checks.
    """
    try:
        v = np.asarray(values, dtype=float)
    except (OverflowError, ValueError, TypeError) as err:
        raise InputError(f"a pose needs six numbers that fit a float: {err}") from None
    return Pose.from_sequence(list(paper_to_ours(v) if frame is Frame.PAPER else v))
