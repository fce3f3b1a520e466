"""Topics, field names and JSON schemas of a dockctl MCAP recording.

One place names every channel and every field, so the writer, the reader, the CLI and the docs
(`docs/recording.md`) cannot drift apart. Units are in every field name (mm, deg, s); Foxglove's
``foxglove.SceneUpdate`` on ``/scene`` is the one exception, it is in metres by its own convention.
"""

from __future__ import annotations

import enum
import json
from functools import cache
from importlib import resources
from typing import Any

JOINT_FIELDS: tuple[str, ...] = (
    "J1_mm",
    "J2_mm",
    "J3_mm",
    "J4_deg",
    "J5_mm",
    "J6_mm",
    "J7_mm",
    "J8_deg",
)
"""The eight joint position fields, in joint order (J1 feed, J2 lateral, J3 lift, J4 roll of
stage 1; J5–J8 the same for stage 2)."""

JOINT_NAMES: tuple[str, ...] = tuple(f.split("_")[0] for f in JOINT_FIELDS)
STATUSWORD_FIELDS: tuple[str, ...] = tuple(f"{j}_statusword" for j in JOINT_NAMES)
POSE_FIELDS: tuple[str, ...] = ("x_mm", "y_mm", "z_mm", "yaw_deg", "pitch_deg", "roll_deg")

TOPIC_PLAN = "/plan"
TOPIC_SETPOINT = "/joints/setpoint"
TOPIC_FEEDBACK = "/joints/feedback"
TOPIC_POSE = "/pose/feedback"
TOPIC_EVENTS = "/events"
TOPIC_CAN = "/can/frames"
TOPIC_SCENE = "/scene"
TOPIC_HEALTH = "/stream/health"

SCENE_SCHEMA_NAME = "foxglove.SceneUpdate"


class EventKind(enum.Enum):
    """What an ``/events`` message reports; the JSON field ``kind`` holds the value."""

    STATE = "state"  # machine state change (connected, enabled, homed, moving, estop...)
    ESTOP = "estop"  # an e-stop was triggered, with its reason (and joint, if one)
    FAULT = "fault"  # a drive fault or EMCY
    HOMING = "homing"  # homing progress or result of a joint
    MOTION = "motion"  # motion started, finished, verified
    WARNING = "warning"  # something noteworthy that did not stop the machine
    INFO = "info"  # anything else


class Direction(enum.Enum):
    """Whether a CAN frame was sent (tx) or received (rx) by the host."""

    TX = "tx"
    RX = "rx"


def _number(description: str) -> dict[str, Any]:
    return {"type": "number", "description": description}


def _joint_props(what: str) -> dict[str, Any]:
    props: dict[str, Any] = {}
    for field in JOINT_FIELDS:
        unit = "mm" if field.endswith("_mm") else "deg"
        props[field] = _number(f"{field.split('_')[0]} {what} ({unit})")
    return props


def _object(title: str, description: str, props: dict[str, Any], required: list[str]) -> dict:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": props,
        "required": required,
    }


PLAN_SCHEMA = {
    "title": "dockctl.Plan",
    "description": "The plan summary, recorded once at the start (free-form object; "
    "units in the key names)",
    "type": "object",
    "properties": {},  # Foxglove's JSON-schema parser needs "properties" on every object
    "additionalProperties": True,
}

SETPOINT_SCHEMA = _object(
    "dockctl.JointSetpoint",
    "One setpoint of all eight joints as streamed to the drives",
    {
        "motion_time_s": _number("Trajectory clock: seconds since the start of the profile"),
        "host_time_s": _number(
            "Host monotonic clock (s) at which the setpoint is due at the drives "
            "(the same base as /joints/feedback host_time_s)"
        ),
        "sent_host_time_s": _number("Host monotonic clock (s) when the setpoint was recorded/sent"),
        **_joint_props("setpoint"),
    },
    ["motion_time_s", "host_time_s", *JOINT_FIELDS],
)

FEEDBACK_SCHEMA = _object(
    "dockctl.JointFeedback",
    "Measured positions and CiA 402 statuswords of all eight drives",
    {
        "drive_time_s": _number("Drive clock (s) of the sample, as reported by the drives"),
        "host_time_s": _number("Host monotonic clock (s) when the feedback was received"),
        **_joint_props("measured position"),
        **{
            f: {"type": "integer", "minimum": 0, "maximum": 65535, "description": "CiA 402 0x6041"}
            for f in STATUSWORD_FIELDS
        },
    },
    ["drive_time_s", "host_time_s", *JOINT_FIELDS, *STATUSWORD_FIELDS],
)

