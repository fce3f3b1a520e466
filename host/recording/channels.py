"""Topics, field names and JSON schemas of a dockctl MCAP recording.

One place names every channel and every field, so the writer, the reader, the CLI and the docs
(`docs/recording.md`) cannot drift apart. Units are in every field name (mm, deg, s) of the flat
``dockctl.*`` JSON channels. The ``foxglove.*`` channels are protobuf messages built with
foxglove-sdk's official classes, their schemas taken from foxglove-sdk (never copied by hand),
and they follow Foxglove's conventions: metres and radians.
"""

from __future__ import annotations

import dataclasses
import enum
import json
from typing import Any

from dockctl.protocol.joints import JOINT_NAMES, JOINTS, POSE_FIELDS, POSE_TABLE
from foxglove.messages import FrameTransforms, JointStates, Log, SceneUpdate

JOINT_FIELDS: tuple[str, ...] = tuple(f"{j.name}_{j.unit}" for j in JOINTS)
"""The eight joint position fields, in joint order (``J1_mm`` … ``J4_deg``, ``J5_mm`` …
``J8_deg``: J1 feed, J2 lateral, J3 lift, J4 roll of stage 1; J5–J8 the same for stage 2),
from the joint table."""

STATUSWORD_FIELDS: tuple[str, ...] = tuple(f"{j}_statusword" for j in JOINT_NAMES)

FORMAT_VERSION = 2
"""The recording format, ``format_version`` of the ``dockctl`` metadata record. 2: every pose
key in the file (``/pose/feedback``, the ``/plan`` and ``/fit`` summaries, the ``config``
record's ``zero_pose``) is one of :data:`POSE_FIELDS`. 1 (no ``format_version``; the shipped
``recordings/demo-dock.mcap``): the same channels and fields, except that the ``/plan`` and
``/fit`` summaries and ``config`` spelled the angles ``alpha_deg``, ``beta_deg``, ``gamma_deg``;
nothing that replays or compares reads those, so both are read alike."""

TOPIC_PLAN = "/plan"
TOPIC_SETPOINT = "/joints/setpoint"
TOPIC_FEEDBACK = "/joints/feedback"
TOPIC_POSE = "/pose/feedback"
TOPIC_EVENTS = "/events"
TOPIC_CAN = "/can/frames"
TOPIC_SCENE = "/scene"
TOPIC_LOG = "/log"
TOPIC_TF = "/tf"
TOPIC_SETPOINT_STATES = "/joints/setpoint/states"
TOPIC_FEEDBACK_STATES = "/joints/feedback/states"
TOPIC_HEALTH = "/stream/health"
TOPIC_FIT = "/fit"

SCENE_SCHEMA_NAME = "foxglove.SceneUpdate"


@dataclasses.dataclass(frozen=True)
class ChannelSpec:
    """One channel as the MCAP file and the live server declare it.

    Attributes:
        topic: the topic.
        schema_name: ``dockctl.*`` or the Foxglove schema name (``foxglove.Log``).
        schema_encoding: ``jsonschema`` or ``protobuf``.
        schema_data: the schema (JSON-schema text, or a protobuf ``FileDescriptorSet``).
        message_encoding: ``json`` or ``protobuf``.
    """

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str


def json_channel(topic: str, schema: dict[str, Any]) -> ChannelSpec:
    """A ``json`` channel with its JSON schema (its ``title`` is the schema name)."""
    return ChannelSpec(topic, schema["title"], "jsonschema", json.dumps(schema).encode(), "json")


def foxglove_channel(topic: str, message_class: Any) -> ChannelSpec:
    """A ``protobuf`` channel of a foxglove-sdk message class, with the SDK's own schema."""
    schema = message_class.get_schema()
    return ChannelSpec(topic, schema.name, schema.encoding, bytes(schema.data), "protobuf")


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
    for field, joint in zip(JOINT_FIELDS, JOINTS, strict=True):
        props[field] = _number(f"{joint.name} {what} ({joint.unit})")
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
    ["motion_time_s", "host_time_s"],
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
    ["drive_time_s", "host_time_s", *STATUSWORD_FIELDS],
)

