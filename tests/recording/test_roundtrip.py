"""Every channel written and read back; metadata; schemas; opening errors; threads."""

from __future__ import annotations

import datetime as dt
import json
import os
import threading
import time
from pathlib import Path

import can
import numpy as np
import pytest
from mcap.reader import make_reader
from fox_decode import decode, read_all
from foxglove.messages import SceneUpdate
from recording_helpers import (
    OFFSET,
    RATE_HZ,
    START_NS,
    T0_HOST_S,
    foxglove_schema_problems,
    setpoint_at,
)

from dockctl.host import __version__
from dockctl.host.errors import InputError
from dockctl.host.recording import (
    JOINT_FIELDS,
    Direction,
    EventKind,
    RecordingError,
    RecordingMetadata,
    default_recording_path,
    open_recording,
    read_recording,
)
from dockctl.host.recording.channels import SCENE_SCHEMA_NAME, channel_schemas


def test_every_channel_round_trips(synthetic) -> None:
    path = synthetic(duration_s=1.0)
    rec = read_recording(path)
    n = round(1.0 * RATE_HZ) + 1
    assert not rec.salvaged and rec.salvage_reason is None
    assert rec.channel_counts == {
        "/plan": 1,
        "/events": 3,
        "/joints/setpoint": n,
        "/joints/feedback": n,
        "/pose/feedback": n,
        "/can/frames": 2 * n,
        "/scene": 11,
        "/tf": 11,
        "/log": 3,
        "/joints/setpoint/states": n,
        "/joints/feedback/states": n,
        "/stream/health": n,
    }
    assert rec.messages_read == sum(rec.channel_counts.values())
    assert rec.plan == {"duration_s": 1.0, "start_pose": [478.0, 143.0, 1215.0, 0.0, 0.0, 0.0]}
    # setpoints: exact floats back
    m = np.arange(n) / RATE_HZ
    assert np.array_equal(rec.setpoints.motion_time_s, m)
    assert np.array_equal(rec.setpoints.host_time_s, T0_HOST_S + m)
    assert np.array_equal(rec.setpoints.positions[10], setpoint_at(10 / RATE_HZ))
    assert rec.setpoints.log_time_ns[0] == START_NS
    assert rec.setpoints.positions.shape == (n, 8)
    # feedback with statuswords
    assert rec.feedback.positions.shape == (n, 8)
    assert np.allclose(rec.feedback.positions[0], [-o for o in OFFSET])
    assert rec.feedback.statuswords.dtype.kind == "i" and (rec.feedback.statuswords == 0x1237).all()
    assert np.array_equal(rec.feedback.drive_time_s, m)
    # pose
    assert np.allclose(rec.poses.poses[-1], [479.0, 143.0, 1215.0, 0.0, 0.0, 0.0])
    assert np.allclose(rec.poses.residual_mm, 0.01)
    # events
    kinds = [(e.kind, e.reason, e.state) for e in rec.events]
    assert kinds == [
        ("state", "enabled", "enabled"),
        ("motion", "motion started", None),
        ("motion", "motion finished", None),
    ]
    assert rec.events[0].host_time_s == T0_HOST_S - 0.5
    # CAN frames: byte-exact and with direction
    tx = [f for f in rec.can_frames if f.direction is Direction.TX]
    rx = [f for f in rec.can_frames if f.direction is Direction.RX]
    assert len(tx) == len(rx) == n
    assert tx[7].arbitration_id == 0x201 and tx[7].data == (7).to_bytes(4, "little")
    assert tx[7].dlc == 4 and not tx[7].is_extended_id
    assert rx[300 % n].data == bytes([(300 % n) % 256])
    msg = tx[7].to_message()
    assert msg.equals(
        can.Message(arbitration_id=0x201, data=(7).to_bytes(4, "little"), is_extended_id=False),
        timestamp_delta=None,
    )
    scene = decode(SCENE_SCHEMA_NAME, SceneUpdate.get_schema().data, rec.scenes[0])
    assert len(rec.scenes) == 11 and scene["entities"][0]["id"] == "segment"
    assert rec.duration_s == pytest.approx(1.0, abs=1e-9)


def test_metadata_has_config_version_and_command_line(synthetic) -> None:
    rec = read_recording(synthetic(duration_s=0.1))
    meta = rec.metadata["dockctl"]
    assert meta["version"] == __version__
    assert meta["verb"] == "dock"
    assert meta["command_line"] == "dockctl dock --goal 1,2,3,4,5,6"
    assert dt.datetime.fromisoformat(meta["started_utc"].replace("Z", "+00:00"))
    assert rec.config == {"rate_hz": RATE_HZ, "joints": ["J1", "J2"]}


