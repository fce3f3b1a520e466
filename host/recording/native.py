"""Foxglove-native messages of the recording besides the 3D scene: ``foxglove.Log`` for
``/events`` and ``foxglove.JointStates`` for the joints, built with foxglove-sdk's classes.

``foxglove.JointStates`` follows Foxglove's (ROS's) convention: positions in metres (linear
joints) and radians (the roll joints J4, J8); the flat ``dockctl.*`` channels keep mm and deg.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from dockctl.host.recording.channels import JOINT_FIELDS, EventKind
from dockctl.protocol.joints import JOINT_NAMES
from foxglove.messages import JointState, JointStates, Log, LogLevel, Timestamp

LOG_LEVELS: dict[EventKind, LogLevel] = {
    EventKind.ESTOP: LogLevel.Error,
    EventKind.FAULT: LogLevel.Error,
    EventKind.WARNING: LogLevel.Warning,
    EventKind.STATE: LogLevel.Info,
    EventKind.HOMING: LogLevel.Info,
    EventKind.MOTION: LogLevel.Info,
    EventKind.INFO: LogLevel.Info,
}
"""The ``foxglove.Log`` level of each event kind."""

_TO_SI = tuple(1e-3 if f.endswith("_mm") else math.pi / 180.0 for f in JOINT_FIELDS)


def _stamp(log_time_ns: int) -> Timestamp:
    return Timestamp(sec=log_time_ns // 1_000_000_000, nsec=log_time_ns % 1_000_000_000)


def joint_states(log_time_ns: int, positions: Sequence[float]) -> bytes:
    """``foxglove.JointStates`` of the eight joints (m / rad), encoded.

    Args:
        log_time_ns: the message time (UTC ns).
        positions: eight positions ``J1_mm ... J8_deg``.
    """
    joints = [
        JointState(name=name, position=float(value) * scale)
        for name, value, scale in zip(JOINT_NAMES, positions, _TO_SI, strict=True)
    ]
    return JointStates(timestamp=_stamp(log_time_ns), joints=joints).encode()


def log_message(log_time_ns: int, kind: EventKind, reason: str, state: str, joint: str,
                extra: dict) -> bytes:
    """``foxglove.Log`` of one event, its level by kind, encoded.

    The message reads ``reason (state=…, joint=…, extra fields)``; ``name`` is
    ``dockctl.<kind>`` so the Log panel can filter by kind.
    """
    details = [f"state={state}"] if state else []
    details += [f"joint={joint}"] if joint else []
    details += [f"{k}={v}" for k, v in extra.items()]
    text = reason or kind.value
    if details:
        text = f"{text} ({', '.join(details)})"
    return Log(timestamp=_stamp(log_time_ns), level=LOG_LEVELS[kind], message=text,
               name=f"dockctl.{kind.value}").encode()
