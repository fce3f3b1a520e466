"""Foxglove's 3D view of a dock: ``foxglove.SceneUpdate`` on ``/scene`` and
``foxglove.FrameTransforms`` on ``/tf``, built with foxglove-sdk's official message classes.

The scene shows what the paper's Fig. 5 shows: the segment (a D400 × L2600 mm cylinder) at its
measured pose, the two stages as boxes under the support points, and the goal pose as a
translucent cylinder. The transforms give the same pose as frames (``world`` → ``segment``,
``world`` → ``stage1`` / ``stage2`` at the support points, ``world`` → ``goal``), so a 3D panel
can follow the segment. Foxglove works in metres, so every length is converted from mm here and
nowhere else. The segment's axis is its local x; a Foxglove cylinder's axis is its local z, so the
cylinder orientation is the pose rotation followed by +90° about y (which maps local z onto x).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    Duration,
    FrameTransform,
    FrameTransforms,
    Pose,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector3,
)
from foxglove.messages import Quaternion as FoxQuaternion

SEGMENT_DIAMETER_MM = 400.0
SEGMENT_LENGTH_MM = 2600.0
STAGE_SIZE_MM = (400.0, 600.0, 200.0)
"""Box drawn for each stage (x, y, z extent), its top touching the segment's underside."""
FRAME_ID = "world"
SEGMENT_FRAME = "segment"
GOAL_FRAME = "goal"
STAGE_FRAMES = ("stage1", "stage2")

_SEGMENT_RGBA = (0.55, 0.62, 0.72, 1.0)
_GOAL_RGBA = (0.1, 0.8, 0.3, 0.3)
_STAGE_RGBA = (0.95, 0.55, 0.1, 1.0)
_MM_TO_M = 1e-3

Quaternion = tuple[float, float, float, float]  # (x, y, z, w)
_IDENTITY: Quaternion = (0.0, 0.0, 0.0, 1.0)


def _q_mul(a: Quaternion, b: Quaternion) -> Quaternion:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _q_axis(axis: int, angle_rad: float) -> Quaternion:
    s, c = math.sin(angle_rad / 2.0), math.cos(angle_rad / 2.0)
    v = [0.0, 0.0, 0.0]
    v[axis] = s
    return (v[0], v[1], v[2], c)


def pose_quaternion(yaw_deg: float, pitch_deg: float, roll_deg: float) -> Quaternion:
    """Quaternion (x, y, z, w) of R = Rz(yaw)·Ry(pitch)·Rx(roll), the project's convention."""
    q = _q_mul(_q_axis(2, math.radians(yaw_deg)), _q_axis(1, math.radians(pitch_deg)))
    return _q_mul(q, _q_axis(0, math.radians(roll_deg)))


_Z_TO_X = _q_axis(1, math.pi / 2.0)  # Ry(+90°) maps local z onto local x


def _vector_m(position_mm: Sequence[float]) -> Vector3:
    x, y, z = (float(v) * _MM_TO_M for v in position_mm)
    return Vector3(x=x, y=y, z=z)


def _quat(q: Quaternion) -> FoxQuaternion:
    return FoxQuaternion(x=q[0], y=q[1], z=q[2], w=q[3])