def test_every_message_validates_against_its_own_schema(synthetic) -> None:
    """JSON channels with jsonschema against their schema record; protobuf channels decoded
    with the FileDescriptorSet foxglove-sdk registered (fox_decode.read_all)."""
    path = synthetic(duration_s=0.5)
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "dockctl"
        assert all(m.log_time >= START_NS for _, _, m in reader.iter_messages())
    messages = read_all(path)
    topics = {topic for topic, _, _ in messages}
    assert topics == set(channel_schemas()) | {"/plan"}
    names = {topic: name for topic, name, _ in messages}
    assert names["/log"] == "foxglove.Log" and names["/tf"] == "foxglove.FrameTransforms"
    assert names["/joints/feedback/states"] == "foxglove.JointStates"


def test_joint_states_and_log_carry_the_same_numbers(synthetic) -> None:
    path = synthetic(duration_s=0.2, extra_event="setpoint underrun")
    messages = read_all(path)
    rec = read_recording(path)
    states = [b for topic, _, b in messages if topic == "/joints/setpoint/states"]
    assert len(states) == len(rec.setpoints)
    joints = states[10]["joints"]
    assert [j["name"] for j in joints] == [f"J{i}" for i in range(1, 9)]
    want = setpoint_at(10 / RATE_HZ)
    got = [j["position"] * (1000 if i not in (3, 7) else 180 / np.pi)
           for i, j in enumerate(joints)]
    assert got == pytest.approx(want)  # m and rad in foxglove.JointStates
    logs = [b for topic, _, b in messages if topic == "/log"]
    assert [(x["level"], x["name"], x["message"]) for x in logs] == [
        ("INFO", "dockctl.state", "enabled (state=enabled)"),
        ("INFO", "dockctl.motion", "motion started"),
        ("ERROR", "dockctl.estop", "setpoint underrun (joint=J3, latency_ms=12.5)"),
        ("INFO", "dockctl.motion", "motion finished"),
    ]


def test_plan_fields_are_typed_for_plotting(tmp_path: Path) -> None:
    with open_recording(tmp_path / "p.mcap", RecordingMetadata(verb="dock")) as rec:
        rec.plan({"duration_s": 22.5, "n_act": 3, "objectives": {"T_total_s": 22.5},
                  "start_pose": [1.0, 2], "selected": "fastest", "skip": None})
    with open(tmp_path / "p.mcap", "rb") as f:
        ((schema, channel, message),) = list(make_reader(f).iter_messages())
    props = json.loads(schema.data)["properties"]
    assert props["duration_s"] == {"type": "number"} and props["n_act"] == {"type": "integer"}
    assert props["objectives"]["properties"]["T_total_s"] == {"type": "number"}
    assert props["start_pose"] == {"type": "array", "items": {"type": "number"}}
    assert "skip" not in props and "skip" not in json.loads(message.data)
    assert foxglove_schema_problems(json.loads(schema.data)) == []


def test_field_names_carry_units() -> None:
    allowed_unitless = {
        "kind",
        "reason",
        "state",
        "joint",
        "direction",
        "arbitration_id",
        "dlc",
        "data_hex",
        "is_extended_id",
        "is_remote_frame",
        "is_error_frame",
        "is_fd",
        "bitrate_switch",
        "sent_slot",
        "drive_slot",
    }
    for topic, spec in channel_schemas().items():
        if spec.schema_encoding != "jsonschema":
            continue
        for field in json.loads(spec.schema_data)["properties"]:
            ok = field.endswith(("_mm", "_deg", "_s")) or field.endswith("_statusword")
            assert ok or field in allowed_unitless, f"{topic}.{field} has no unit"