POSE_SCHEMA = _object(
    "dockctl.PoseFeedback",
    "Segment pose from forward kinematics of the feedback; R = Rz(yaw)·Ry(pitch)·Rx(roll)",
    {
        "host_time_s": _number("Host monotonic clock (s) of the feedback the pose comes from"),
        "x_mm": _number("Segment centre x (mm), docking direction"),
        "y_mm": _number("Segment centre y (mm), lateral"),
        "z_mm": _number("Segment centre z (mm), up"),
        "yaw_deg": _number("Rotation about z (deg)"),
        "pitch_deg": _number("Rotation about y (deg)"),
        "roll_deg": _number("Rotation about x (deg)"),
        "residual_mm": _number(
            "Consistency residual of the over-determined forward kinematics (mm)"
        ),
    },
    ["host_time_s", *POSE_FIELDS, "residual_mm"],
)

EVENT_SCHEMA = {
    **_object(
        "dockctl.Event",
        "A state change, e-stop, fault or other event; extra fields carry their unit in the name",
        {
            "host_time_s": _number("Host monotonic clock (s) of the event"),
            "kind": {"type": "string", "enum": [k.value for k in EventKind]},
            "reason": {"type": "string", "description": "Why, in words (empty if none)"},
            # Foxglove supports no "null" type: "" stands for "none"
            "state": {"type": "string", "description": "Machine state, or empty"},
            "joint": {"type": "string", "description": "Joint concerned (J1..J8), or empty"},
        },
        ["host_time_s", "kind", "reason", "state", "joint"],
    ),
    "additionalProperties": True,
}

CAN_SCHEMA = _object(
    "dockctl.CanFrame",
    "One CAN frame sent (tx) or received (rx) by the host, byte-exact",
    {
        "host_time_s": _number("Host monotonic clock (s) when the frame was recorded"),
        "bus_time_s": _number("python-can Message.timestamp (s) of the bus (0 if unset)"),
        "direction": {"type": "string", "enum": [d.value for d in Direction]},
        "arbitration_id": {"type": "integer", "minimum": 0, "maximum": 0x1FFFFFFF},
        "is_extended_id": {"type": "boolean"},
        "is_remote_frame": {"type": "boolean"},
        "is_error_frame": {"type": "boolean"},
        "is_fd": {"type": "boolean"},
        "bitrate_switch": {"type": "boolean"},
        "dlc": {"type": "integer", "minimum": 0, "maximum": 64},
        "data_hex": {"type": "string", "description": "Payload as lower-case hex, 2 chars/byte"},
    },
    ["host_time_s", "bus_time_s", "direction", "arbitration_id", "dlc", "data_hex"],
)


HEALTH_SCHEMA = _object(
    "dockctl.StreamHealth",
    "How far ahead of the drives the stream is, and how late the host handles frames",
    {
        "host_time_s": _number("Host monotonic clock (s)"),
        "motion_time_s": _number("Trajectory clock (s) since the start SYNC"),
        "receive_backlog_s": _number("Handling time minus frame timestamp of the newest frame (s)"),
        "stream_margin_s": _number("Due time of the last slot sent minus now, slowest drive (s)"),
        "sent_slot": {"type": "integer", "description": "Highest slot sent"},
        "drive_slot": _number("Slot the slowest drive applies now (estimated from its counter)"),
    },
    ["host_time_s", "motion_time_s", "receive_backlog_s", "stream_margin_s", "sent_slot",
     "drive_slot"],
)


@cache
def scene_update_schema_text() -> str:
    """The shipped ``foxglove.SceneUpdate`` JSON schema, as text.

    Returns:
        The contents of ``host/recording/schemas/foxglove.SceneUpdate.json``.
    """
    path = resources.files("dockctl.host.recording") / "schemas" / f"{SCENE_SCHEMA_NAME}.json"
    return path.read_text(encoding="utf-8")


def channel_schemas() -> dict[str, tuple[str, bytes]]:
    """Every topic with its schema name and JSON-schema bytes, in registration order."""
    own = {
        TOPIC_PLAN: PLAN_SCHEMA,
        TOPIC_SETPOINT: SETPOINT_SCHEMA,
        TOPIC_FEEDBACK: FEEDBACK_SCHEMA,
        TOPIC_POSE: POSE_SCHEMA,
        TOPIC_EVENTS: EVENT_SCHEMA,
        TOPIC_CAN: CAN_SCHEMA,
        TOPIC_HEALTH: HEALTH_SCHEMA,
    }
    out = {t: (s["title"], json.dumps(s).encode()) for t, s in own.items()}
    out[TOPIC_SCENE] = (SCENE_SCHEMA_NAME, scene_update_schema_text().encode())
    return out