def _color(rgba: tuple[float, float, float, float]) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _stamp(log_time_ns: int) -> Timestamp:
    return Timestamp(sec=log_time_ns // 1_000_000_000, nsec=log_time_ns % 1_000_000_000)


def _cylinder(pose6: Sequence[float], rgba: tuple[float, float, float, float]):
    q = _q_mul(pose_quaternion(pose6[3], pose6[4], pose6[5]), _Z_TO_X)
    d_m, l_m = SEGMENT_DIAMETER_MM * _MM_TO_M, SEGMENT_LENGTH_MM * _MM_TO_M
    return CylinderPrimitive(
        pose=Pose(position=_vector_m(pose6[:3]), orientation=_quat(q)),
        size=Vector3(x=d_m, y=d_m, z=l_m),
        bottom_scale=1.0,
        top_scale=1.0,
        color=_color(rgba),
    )


def _check(pose: Sequence[float], support_points_mm, goal_pose) -> None:
    if len(pose) != 6 or (goal_pose is not None and len(goal_pose) != 6):
        raise ValueError(
            "scene poses need 6 values [x_mm, y_mm, z_mm, yaw_deg, pitch_deg, roll_deg]"
        )
    if len(support_points_mm) != 2 or any(len(p) != 3 for p in support_points_mm):
        raise ValueError("scene needs two support points of 3 coordinates (mm)")


def _stage_centres_mm(support_points_mm) -> list[tuple[float, float, float]]:
    drop_mm = SEGMENT_DIAMETER_MM / 2.0 + STAGE_SIZE_MM[2] / 2.0
    return [(float(p[0]), float(p[1]), float(p[2]) - drop_mm) for p in support_points_mm]


def scene_update(
    log_time_ns: int,
    pose: Sequence[float],
    support_points_mm: Sequence[Sequence[float]],
    goal_pose: Sequence[float] | None = None,
) -> SceneUpdate:
    """One ``foxglove.SceneUpdate`` (entities in frame ``world``, replaced on every update).

    Args:
        log_time_ns: UTC wall-clock time of the update (ns), used as the entities' timestamp.
        pose: measured segment pose ``[x_mm, y_mm, z_mm, yaw_deg, pitch_deg, roll_deg]``.
        support_points_mm: the two support points ``[(x, y, z), (x, y, z)]`` in mm (world frame).
        goal_pose: goal pose, same layout as ``pose``; drawn translucent, omitted if None.

    Returns:
        The foxglove-sdk message (``.encode()`` gives its protobuf bytes), lengths in metres.

    Raises:
        ValueError: a pose is not 6 numbers or there are not two 3-D support points.
    """
    _check(pose, support_points_mm, goal_pose)
    stamp = _stamp(log_time_ns)
    forever = Duration(sec=0, nsec=0)

    def entity(entity_id: str, **primitives) -> SceneEntity:
        return SceneEntity(timestamp=stamp, frame_id=FRAME_ID, id=entity_id, lifetime=forever,
                           **primitives)

    entities = [entity("segment", cylinders=[_cylinder(pose, _SEGMENT_RGBA)])]
    size = _vector_m(STAGE_SIZE_MM)
    for name, centre in zip(STAGE_FRAMES, _stage_centres_mm(support_points_mm), strict=True):
        cube = CubePrimitive(pose=Pose(position=_vector_m(centre), orientation=_quat(_IDENTITY)),
                             size=size, color=_color(_STAGE_RGBA))
        entities.append(entity(name, cubes=[cube]))
    if goal_pose is not None:
        entities.append(entity("goal", cylinders=[_cylinder(goal_pose, _GOAL_RGBA)]))
    return SceneUpdate(deletions=[], entities=entities)


def frame_transforms(
    log_time_ns: int,
    pose: Sequence[float],
    support_points_mm: Sequence[Sequence[float]],
    goal_pose: Sequence[float] | None = None,
) -> FrameTransforms:
    """``foxglove.FrameTransforms``: ``world`` → ``segment``, ``stage1``, ``stage2`` (, ``goal``).

    The segment frame is the segment centre with the pose rotation (its x along the segment
    axis); each stage frame sits at the stage box's centre under its support point, unrotated.

    Raises:
        ValueError: as ``scene_update``.
    """
    _check(pose, support_points_mm, goal_pose)
    stamp = _stamp(log_time_ns)

    def transform(child: str, position_mm, q: Quaternion) -> FrameTransform:
        return FrameTransform(timestamp=stamp, parent_frame_id=FRAME_ID, child_frame_id=child,
                              translation=_vector_m(position_mm), rotation=_quat(q))

    out = [transform(SEGMENT_FRAME, pose[:3], pose_quaternion(pose[3], pose[4], pose[5]))]
    for name, centre in zip(STAGE_FRAMES, _stage_centres_mm(support_points_mm), strict=True):
        out.append(transform(name, centre, _IDENTITY))
    if goal_pose is not None:
        out.append(transform(GOAL_FRAME, goal_pose[:3],
                             pose_quaternion(goal_pose[3], goal_pose[4], goal_pose[5])))
    return FrameTransforms(transforms=out)