def test_nonfinite_values_are_left_out_never_invalid(tmp_path: Path) -> None:
    """JSON has no NaN and Foxglove no null type: a non-finite value (or a None extra such as
    ``latency_ms=None``) is left out, so every message still matches its schema's types."""
    with open_recording(tmp_path / "nan.mcap", RecordingMetadata(verb="jog")) as rec:
        rec.setpoint(0.0, 1.0, [float("nan")] + [0.0] * 7)
        rec.feedback(0.0, 1.0, [float("inf")] + [0.0] * 7, [0] * 8)
        rec.pose(1.0, [float("nan")] + [0.0] * 5, float("nan"))
        rec.event(EventKind.ESTOP, "lost", latency_ms=None, age_s=float("nan"), n=1)
        rec.plan({"x": float("nan"), "arr": np.array([1.0, 2.0])})
    bodies = {topic: body for topic, _, body in read_all(tmp_path / "nan.mcap")}  # jsonschema
    assert "J1_mm" not in bodies["/joints/setpoint"] and bodies["/joints/setpoint"]["J2_mm"] == 0
    assert "J1_mm" not in bodies["/joints/feedback"]
    assert "x_mm" not in bodies["/pose/feedback"] and "residual_mm" not in bodies["/pose/feedback"]
    assert bodies["/events"]["n"] == 1 and "latency_ms" not in bodies["/events"]
    assert "age_s" not in bodies["/events"]
    assert bodies["/plan"] == {"arr": [1.0, 2.0]}
    rec = read_recording(tmp_path / "nan.mcap")
    assert np.isnan(rec.setpoints.positions[0, 0]) and np.isnan(rec.feedback.positions[0, 0])


def test_wrong_lengths_and_kinds_are_bugs(tmp_path: Path) -> None:
    with open_recording(tmp_path / "x.mcap", RecordingMetadata(verb="jog")) as rec:
        with pytest.raises(ValueError, match="8 joint positions"):
            rec.setpoint(0.0, 0.0, [0.0] * 7)
        with pytest.raises(ValueError):
            rec.feedback(0.0, 0.0, [0.0] * 8, [0] * 7)
        with pytest.raises(ValueError):
            rec.pose(0.0, [0.0] * 5, 0.0)
        with pytest.raises(TypeError):
            rec.event("estop", "x")  # type: ignore[arg-type]


def test_default_path_is_utc_stamp_and_verb(tmp_path: Path) -> None:
    now = dt.datetime(2026, 12, 14, 2, 12, 45, tzinfo=dt.UTC)
    path = default_recording_path("dock", tmp_path, now)
    assert path == tmp_path / "20261214T021245Z-dock.mcap"
    path.touch()
    assert default_recording_path("dock", tmp_path, now).name == "20261214T021245Z-dock-2.mcap"
    assert default_recording_path("home", now=now) == Path("recordings/20261214T021245Z-home.mcap")
    with pytest.raises(RecordingError):
        default_recording_path("../x", tmp_path, now)


def test_open_creates_the_file_at_once_with_directories(tmp_path: Path) -> None:
    path = tmp_path / "a" / "b" / "run.mcap"
    rec = open_recording(path, RecordingMetadata(verb="home"))
    try:
        assert path.stat().st_size > 0  # header and metadata are on disk before any motion
        assert read_recording(path).metadata["dockctl"]["verb"] == "home"
    finally:
        summary = rec.close()
    assert summary.error is None and summary.messages == 0
    assert not read_recording(path).salvaged


@pytest.mark.parametrize(
    "case", ["exists", "file_as_dir", "name_too_long", "read_only_dir", "disk_full"]
)
def test_unopenable_recording_raises_input_error(tmp_path: Path, case: str) -> None:
    meta = RecordingMetadata(verb="dock")
    kwargs = {}
    if case == "exists":
        path = tmp_path / "run.mcap"
        path.write_bytes(b"keep me")
    elif case == "file_as_dir":
        (tmp_path / "plain").write_text("x")
        path = tmp_path / "plain" / "run.mcap"
    elif case == "name_too_long":
        path = tmp_path / ("x" * 300 + ".mcap")
    elif case == "read_only_dir":
        if os.geteuid() == 0:
            pytest.skip("root ignores directory permissions")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        path = ro / "run.mcap"
    else:
        if not Path("/dev/full").exists():
            pytest.skip("no /dev/full")
        path, kwargs = Path("/dev/full"), {"overwrite": True}
    with pytest.raises(InputError) as info:
        open_recording(path, meta, **kwargs)
    assert isinstance(info.value, RecordingError)
    assert "\n" not in str(info.value) and str(path) in str(info.value)
    if case == "exists":
        assert path.read_bytes() == b"keep me"


def test_write_failure_latches_and_close_raises(tmp_path: Path) -> None:
    rec = open_recording(tmp_path / "w.mcap", RecordingMetadata(verb="dock"))

    class Broken:
        def __getattr__(self, name):
            raise OSError(28, "No space left on device")

    rec._writer = Broken()  # the disk fills during the run
    rec.setpoint(0.0, 0.0, [0.0] * 8)
    assert rec.error and "No space left" in rec.error
    rec.setpoint(0.0, 0.0, [0.0] * 8)  # dropped, no exception in the streaming thread
    with pytest.raises(RecordingError, match="incomplete"):
        rec.close()
    assert rec.close().error  # second close: the summary, no second exception


