"""The virtual cell the virtual tracker measures: the instrument, the monuments, the mating
segment, the moving segment's targets (:class:`TrackerConfig`), and the geometry that turns the
virtual drives' true joints into the moving segment's true pose (:func:`segment_pose`).

``virtual_axes`` may not import ``host``, so the pose -> rotation convention
(``R = Rz(yaw) Ry(pitch) Rx(roll)``, docs/kinematics.md) and the forward kinematics of the
two supports (docs/kinematics.md) are written out again here; tests/fitting checks that they
agree with the host's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

def rotation_matrix(yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), segment -> world (docs/kinematics.md), (3, 3)."""
    a_rad, b_rad, g_rad = (math.radians(v) for v in (yaw_deg, pitch_deg, roll_deg))
    ca, sa, cb, sb = math.cos(a_rad), math.sin(a_rad), math.cos(b_rad), math.sin(b_rad)
    cg, sg = math.cos(g_rad), math.sin(g_rad)
    return np.array([
        [ca * cb, ca * sb * sg - sa * cg, ca * sb * cg + sa * sg],
        [sa * cb, sa * sb * sg + ca * cg, sa * sb * cg - ca * sg],
        [-sb, cb * sg, cb * cg],
    ])


def to_world(pose: tuple[float, ...], points_mm: np.ndarray) -> np.ndarray:
    """Points (N, 3) given in the frame whose pose (mm, deg) is ``pose`` -> world frame."""
    return points_mm @ rotation_matrix(*pose[3:6]).T + np.asarray(pose[:3], dtype=float)


def _ring(prefix: str, x_mm: float, radius_mm: float, angles_deg: tuple[float, ...],
          start: int) -> dict[str, tuple[float, float, float]]:
    return {f"{prefix}{start + i}": (x_mm, radius_mm * math.cos(math.radians(a)),
                                     radius_mm * math.sin(math.radians(a)))
            for i, a in enumerate(angles_deg)}


# The demo cell: the mating segment sits on the -x side and is placed so that the fitted goal
# (20 mm standoff) is the goal of configs/scenarios/demo.yaml; targets on 215 mm rings at both
# ends of each 2600 mm segment; the tracker 3.6 m to the side; five floor/wall monuments.
DEMO_MATING_POSE = (-2162.9656, 114.0831, 1301.4367, 0.31, 2.0, 7.9)


@dataclass(frozen=True)
class TrackerConfig:
    """The virtual cell (mm, degrees; noise in µm).

    Attributes:
        instrument_name: written into the file.
        instrument_pose: true instrument frame in the world frame.
        write_reference_points: write reference points (True) or the instrument pose (False).
        reference_points: world coordinates of the monuments.
        noise_um, noise_per_m_um: true 1 sigma per coordinate (fixed + per metre of distance).
        scale_error_ppm: per-axis scale error of the instrument (x, y, z).
        stated_fixed_um, stated_per_m_um, stated_coverage_factor: the accuracy written.
        mating_pose: true pose of the mating segment's frame in the world frame.
        contact_pose: the moving segment's frame in the mating frame at contact.
        mating_points, moving_points: nominal coordinates in each segment's frame.
        standoff_mm, insertion: written into the file's docking section.
        bumped: (point name, world offset mm) of a target knocked out of place, or None.
        missing: names of targets the instrument did not see.
        zero_pose: the moving segment's pose when every joint reads zero (the mechanism's).
        support_x_mm: the two support points on the segment axis, segment frame (the
            mechanism's).
    """

    instrument_name: str = "virtual laser tracker"
    instrument_pose: tuple[float, ...] = (-800.0, -3600.0, 450.0, 75.0, 1.0, -0.5)
    write_reference_points: bool = True
    reference_points: dict[str, tuple[float, ...]] = field(default_factory=lambda: {
        "R1": (-3000.0, -1500.0, 0.0), "R2": (2000.0, -1500.0, 0.0), "R3": (2000.0, 1800.0, 0.0),
        "R4": (-3000.0, 1800.0, 300.0), "R5": (-500.0, 2500.0, 2000.0)})
    noise_um: float = 15.0
    noise_per_m_um: float = 6.0
    scale_error_ppm: tuple[float, ...] = (0.0, 0.0, 0.0)
    stated_fixed_um: float = 15.0
    stated_per_m_um: float = 6.0
    stated_coverage_factor: float = 1.0
    mating_pose: tuple[float, ...] = DEMO_MATING_POSE
    contact_pose: tuple[float, ...] = (2600.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    mating_points: dict[str, tuple[float, ...]] = field(default_factory=lambda: {
        **_ring("M", 1300.0, 215.0, (30.0, 150.0, 210.0, 330.0), 1),
        **_ring("M", -1300.0, 215.0, (0.0, 90.0, 180.0, 270.0), 5)})
    moving_points: dict[str, tuple[float, ...]] = field(default_factory=lambda: {
        **_ring("S", -1300.0, 215.0, (30.0, 150.0, 210.0, 330.0), 1),
        **_ring("S", 1300.0, 215.0, (0.0, 90.0, 180.0, 270.0), 5)})
    standoff_mm: float = 20.0
    insertion: str = "-x"
    bumped: tuple[str, tuple[float, ...]] | None = None
    missing: tuple[str, ...] = ()
    zero_pose: tuple[float, ...] = (478.0, 143.0, 1215.0, 0.0, 0.0, 0.0)
    support_x_mm: tuple[float, ...] = (-1150.0, 1150.0)


def _axis(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """The segment axis R e_x in the world frame."""
    a_rad, b_rad = math.radians(yaw_deg), math.radians(pitch_deg)
    return np.array([math.cos(a_rad) * math.cos(b_rad), math.sin(a_rad) * math.cos(b_rad),
                     -math.sin(b_rad)])


def segment_pose(config: TrackerConfig, joints: tuple[float, ...]) -> tuple[float, ...]:
    """The moving segment's pose (mm, deg) from the eight joints J1..J8 (mm, J4/J8 deg): the
    axis through the two support points, the centre between them, the roll from J4 and J8."""
    q = np.asarray(joints, dtype=float)
    zero = np.asarray(config.zero_pose, dtype=float)
    u0 = _axis(zero[3], zero[4])
    x1, x2 = config.support_x_mm
    p1 = zero[:3] + x1 * u0 + q[0:3]
    p2 = zero[:3] + x2 * u0 + q[4:7]
    u = (p2 - p1) / np.linalg.norm(p2 - p1)
    centre = 0.5 * (p1 + p2) - 0.5 * (x1 + x2) * u
    yaw_deg = math.degrees(math.atan2(u[1], u[0]))
    pitch_deg = math.degrees(math.atan2(-u[2], math.hypot(u[0], u[1])))
    roll_deg = zero[5] + 0.5 * (q[3] + q[7])
    return (*(float(c) for c in centre), yaw_deg, pitch_deg, float(roll_deg))
