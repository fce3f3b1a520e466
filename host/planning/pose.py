"""The segment pose: position of the segment centre and its attitude, mm and degrees.

One vocabulary wherever a user or a file meets a pose (the CLI, YAML, CSV, plan.json, the dock
and fit JSON, recordings, study results): :data:`POSE_FIELDS`, ``x_mm y_mm z_mm yaw_deg
pitch_deg roll_deg``, from the one table :data:`dockctl.protocol.joints.POSE_TABLE`. A file that
still spells a pose key the former way (``alpha_deg``, ``beta_deg``, ``gamma_deg``) is refused
with one line naming the key now (:func:`refuse_renamed_pose_keys`, exit 2; docs/kinematics.md).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from dockctl.host.errors import InputError
from dockctl.protocol.joints import POSE_FIELDS, renamed_pose_key

__all__ = ["POSE_FIELDS", "Pose", "refuse_renamed_pose_keys", "renamed_pose_message"]


def renamed_pose_message(keys: Iterable[object]) -> str | None:
    """``"'alpha_deg' is now 'yaw_deg' (...)"`` for the first former pose key in ``keys``,
    or None when there is none."""
    found = renamed_pose_key(keys)
    if found is None:
        return None
    old, new = found
    return (f"{old!r} is now {new!r} (pose keys: {', '.join(POSE_FIELDS)}; "
            "docs/kinematics.md)")


def refuse_renamed_pose_keys(keys: Iterable[object], where: str) -> None:
    """Raise InputError ``"<where>: 'alpha_deg' is now 'yaw_deg' (...)"`` if ``keys`` holds a
    former pose key.

    Raises:
        InputError: a former pose key is among ``keys``.
    """
    message = renamed_pose_message(keys)
    if message is not None:
        raise InputError(f"{where}: {message}")


@dataclass(frozen=True)
class Pose:
    """Segment pose in the world frame.

    Attributes:
        x_mm, y_mm, z_mm: segment centre; x along the segment axis (docking direction), y
            lateral, z up.
        yaw_deg: about z; pitch_deg: about y; roll_deg: about x.
            R = Rz(yaw) @ Ry(pitch) @ Rx(roll).
    """

    x_mm: float
    y_mm: float
    z_mm: float
    yaw_deg: float
    pitch_deg: float
    roll_deg: float

    def __post_init__(self) -> None:
        for name in POSE_FIELDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise InputError(f"pose {name}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"pose {name}: must be finite, got {value}")
            object.__setattr__(self, name, float(value))
        if abs(self.pitch_deg) >= 89.0:
            raise InputError(f"pose pitch_deg {self.pitch_deg} is too close to ±90° (singular)")

    @classmethod
    def from_sequence(cls, values: Sequence[float]) -> Pose:
        """Build from six numbers [x, y, z, yaw, pitch, roll] in mm and degrees.

        Raises:
            InputError: not exactly six finite numbers.
        """
        values = list(values)
        if len(values) != 6:
            raise InputError(
                f"a pose needs 6 numbers (x,y,z mm, yaw,pitch,roll deg), got {len(values)}"
            )
        return cls(*values)

    def as_array(self) -> np.ndarray:
        """The pose as a float array of shape (6,), mm and degrees."""
        return np.array([getattr(self, name) for name in POSE_FIELDS], dtype=float)

    def __str__(self) -> str:
        return "[" + ", ".join(f"{getattr(self, n):.3f}" for n in POSE_FIELDS) + "]"
