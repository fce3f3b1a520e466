"""The segment pose: position of the segment centre and its attitude, mm and degrees."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from dockctl.host.errors import InputError

POSE_FIELDS = ("x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg")
"""Order and names of the six pose numbers of plans and scenarios (arrays, CLI, YAML, CSV,
plan.json). Recordings name the same six numbers :data:`dockctl.protocol.joints.POSE_FIELDS`
(``yaw_deg`` = ``alpha_deg``, ``pitch_deg`` = ``beta_deg``, ``roll_deg`` = ``gamma_deg``); each
file format keeps its field names."""


@dataclass(frozen=True)
class Pose:
    """Segment pose in the world frame.

    Attributes:
        x_mm, y_mm, z_mm: segment centre; x along the segment axis (docking direction), y
            lateral, z up.
        alpha_deg: yaw about z; beta_deg: pitch about y; gamma_deg: roll about x.
            R = Rz(alpha) @ Ry(beta) @ Rx(gamma).
    """

    x_mm: float
    y_mm: float
    z_mm: float
    alpha_deg: float
    beta_deg: float
    gamma_deg: float

    def __post_init__(self) -> None:
        for name in POSE_FIELDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise InputError(f"pose {name}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"pose {name}: must be finite, got {value}")
            object.__setattr__(self, name, float(value))
        if abs(self.beta_deg) >= 89.0:
            raise InputError(f"pose beta_deg {self.beta_deg} is too close to ±90° (singular)")

    @classmethod
    def from_sequence(cls, values: Sequence[float]) -> Pose:
        """Build from six numbers [x, y, z, alpha, beta, gamma] in mm and degrees.

        Raises:
            InputError: not exactly six finite numbers.
        """
        values = list(values)
        if len(values) != 6:
            raise InputError(
                f"a pose needs 6 numbers (x,y,z mm, alpha,beta,gamma deg), got {len(values)}"
            )
        return cls(*values)

    def as_array(self) -> np.ndarray:
        """The pose as a float array of shape (6,), mm and degrees."""
        return np.array([getattr(self, name) for name in POSE_FIELDS], dtype=float)

    def __str__(self) -> str:
        return "[" + ", ".join(f"{getattr(self, n):.3f}" for n in POSE_FIELDS) + "]"