POSE_SCHEMA = _object(
    "dockctl.PoseFeedback",
    "Segment pose from forward kinematics of the feedback; R = Rz(yaw)·Ry(pitch)·Rx(roll)",
    {
        "host_time_s": _number("Host monotonic clock (s) of the feedback the pose comes from"),
        **{f.name: _number(f.meaning[0].upper() + f.meaning[1:]) for f in POSE_TABLE},
        "residual_mm": _number(
            "Consistency residual of the over-determined forward kinematics (mm)"
        ),
    },
    ["host_time_s"],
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
    "How far the stream runs ahead of the drives, once per streaming period",
    {
        "host_time_s": _number("Host monotonic clock (s) of the check"),
        "motion_time_s": _number("Trajectory clock (s) of the slot being sent"),
        "receive_backlog_s": _number(
            "How far the receive thread lags the frames' own timestamps (s)"
        ),
        "stream_margin_s": _number("Setpoints queued ahead of the drives' clock (s)"),
        "sent_slot": {"type": "integer", "description": "Last slot index sent"},
        "drive_slot": _number("Slot the slowest drive applies now (estimated from its counter)"),
    },
    ["host_time_s"],
)


def plan_schema(plan: Any) -> dict[str, Any]:
    """A JSON schema with every field of this plan summary, so that Foxglove can plot them.

    Args:
        plan: the summary as decoded JSON (no None values: they are omitted when written).

    Returns:
        ``dockctl.Plan`` with a typed ``properties`` entry for every key (objects and arrays
        nested), ``additionalProperties`` allowed.
    """
    schema = _infer(plan)
    schema.update(title="dockctl.Plan", description=PLAN_SCHEMA["description"])
    schema["additionalProperties"] = True
    return schema


def _infer(value: Any) -> dict[str, Any]:
    if isinstance(value, bool):
        return {"type": "boolean"}
    if isinstance(value, int):
        return {"type": "integer"}
    if isinstance(value, float):
        return {"type": "number"}
    if isinstance(value, str):
        return {"type": "string"}
    if isinstance(value, list):
        kinds = {json.dumps(_infer(v), sort_keys=True) for v in value}
        if len(kinds) == 1:
            return {"type": "array", "items": _infer(value[0])}
        if kinds <= {'{"type": "integer"}', '{"type": "number"}'}:
            return {"type": "array", "items": {"type": "number"}}
        return {"type": "array"}  # empty or mixed: no item type to promise
    if isinstance(value, dict):
        return {"type": "object", "properties": {str(k): _infer(v) for k, v in value.items()}}
    raise TypeError(f"cannot describe a {type(value).__name__} in a JSON schema")


def channel_schemas() -> dict[str, ChannelSpec]:
    """Every channel opened with the file, in registration order (``/plan`` comes with the
    plan, its schema made from the summary's fields)."""
    own = {
        TOPIC_SETPOINT: SETPOINT_SCHEMA,
        TOPIC_FEEDBACK: FEEDBACK_SCHEMA,
        TOPIC_POSE: POSE_SCHEMA,
        TOPIC_EVENTS: EVENT_SCHEMA,
        TOPIC_CAN: CAN_SCHEMA,
        TOPIC_HEALTH: HEALTH_SCHEMA,
    }
    out = {topic: json_channel(topic, schema) for topic, schema in own.items()}
    for topic, cls in (
        (TOPIC_SCENE, SceneUpdate),
        (TOPIC_TF, FrameTransforms),
        (TOPIC_LOG, Log),
        (TOPIC_SETPOINT_STATES, JointStates),
        (TOPIC_FEEDBACK_STATES, JointStates),
    ):
        out[topic] = foxglove_channel(topic, cls)
    return out
