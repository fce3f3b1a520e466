"""Rigid transforms in the pose convention, and weighted least-squares rigid fits.

A :class:`Transform` maps frame A into frame B: ``p_B = R p_A + t``. Its pose is
``[t_x, t_y, t_z mm, yaw, pitch, roll deg]`` with ``R = Rz(yaw) Ry(pitch) Rx(roll)``, the
convention of :class:`dockctl.host.planning.pose.Pose` (docs/kinematics.md); scipy spells this
product as the intrinsic sequence ``"ZYX"``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from dockctl.host.fitting.errors import FitError
from dockctl.host.planning.pose import Pose
from scipy.spatial.transform import Rotation

EULER_SEQUENCE = "ZYX"
"""scipy's name of R = Rz(yaw) Ry(pitch) Rx(roll) (intrinsic z, then y', then x'')."""

MIN_SPREAD_RATIO = 0.02
"""Points whose spread off their best-fit line is below this fraction of their length are
refused as nearly collinear: the rotation about that line would be set by noise."""

MIN_EXTENT_MM = 1.0
"""Points closer together than this (RMS about their centroid) are refused as coincident."""


@dataclass(frozen=True)
class Transform:
    """A rigid transform ``p_B = rotation.apply(p_A) + translation_mm``.

    Attributes:
        rotation: scipy rotation (single).
        translation_mm: (3,) translation, mm.
    """

    rotation: Rotation
    translation_mm: np.ndarray

    @classmethod
    def from_pose(cls, pose: Pose | Sequence[float]) -> Transform:
        """The transform whose pose (mm, deg) is given."""
        values = pose.as_array() if isinstance(pose, Pose) else np.asarray(pose, dtype=float)
        rotation = Rotation.from_euler(EULER_SEQUENCE, values[3:6], degrees=True)
        return cls(rotation, np.array(values[:3], dtype=float))

    def pose_array(self) -> np.ndarray:
        """[x, y, z mm, yaw, pitch, roll deg] of this transform, shape (6,)."""
        with warnings.catch_warnings():  # gimbal lock is refused by Pose, not warned about
            warnings.simplefilter("ignore", UserWarning)
            angles_deg = self.rotation.as_euler(EULER_SEQUENCE, degrees=True)
        return np.concatenate([self.translation_mm, angles_deg])

    def pose(self) -> Pose:
        """This transform as a Pose (InputError near pitch = ±90°)."""
        return Pose.from_sequence(self.pose_array().tolist())

    def apply(self, points_mm: np.ndarray) -> np.ndarray:
        """Map points (N, 3) or (3,) from frame A into frame B."""
        return self.rotation.apply(points_mm) + self.translation_mm

    def compose(self, inner: Transform) -> Transform:
        """``self ∘ inner``: first ``inner`` (A -> B), then ``self`` (B -> C)."""
        return Transform(
            self.rotation * inner.rotation, self.rotation.apply(inner.translation_mm)
            + self.translation_mm,
        )

    def inverse(self) -> Transform:
        """The transform B -> A."""
        inv = self.rotation.inv()
        return Transform(inv, -inv.apply(self.translation_mm))

    def axis(self) -> np.ndarray:
        """The image of frame A's x axis in frame B, unit (3,)."""
        return self.rotation.apply(np.array([1.0, 0.0, 0.0]))


def fit_rigid(nominal_mm: np.ndarray, measured_mm: np.ndarray, weights: np.ndarray) -> Transform:
    """Weighted least-squares rigid fit ``measured ≈ R nominal + t`` (Kabsch).

    The rotation comes from scipy's ``Rotation.align_vectors`` on the centred point sets, the
    translation from the weighted centroids. The geometry must have been checked
    (:func:`check_geometry`): align_vectors cannot fix the rotation of collinear points.

    Args:
        nominal_mm: (N, 3) coordinates in the frame being located.
        measured_mm: (N, 3) the same points measured in the target frame.
        weights: (N,) > 0, usually 1 / sigma².

    Returns:
        The transform nominal frame -> measured frame.
    """
    w = weights / weights.sum()
    c_nom = w @ nominal_mm
    c_meas = w @ measured_mm
    with warnings.catch_warnings():  # a mirrored set: "poorly defined"; named by diagnose.py
        warnings.simplefilter("ignore", UserWarning)
        rotation, _ = Rotation.align_vectors(measured_mm - c_meas, nominal_mm - c_nom,
                                             weights=w)
    return Transform(rotation, c_meas - rotation.apply(c_nom))


def check_geometry(what: str, names: Sequence[str], nominal_mm: np.ndarray) -> None:
    """Refuse point sets that cannot fix a rigid pose.

    Args:
        what: the point set's name for the message (``"mating points"``).
        names: the usable points' names.
        nominal_mm: (N, 3) their nominal coordinates.

    Raises:
        FitError: fewer than 3 points, coincident, collinear or nearly collinear points.
    """
    n = len(names)
    if n < 3:
        listed = f" ({', '.join(names)})" if names else ""
        raise FitError(f"{what}: {n} usable point{'s' if n != 1 else ''}{listed}, "
                       "need at least 3 that are not collinear")
    centred = nominal_mm - nominal_mm.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False) / math.sqrt(n)  # RMS extent per direction
    if s[0] < MIN_EXTENT_MM:
        raise FitError(f"{what}: the {n} points are coincident "
                       f"({s[0]:.3f} mm RMS about their centroid)")
    label = ", ".join(names)
    if s[1] < 1e-9 * s[0]:
        raise FitError(f"{what}: the points {label} are collinear: their rotation about "
                       "that line is undetermined")
    if s[1] < MIN_SPREAD_RATIO * s[0]:
        raise FitError(
            f"{what}: the points {label} are nearly collinear: {s[1]:.3g} mm RMS off their "
            f"best-fit line over {s[0]:.4g} mm RMS along it (need at least "
            f"{MIN_SPREAD_RATIO:.0%})")


def wrap_deg(angle_deg: np.ndarray) -> np.ndarray:
    """Angles wrapped into [-180, 180) degrees."""
    return (np.asarray(angle_deg) + 180.0) % 360.0 - 180.0


def pose_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a - b`` componentwise for pose arrays (..., 6), angles wrapped to ±180°."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d[..., 3:6] = wrap_deg(d[..., 3:6])
    return d
