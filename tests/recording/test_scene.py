"""The /scene messages: Foxglove's SceneUpdate schema, metres, the cylinder along the segment."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from recording_helpers import check_schema

from dockctl.host.recording import read_recording
from dockctl.host.recording.channels import SCENE_SCHEMA_NAME, scene_update_schema_text
from dockctl.host.recording.scene import pose_quaternion, scene_update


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


def test_shipped_schema_is_foxglove_scene_update() -> None:
    schema = json.loads(scene_update_schema_text())
    assert schema["title"] == SCENE_SCHEMA_NAME == "foxglove.SceneUpdate"
    entity = schema["properties"]["entities"]["items"]
    assert entity["title"] == "foxglove.SceneEntity"
    assert set(entity["properties"]) == {
        "timestamp",
        "frame_id",
        "id",
        "lifetime",
        "frame_locked",
        "metadata",
        "arrows",
        "cubes",
        "spheres",
        "cylinders",
        "lines",
        "triangles",
        "texts",
        "models",
    }
    cyl = entity["properties"]["cylinders"]["items"]
    assert cyl["title"] == "foxglove.CylinderPrimitive"
    assert set(cyl["properties"]) == {"pose", "size", "bottom_scale", "top_scale", "color"}
    assert set(cyl["properties"]["pose"]["properties"]) == {"position", "orientation"}
    assert set(cyl["properties"]["pose"]["properties"]["orientation"]["properties"]) == set("xyzw")
    assert "metres" in cyl["properties"]["size"]["description"]
    cube = entity["properties"]["cubes"]["items"]
    assert set(cube["properties"]) == {"pose", "size", "color"}
    deletion = schema["properties"]["deletions"]["items"]
    assert set(deletion["properties"]) == {"timestamp", "type", "id"}
    assert "$ref" not in scene_update_schema_text()  # Foxglove wants it self-contained


def test_recorded_scenes_validate_against_the_shipped_schema(synthetic) -> None:
    rec = read_recording(synthetic(duration_s=0.5))
    schema = json.loads(scene_update_schema_text())
    assert rec.scenes
    for scene in rec.scenes:
        assert check_schema(scene, schema) == []


@pytest.mark.parametrize("angles", [(0, 0, 0), (90, 0, 0), (0, 30, 0), (10, -5, 20)])
def test_segment_cylinder_lies_along_the_pose_x_axis(angles) -> None:
    pose = [478.0, 143.0, 1215.0, *angles]
    scene = scene_update(1_500_000_000_123_456_789, pose, [(0, 0, 0), (2300, 0, 0)], pose)
    seg = scene["entities"][0]
    assert seg["id"] == "segment" and seg["timestamp"] == {
        "sec": 1_500_000_000,
        "nsec": 123_456_789,
    }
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
    scene = scene_update(0, [478.0, 143.0, 1215.0, 0, 0, 0], supports, [500.0, 0, 1200.0, 0, 0, 0])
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
    no_goal = scene_update(0, [0, 0, 0, 0, 0, 0], supports)
    assert [e["id"] for e in no_goal["entities"]] == ["segment", "stage1", "stage2"]
    with pytest.raises(ValueError):
        scene_update(0, [0, 0, 0], supports)