def test_close_is_idempotent_and_late_messages_are_dropped(tmp_path: Path) -> None:
    rec = open_recording(tmp_path / "c.mcap", RecordingMetadata(verb="dock"))
    rec.setpoint(0.0, 0.0, [0.0] * 8)
    first = rec.close()
    rec.can_frame(can.Message(arbitration_id=1), Direction.RX)  # bus thread, after close
    both = {"/joints/setpoint": 1, "/joints/setpoint/states": 1}  # flat dockctl + foxglove
    assert rec.close() is first and first.message_counts == both
    assert read_recording(tmp_path / "c.mcap").channel_counts == both


def test_context_manager_does_not_mask_the_original_exception(tmp_path: Path) -> None:
    with pytest.raises(KeyError):
        with open_recording(tmp_path / "k.mcap", RecordingMetadata(verb="dock")) as rec:
            rec.event(EventKind.ESTOP, "test", joint="J1")
            raise KeyError("boom")
    rec = read_recording(tmp_path / "k.mcap")
    assert not rec.salvaged and rec.events[0].reason == "test"


def test_two_threads_write_at_once(tmp_path: Path) -> None:
    rec = open_recording(tmp_path / "t.mcap", RecordingMetadata(verb="dock"))
    n = 5000

    def receive() -> None:
        for k in range(n):
            rec.can_frame(
                can.Message(arbitration_id=0x181, data=k.to_bytes(4, "little")), Direction.RX
            )
            rec.feedback(k * 0.004, k * 0.004, [float(k)] * 8, [k % 65536] * 8)

    th = threading.Thread(target=receive)
    th.start()
    for k in range(n):
        rec.setpoint(k * 0.004, k * 0.004, [float(k)] * 8)
        rec.can_frame(can.Message(arbitration_id=0x201, data=k.to_bytes(4, "little")), Direction.TX)
    th.join()
    summary = rec.close()
    back = read_recording(tmp_path / "t.mcap")
    assert summary.messages == back.messages_read == 6 * n  # + the two JointStates channels
    assert np.array_equal(back.setpoints.positions[:, 0], np.arange(n))
    assert np.array_equal(back.feedback.positions[:, 7], np.arange(n))
    rx = [int.from_bytes(f.data, "little") for f in back.can_frames if f.direction is Direction.RX]
    assert rx == list(range(n))


def test_joint_fields_order() -> None:
    assert JOINT_FIELDS == (
        "J1_mm",
        "J2_mm",
        "J3_mm",
        "J4_deg",
        "J5_mm",
        "J6_mm",
        "J7_mm",
        "J8_deg",
    )


def test_every_schema_is_readable_by_foxglove() -> None:
    for topic, spec in channel_schemas().items():
        if spec.schema_encoding == "jsonschema":
            assert foxglove_schema_problems(json.loads(spec.schema_data)) == [], topic


def test_foxglove_check_sees_what_foxglove_refuses() -> None:
    bad = {
        "type": "object",
        "properties": {"a": {"type": ["string", "null"]}, "b": {"type": "object"}},
    }
    assert len(foxglove_schema_problems(bad)) == 2


def test_listener_records_received_frames(tmp_path: Path, virtual_channel: str) -> None:
    from dockctl.host.recording import RecordingListener

    rec = open_recording(tmp_path / "l.mcap", RecordingMetadata(verb="dock"))
    tx_bus = can.Bus(interface="virtual", channel=virtual_channel)
    rx_bus = can.Bus(interface="virtual", channel=virtual_channel)
    notifier = can.Notifier(rx_bus, [RecordingListener(rec)])
    try:
        for k in range(20):
            tx_bus.send(can.Message(arbitration_id=0x181 + k % 8, data=bytes([k]) * 8))
        deadline = time.monotonic() + 5.0
        while rec.message_counts().get("/can/frames", 0) < 20 and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        notifier.stop()
        rx_bus.shutdown()
        tx_bus.shutdown()
    rec.close()
    frames = read_recording(tmp_path / "l.mcap").can_frames
    assert [f.data for f in frames] == [bytes([k]) * 8 for k in range(20)]
    assert all(f.direction is Direction.RX and f.bus_time_s > 0 for f in frames)
