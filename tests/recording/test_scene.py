"""/scene and /tf: foxglove-sdk SceneUpdate and FrameTransforms, decoded with the official
schemas; metres, the cylinder along the segment, the stage frames under the support points."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fox_decode import decode, read_all
from foxglove.messages import FrameTransforms, SceneUpdate

from dockctl.host.recording import read_recording
from dockctl.host.recording.channels import SCENE_SCHEMA_NAME
from dockctl.host.recording.scene import frame_transforms, pose_quaternion, scene_update


def _rotate(q: dict, v: np.ndarray) -> np.ndarray:
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    return r @ v


def _r_pose(yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    a, b, g = map(math.radians, (yaw_deg, pitch_deg, roll_deg))
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rx = np.array([[1, 0, 0], [0, math.cos(g), -math.sin(g)], [0, math.sin(g), math.cos(g)]])
    return rz @ ry @ rx


def _scene(*args) -> dict:
    return decode("foxglove.SceneUpdate", SceneUpdate.get_schema().data,
                  scene_update(*args).encode())


def _tf(*args) -> dict:
    return decode("foxglove.FrameTransforms", FrameTransforms.get_schema().data,
                  frame_transforms(*args).encode())


def test_recorded_scene_and_transforms_decode_with_the_official_schemas(synthetic) -> None:
    path = synthetic(duration_s=0.5)
    rec = read_recording(path)
    assert rec.scenes and all(isinstance(s, bytes) for s in rec.scenes)
    messages = read_all(path)
    scenes = [body for topic, name, body in messages if topic == "/scene"]
    frames = [body for topic, name, body in messages if topic == "/tf"]
    assert len(scenes) == len(frames) == len(rec.scenes)
    assert {name for topic, name, _ in messages if topic == "/scene"} == {SCENE_SCHEMA_NAME}
    for scene in scenes:
        assert [e["id"] for e in scene["entities"]] == ["segment", "stage1", "stage2", "goal"]
        assert all(e["frame_id"] == "world" for e in scene["entities"])
    for tf in frames:
        assert [(x["parent_frame_id"], x["child_frame_id"]) for x in tf["transforms"]] == [
            ("world", "segment"), ("world", "stage1"), ("world", "stage2"), ("world", "goal")
        ]


def test_transforms_carry_the_pose_in_metres() -> None:
    pose = [478.0, 143.0, 1215.0, 10.0, -5.0, 20.0]
    supports = [(-672.0, 143.0, 1215.0), (1628.0, 143.0, 1215.0)]
    tf = _tf(2_000_000_000_5, pose, supports)["transforms"]
    assert [x["child_frame_id"] for x in tf] == ["segment", "stage1", "stage2"]
    seg = tf[0]
    assert [seg["translation"][k] for k in "xyz"] == pytest.approx([0.478, 0.143, 1.215])
    q = seg["rotation"]
    assert _rotate(q, np.array([1.0, 0, 0])) == pytest.approx(_r_pose(10, -5, 20) @ [1.0, 0, 0])
    assert tf[1]["translation"]["z"] == pytest.approx((1215.0 - 300.0) / 1000)  # box centre
    assert seg["timestamp"] == "1970-01-01T00:00:20.000000005Z"


@pytest.mark.parametrize("angles", [(0, 0, 0), (90, 0, 0), (0, 30, 0), (10, -5, 20)])
def test_segment_cylinder_lies_along_the_pose_x_axis(angles) -> None:
    pose = [478.0, 143.0, 1215.0, *angles]
    scene = _scene(1_500_000_000_123_456_789, pose, [(0, 0, 0), (2300, 0, 0)], pose)
    seg = scene["entities"][0]
    assert seg["id"] == "segment" and seg["timestamp"] == "2017-07-14T02:40:00.123456789Z"
    cyl = seg["cylinders"][0]
    axis = _rotate(cyl["pose"]["orientation"], np.array([0.0, 0.0, 1.0]))  # Foxglove axis: local z
    assert np.allclose(axis, _r_pose(*angles) @ np.array([1.0, 0.0, 0.0]), atol=1e-12)
    q = pose_quaternion(*angles)
    assert math.isclose(sum(c * c for c in q), 1.0)
    p = cyl["pose"]["position"]
    assert (p["x"], p["y"], p["z"]) == pytest.approx((0.478, 0.143, 1.215))  # mm -> m
    assert cyl["size"] == pytest.approx({"x": 0.4, "y": 0.4, "z": 2.6})


def test_stages_sit_under_the_support_points_and_goal_is_translucent() -> None:
    supports = [(-672.0, 143.0, 1215.0), (1628.0, 143.0, 1215.0)]
    scene = _scene(0, [478.0, 143.0, 1215.0, 0, 0, 0], supports, [500.0, 0, 1200.0, 0, 0, 0])
    by_id = {e["id"]: e for e in scene["entities"]}
    assert set(by_id) == {"segment", "stage1", "stage2", "goal"}
    for name, point in zip(("stage1", "stage2"), supports, strict=True):
        cube = by_id[name]["cubes"][0]
        pos = cube["pose"]["position"]
        assert pos["x"] == pytest.approx(point[0] / 1000) and pos["y"] == pytest.approx(
            point[1] / 1000
        )
        top_m = pos["z"] + cube["size"]["z"] / 2
        assert top_m == pytest.approx((point[2] - 200.0) / 1000)  # touches the segment's underside
    assert by_id["goal"]["cylinders"][0]["color"]["a"] < 0.5
    assert by_id["segment"]["cylinders"][0]["color"]["a"] == 1.0
    no_goal = _scene(0, [0, 0, 0, 0, 0, 0], supports)
    assert [e["id"] for e in no_goal["entities"]] == ["segment", "stage1", "stage2"]
    with pytest.raises(ValueError):
        scene_update(0, [0, 0, 0], supports)
