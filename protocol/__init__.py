"""What goes over the CAN bus: CANopen CiA 301 + CiA 402 for the KYCT axis drives.

Imports nothing of dockctl's and never opens a bus. The specification is docs/protocol.md;
this package is its executable half:

* :mod:`dockctl.protocol.objects` -- object indices (``CONTROLWORD = 0x6040``, ...);
* :mod:`dockctl.protocol.od_table` / :mod:`dockctl.protocol.eds` -- the object dictionary and ``kyct_drive.eds``;
* :mod:`dockctl.protocol.joints` -- the joint table J1..J8 (node id, kind, unit, scaling, stage,
  pair, axis) and the pose field names;
* :mod:`dockctl.protocol.cobid` -- COB-IDs of the predefined connection set, node ids, host node id;
* :mod:`dockctl.protocol.cia402` -- states, modes, controlword/statusword bits, homing methods;
* :mod:`dockctl.protocol.pdo` -- PDO mappings and their codecs (setpoint, feedback, ...);
* :mod:`dockctl.protocol.frames` -- NMT, SYNC, heartbeat, EMCY codecs; :mod:`dockctl.protocol.sdo` expedited SDO;
* :mod:`dockctl.protocol.codec` -- ``decode(can_id, data)`` / ``encode(message)`` for all of them;
* :mod:`dockctl.protocol.emcy` -- EMCY codes, error register bits, reactions;
* :mod:`dockctl.protocol.scaling` -- counts <-> mm/deg per axis; :mod:`dockctl.protocol.timing` -- stream rules.
"""

from __future__ import annotations

from dockctl.protocol.cia402 import (
    Command,
    HomingMethod,
    HomingStatus,
    OpMode,
    State,
    homing_status,
    state_from_statusword,
    statusword_for,
)
from dockctl.protocol.cobid import DEFAULT_JOINT_NODE_IDS, HOST_NODE_ID, Function, cob_id, parse_cob_id
from dockctl.protocol.codec import MESSAGE_TYPES, Message, decode, encode
from dockctl.protocol.eds import EDS_PATH
from dockctl.protocol.emcy import EmcyCode, describe_emcy
from dockctl.protocol.errors import DecodeError, EncodeError, ProtocolError, ScalingError
from dockctl.protocol.joints import (
    JOINT_NAMES,
    JOINT_UNITS,
    JOINTS,
    POSE_FIELDS,
    Joint,
    JointKind,
    joint,
)
from dockctl.protocol.frames import ESTOP, Emcy, Heartbeat, NmtCommand, NmtCommandSpecifier, NmtState, Sync
from dockctl.protocol.pdo import (
    ControlPdo,
    DiagnosticsPdo,
    FeedbackPdo,
    SetpointFlags,
    SetpointPdo,
    StatusPdo,
    TargetPdo,
)
from dockctl.protocol.scaling import KYCT125_SCALING, KYCT140_SCALING, AxisKind, AxisScaling
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind, SdoResponse, SdoResponseKind

__all__ = [
    "DEFAULT_JOINT_NODE_IDS",
    "EDS_PATH",
    "ESTOP",
    "HOST_NODE_ID",
    "JOINTS",
    "JOINT_NAMES",
    "JOINT_UNITS",
    "POSE_FIELDS",
    "Joint",
    "JointKind",
    "KYCT125_SCALING",
    "KYCT140_SCALING",
    "MESSAGE_TYPES",
    "AxisKind",
    "AxisScaling",
    "Command",
    "ControlPdo",
    "DecodeError",
    "DiagnosticsPdo",
    "Emcy",
    "EmcyCode",
    "EncodeError",
    "FeedbackPdo",
    "Function",
    "Heartbeat",
    "HomingMethod",
    "HomingStatus",
    "Message",
    "NmtCommand",
    "NmtCommandSpecifier",
    "NmtState",
    "OpMode",
    "ProtocolError",
    "ScalingError",
    "SdoRequest",
    "SdoRequestKind",
    "SdoResponse",
    "SdoResponseKind",
    "SetpointFlags",
    "SetpointPdo",
    "State",
    "StatusPdo",
    "Sync",
    "TargetPdo",
    "cob_id",
    "decode",
    "describe_emcy",
    "encode",
    "homing_status",
    "joint",
    "parse_cob_id",
    "state_from_statusword",
    "statusword_for",
]
