"""The per-channel methods of the recorder: each formats its message(s) and hands the bytes to
``Recorder._write`` (``writer.py``), which owns the file, the lock and the live sinks.

The flat ``dockctl.*`` JSON is formatted outside the lock from precompiled templates
(``encode.py``); the ``foxglove.*`` messages come from foxglove-sdk's classes (``native.py``,
``scene.py``). The time fields and units are described in ``docs/recording.md``.
"""

from __future__ import annotations

import enum
import json
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import can
from dockctl.host.recording import channels as ch
from dockctl.host.recording import encode as enc
from dockctl.host.recording import native
from dockctl.host.recording.scene import frame_transforms, scene_update

_EVENT_KEYS = frozenset({"host_time_s", "kind", "reason", "state", "joint"})


class ChannelMethods:
    """Mixin of ``Recorder``: one public method per recorded message kind."""

    _clock_ns: Callable[[], int]
    _ids: dict[str, int]
    _setpoint_id: int
    _feedback_id: int
    _pose_id: int
    _can_id: int
    _setpoint_states_id: int
    _feedback_states_id: int

    def _write(self, channel_id: int, data: bytes, *, flush: bool = False,
               log_time_ns: int | None = None) -> None:
        raise NotImplementedError

    def _open_plan_channel(self, spec: ch.ChannelSpec) -> int | None:
        raise NotImplementedError

    def plan(self, plan: Mapping[str, Any]) -> None:
        """Record the plan summary on ``/plan`` (once per run), flushed at once.

        Args:
            plan: JSON-able summary (units in the key names): start/goal pose and joints,
                duration_s, objectives, etc. Enums, paths, numpy values and dataclasses are
                converted; NaN/inf become null.
        """
        data = enc.dumps(dict(plan), omit_missing=True)
        spec = ch.json_channel(ch.TOPIC_PLAN, ch.plan_schema(json.loads(data)))
        channel_id = self._open_plan_channel(spec)
        if channel_id is not None:
            self._write(channel_id, data, flush=True)

    def fit(self, fit: Mapping[str, Any]) -> None:
        """Record a position fit on ``/fit``, flushed at once: the current and goal poses, the
        per-point residuals and the Monte Carlo 1 sigma (``FitResult.to_json()``)."""
        data = enc.dumps(dict(fit), omit_missing=True)
        schema = dict(ch.plan_schema(json.loads(data)), title="dockctl.Fit",
                      description="A position fit from measured points (docs/fitting.md)")
        channel_id = self._open_plan_channel(ch.json_channel(ch.TOPIC_FIT, schema))
        if channel_id is not None:
            self._write(channel_id, data, flush=True)

    def setpoint(
        self, motion_time_s: float, host_time_s: float, positions: Sequence[float]
    ) -> None:
        """Record one setpoint of all joints on ``/joints/setpoint``.

        Args:
            motion_time_s: trajectory clock (s since the start of the profile).
            host_time_s: host monotonic time (s) at which the setpoint is due at the drives
                (send time + lookahead), i.e. the time base of feedback ``host_time_s``.
            positions: eight positions J1_mm, J2_mm, J3_mm, J4_deg, J5_mm ... J8_deg.

        Raises:
            ValueError: not eight positions.
        """
        if len(positions) != 8:
            raise ValueError(f"setpoint needs 8 joint positions, got {len(positions)}")
        values = (float(motion_time_s), float(host_time_s), time.monotonic(),
                  *map(float, positions))
        names = ("motion_time_s", "host_time_s", "sent_host_time_s", *ch.JOINT_FIELDS)
        self._joints(enc.SETPOINT_FMT, names, values, positions, self._setpoint_id,
                     self._setpoint_states_id)

    def feedback(
        self,
        drive_time_s: float,
        host_time_s: float,
        positions: Sequence[float],
        statuswords: Sequence[int],
    ) -> None:
        """Record the feedback of all drives on ``/joints/feedback``.

        Args:
            drive_time_s: the drives' clock of the sample (s).
            host_time_s: host monotonic time (s) when the feedback was received.
            positions: eight measured positions (J1_mm ... J8_deg).
            statuswords: eight CiA 402 statuswords (0x6041), in joint order.

        Raises:
            ValueError: not eight positions or statuswords.
        """
        if len(positions) != 8 or len(statuswords) != 8:
            raise ValueError("feedback needs 8 positions and 8 statuswords")
        values = (float(drive_time_s), float(host_time_s), *map(float, positions),
                  *map(int, statuswords))
        names = ("drive_time_s", "host_time_s", *ch.JOINT_FIELDS, *ch.STATUSWORD_FIELDS)
        self._joints(enc.FEEDBACK_FMT, names, values, positions, self._feedback_id,
                     self._feedback_states_id)

    def _joints(self, fmt: str, names: Sequence[str], values: Sequence[float], positions:
                Sequence[float], channel_id: int, states_id: int) -> None:
        """One joint record: the JSON line (``fmt`` unless a value is not finite) and its
        ``sensor_msgs/JointState`` twin, both at one log time."""
        text = fmt % tuple(values)
        if enc.nonfinite(text):
            data = enc.dumps(dict(zip(names, values, strict=True)), omit_missing=True)
        else:
            data = text.encode()
        now_ns = self._clock_ns()
        self._write(channel_id, data, log_time_ns=now_ns)
        self._write(states_id, native.joint_states(now_ns, positions), log_time_ns=now_ns)

    def pose(self, host_time_s: float, pose: Sequence[float], residual_mm: float) -> None:
        """Record the forward-kinematics pose on ``/pose/feedback``.

        Args:
            host_time_s: host monotonic time (s) of the feedback the pose was computed from.
            pose: ``[x_mm, y_mm, z_mm, yaw_deg, pitch_deg, roll_deg]``.
            residual_mm: consistency residual of the over-determined forward kinematics (mm).

        Raises:
            ValueError: the pose is not 6 numbers.
        """
        if len(pose) != 6:
            raise ValueError(f"pose needs 6 values, got {len(pose)}")
        values = (float(host_time_s), *map(float, pose), float(residual_mm))
        text = enc.POSE_FMT % values
        if enc.nonfinite(text):
            names = ["host_time_s", *ch.POSE_FIELDS, "residual_mm"]
            data = enc.dumps(dict(zip(names, values, strict=True)), omit_missing=True)
            self._write(self._pose_id, data)
            return
        self._write(self._pose_id, text.encode())

    def event(
        self,
        kind: ch.EventKind,
        reason: str = "",
        *,
        state: Any = None,
        joint: str | None = None,
        host_time_s: float | None = None,
        **fields: Any,
    ) -> None:
        """Record an event on ``/events`` and flush it to disk at once.

        Args:
            kind: what happened (``EventKind``).
            reason: why, in words ("setpoint underrun", "following error J3 2.1 mm > 1.0 mm").
            state: the machine state, if the event is a state change (an Enum is stored by
                value, or by name if its value is not a string).
            joint: the joint concerned ("J1".."J8"), if any.
            host_time_s: host monotonic time (s); default now.
            **fields: extra JSON-able fields, units in their names (e.g. ``latency_ms=12.5``).

        Raises:
            TypeError: ``kind`` is not an ``EventKind``.
        """
        if not isinstance(kind, ch.EventKind):
            raise TypeError(f"event kind must be an EventKind, got {kind!r}")
        if isinstance(state, enum.Enum):
            state = state.value if isinstance(state.value, str) else state.name
        body = {
            "host_time_s": time.monotonic() if host_time_s is None else float(host_time_s),
            "kind": kind.value,
            "reason": str(reason),
            "state": "" if state is None else str(state),
            "joint": joint or "",
            **fields,
        }
        data = enc.dumps(body, omit_missing=True)  # latency_ms=None: left out, never null
        extra = {k: v for k, v in json.loads(data).items() if k not in _EVENT_KEYS}
        now_ns = self._clock_ns()
        log = native.log_message(now_ns, kind, body["reason"], body["state"], body["joint"], extra)
        self._write(self._ids[ch.TOPIC_EVENTS], data, log_time_ns=now_ns)
        self._write(self._ids[ch.TOPIC_LOG], log, flush=True, log_time_ns=now_ns)

    def can_frame(
        self, msg: can.Message, direction: ch.Direction, host_time_s: float | None = None
    ) -> None:
        """Record one CAN frame, byte-exact, on ``/can/frames``.

        Args:
            msg: the python-can message as sent or received.
            direction: ``Direction.TX`` (sent by the host) or ``Direction.RX``.
            host_time_s: host monotonic time (s); default now.
        """
        text = enc.CAN_FMT % (
            time.monotonic() if host_time_s is None else float(host_time_s),
            float(msg.timestamp or 0.0),
            direction.value,
            msg.arbitration_id,
            enc.BOOL[bool(msg.is_extended_id)],
            enc.BOOL[bool(msg.is_remote_frame)],
            enc.BOOL[bool(msg.is_error_frame)],
            enc.BOOL[bool(msg.is_fd)],
            enc.BOOL[bool(msg.bitrate_switch)],
            msg.dlc,
            bytes(msg.data).hex() if msg.data else "",
        )
        self._write(self._can_id, text.encode())

    def scene(
        self,
        pose: Sequence[float],
        support_points_mm: Sequence[Sequence[float]],
        goal_pose: Sequence[float] | None = None,
    ) -> None:
        """Record ``foxglove.SceneUpdate`` on ``/scene`` and ``foxglove.FrameTransforms`` on
        ``/tf`` (call it at about 10 Hz, any time: homing, jogs and docks alike).

        Args:
            pose: measured pose ``[x_mm, y_mm, z_mm, yaw_deg, pitch_deg, roll_deg]``.
            support_points_mm: the two support points (x, y, z) in mm, world frame.
            goal_pose: the goal pose (same layout), drawn translucent; None to omit.
        """
        log_time_ns = self._clock_ns()
        scene = scene_update(log_time_ns, pose, support_points_mm, goal_pose).encode()
        frames = frame_transforms(log_time_ns, pose, support_points_mm, goal_pose).encode()
        self._write(self._ids[ch.TOPIC_SCENE], scene, log_time_ns=log_time_ns)
        self._write(self._ids[ch.TOPIC_TF], frames, log_time_ns=log_time_ns)

    def stream_health(
        self,
        host_time_s: float,
        motion_time_s: float,
        receive_backlog_s: float,
        stream_margin_s: float,
        sent_slot: int,
        drive_slot: float,
    ) -> None:
        """Record how the stream keeps ahead of the drives on ``/stream/health``.

        Args:
            host_time_s: host monotonic time (s) of the check.
            motion_time_s: trajectory clock (s) of the slot being sent.
            receive_backlog_s: how far the receive thread lags the frames' timestamps (s).
            stream_margin_s: setpoints queued ahead of the drives' clock (s); inf once the
                last slot is sent (left out of the message).
            sent_slot: the last slot index sent.
            drive_slot: the slot index the drives report.
        """
        body = {
            "host_time_s": float(host_time_s),
            "motion_time_s": float(motion_time_s),
            "receive_backlog_s": float(receive_backlog_s),
            "stream_margin_s": float(stream_margin_s),
            "sent_slot": int(sent_slot),
            "drive_slot": float(drive_slot),
        }
        self._write(self._ids[ch.TOPIC_HEALTH], enc.dumps(body, omit_missing=True))

