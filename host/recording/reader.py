"""Read a dockctl MCAP recording back, salvaging what a killed writer left behind.

The file is always read sequentially with mcap's ``StreamReader`` (the non-seeking reader): a
finalised file ends with its footer, a truncated one (SIGKILL, power cut, full disk) ends in
the middle of a record, and everything before the first damaged record — every complete chunk —
is kept. Chunk CRCs are checked, so a damaged chunk is never half-read.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import can
import numpy as np
from dockctl.host.recording import channels as ch
from dockctl.host.recording.errors import RecordingError
from dockctl.host.recording.scan import RecordScan


class _Series:
    """A channel as arrays: as many rows as log times."""

    log_time_ns: np.ndarray  # a field of each series

    def __len__(self) -> int:
        return len(self.log_time_ns)


@dataclasses.dataclass(frozen=True)
class SetpointSeries(_Series):
    """``/joints/setpoint`` as arrays (N rows, log order).

    Attributes:
        log_time_ns: UTC wall-clock log time (ns), shape (N,).
        motion_time_s: trajectory clock (s), shape (N,).
        host_time_s: host monotonic time the setpoint is due (s), shape (N,).
        positions: (N, 8), columns ``JOINT_FIELDS`` (mm / deg).
    """

    log_time_ns: np.ndarray
    motion_time_s: np.ndarray
    host_time_s: np.ndarray
    positions: np.ndarray

@dataclasses.dataclass(frozen=True)
class FeedbackSeries(_Series):
    """``/joints/feedback`` as arrays (N rows, log order).

    Attributes:
        log_time_ns: UTC wall-clock log time (ns), shape (N,).
        drive_time_s: drive clock (s), shape (N,).
        host_time_s: host monotonic receive time (s), shape (N,).
        positions: (N, 8), columns ``JOINT_FIELDS`` (mm / deg).
        statuswords: (N, 8) integers, CiA 402 0x6041 per joint.
    """

    log_time_ns: np.ndarray
    drive_time_s: np.ndarray
    host_time_s: np.ndarray
    positions: np.ndarray
    statuswords: np.ndarray

@dataclasses.dataclass(frozen=True)
class PoseSeries(_Series):
    """``/pose/feedback`` as arrays (N rows, log order).

    Attributes:
        log_time_ns: UTC wall-clock log time (ns), shape (N,).
        host_time_s: host monotonic time of the feedback (s), shape (N,).
        poses: (N, 6), columns ``POSE_FIELDS`` (mm / deg).
        residual_mm: forward-kinematics consistency residual (mm), shape (N,).
    """

    log_time_ns: np.ndarray
    host_time_s: np.ndarray
    poses: np.ndarray
    residual_mm: np.ndarray

@dataclasses.dataclass(frozen=True)
class RecordedEvent:
    """One ``/events`` message."""

    log_time_ns: int
    host_time_s: float | None
    kind: str
    reason: str
    state: str | None
    joint: str | None
    fields: Mapping[str, Any]

    def signature(self) -> tuple[str, str | None, str, str | None]:
        """What identifies the event across runs (kind, state, reason, joint), time left out."""
        return (self.kind, self.state, self.reason, self.joint)


@dataclasses.dataclass(frozen=True)
class RecordedFrame:
    """One ``/can/frames`` message: a CAN frame, byte-exact."""

    log_time_ns: int
    host_time_s: float
    bus_time_s: float
    direction: ch.Direction
    arbitration_id: int
    is_extended_id: bool
    is_remote_frame: bool
    is_error_frame: bool
    is_fd: bool
    bitrate_switch: bool
    dlc: int
    data: bytes

    def to_message(self, timestamp_s: float = 0.0, is_rx: bool = True,
                   channel: int | None = None) -> can.Message:
        """The frame as a python-can message (for sending it again, or for a CAN log file);
        ``is_rx`` and ``channel`` as python-can spells them (its defaults)."""
        return can.Message(
            timestamp=timestamp_s,
            arbitration_id=self.arbitration_id,
            is_extended_id=self.is_extended_id,
            is_remote_frame=self.is_remote_frame,
            is_error_frame=self.is_error_frame,
            is_fd=self.is_fd,
            bitrate_switch=self.bitrate_switch,
            dlc=self.dlc,
            data=self.data,
            is_rx=is_rx,
            channel=channel,
        )


@dataclasses.dataclass(frozen=True)
class Recording:
    """A recording read back.

    Attributes:
        path: the file.
        metadata: MCAP metadata records, name → {key: value} (``dockctl``, ``config``).
        plan: the ``/plan`` message, or None.
        setpoints, feedback, poses: the joint and pose series.
        events: ``/events`` in log order.
        can_frames: ``/can/frames`` in log order (empty if not requested).
        scenes: ``/scene`` messages in log order (empty if not requested): the encoded
            ``foxglove.SceneUpdate`` protobuf bytes (JSON dicts in recordings made before
            the scene was protobuf).
        channel_counts: messages read per topic (all topics, requested or not).
        start_time_ns, end_time_ns: first and last log time (ns; 0 if no messages).
        salvaged: True if the file did not end cleanly (no footer): only what was read is kept.
        salvage_reason: why reading stopped early, or None.
        messages_read: messages read in total.
        bytes_read: bytes of the file up to the last complete record.
        size_bytes: file size.
    """

    path: Path
    metadata: Mapping[str, Mapping[str, str]]
    plan: Mapping[str, Any] | None
    setpoints: SetpointSeries
    feedback: FeedbackSeries
    poses: PoseSeries
    events: tuple[RecordedEvent, ...]
    can_frames: tuple[RecordedFrame, ...]
    scenes: tuple[Mapping[str, Any], ...]
    channel_counts: Mapping[str, int]
    start_time_ns: int
    end_time_ns: int
    salvaged: bool
    salvage_reason: str | None
    messages_read: int
    bytes_read: int
    size_bytes: int

    @property
    def duration_s(self) -> float:
        """Time from the first to the last message (s, log time)."""
        return (self.end_time_ns - self.start_time_ns) * 1e-9

    @property
    def format_version(self) -> int:
        """The recording format (:data:`channels.FORMAT_VERSION`); 1 when the metadata does not
        say (recordings made before the version was written)."""
        return _format_version(self.metadata, self.path)

    @property
    def config(self) -> dict[str, Any]:
        """The configuration from the metadata, JSON values decoded."""
        return {k: json.loads(v) for k, v in self.metadata.get("config", {}).items()}


ALL_TOPICS = (
    ch.TOPIC_PLAN,
    ch.TOPIC_SETPOINT,
    ch.TOPIC_FEEDBACK,
    ch.TOPIC_POSE,
    ch.TOPIC_EVENTS,
    ch.TOPIC_CAN,
    ch.TOPIC_SCENE,
)


def read_recording(path: str | Path, topics: Collection[str] | None = None) -> Recording:
    """Read a recording, salvaging a truncated or damaged file.

    Args:
        path: the MCAP file.
        topics: topics to decode (default all); others are only counted. Leaving out
            ``/can/frames`` and ``/scene`` makes long files much faster to read.

    Returns:
        The ``Recording``; ``salvaged`` says whether the file was incomplete.

    Raises:
        RecordingError: the file is missing, unreadable, not an MCAP file, or damaged before
            its first record.
    """
    path = Path(path)
    wanted = set(ALL_TOPICS if topics is None else topics)
    try:
        stream = open(path, "rb")  # noqa: SIM115 - closed below
    except OSError as err:
        raise RecordingError(f"cannot open recording {path}: {err.strerror or err}") from err
    with stream:
        scan = RecordScan(ALL_TOPICS, wanted, path.stat().st_size)
        scan.read(stream, path)
    try:
        rows = scan.rows
        if scan.encodings.get(ch.TOPIC_SCENE, "json") != "json":  # foxglove-sdk protobuf: raw
            rows[ch.TOPIC_SCENE] = [(t, _Raw(d)) for t, d in rows[ch.TOPIC_SCENE]]
        return _build(path, scan)
    except (ValueError, KeyError, TypeError) as err:
        raise RecordingError(f"{path}: a message does not match its schema ({err})") from err


def _decode(rows: list[tuple[int, Any]]) -> tuple[np.ndarray, list[dict[str, Any]]]:
    times = np.fromiter((t for t, _ in rows), dtype=np.int64, count=len(rows))
    return times, [json.loads(data) for _, data in rows]


def _column(msgs: list[dict[str, Any]], name: str) -> np.ndarray:
    return np.array([np.nan if m.get(name) is None else m[name] for m in msgs], dtype=float)


def _matrix(msgs: list[dict[str, Any]], names: tuple[str, ...], dtype: type = float) -> np.ndarray:
    if dtype is float:
        rows = [[np.nan if m.get(n) is None else m[n] for n in names] for m in msgs]
    else:
        rows = [[m[n] for n in names] for m in msgs]
    return np.array(rows, dtype=dtype).reshape(len(msgs), len(names))


def _format_version(metadata: Mapping[str, Mapping[str, str]], path: Path) -> int:
    """``format_version`` of the ``dockctl`` record (1 if absent).

    Raises:
        RecordingError: not an integer, or newer than this dockctl reads (one line).
    """
    text = metadata.get("dockctl", {}).get("format_version", "1")
    try:
        version = int(text)
    except ValueError:
        raise RecordingError(f"{path}: format_version {text!r} is not an integer") from None
    if not 1 <= version <= ch.FORMAT_VERSION:
        raise RecordingError(f"{path}: recording format_version {version}; this dockctl reads "
                             f"1..{ch.FORMAT_VERSION}")
    return version


def _build(path: Path, scan: RecordScan) -> Recording:
    _format_version(scan.metadata, path)  # refused before anything is built from it
    rows = scan.rows
    plan_rows = rows[ch.TOPIC_PLAN]
    return Recording(
        path=path,
        metadata=scan.metadata,
        plan=json.loads(plan_rows[0][1]) if plan_rows else None,
        setpoints=_setpoints(rows[ch.TOPIC_SETPOINT]),
        feedback=_feedback(rows[ch.TOPIC_FEEDBACK]),
        poses=_poses(rows[ch.TOPIC_POSE]),
        events=_events(rows[ch.TOPIC_EVENTS]),
        can_frames=_frames(rows[ch.TOPIC_CAN]),
        scenes=tuple(bytes(data) if isinstance(data, _Raw) else json.loads(data)
                     for _, data in rows[ch.TOPIC_SCENE]),
        channel_counts=scan.counts,
        start_time_ns=scan.first_ns or 0,
        end_time_ns=scan.last_ns or 0,
        salvaged=scan.reason is not None,
        salvage_reason=scan.reason,
        messages_read=sum(scan.counts.values()),
        bytes_read=scan.good_offset,
        size_bytes=scan.size,
    )


def _setpoints(rows: list[tuple[int, Any]]) -> SetpointSeries:
    t, msgs = _decode(rows)
    return SetpointSeries(t, _column(msgs, "motion_time_s"), _column(msgs, "host_time_s"),
                          _matrix(msgs, ch.JOINT_FIELDS))


def _feedback(rows: list[tuple[int, Any]]) -> FeedbackSeries:
    t, msgs = _decode(rows)
    return FeedbackSeries(t, _column(msgs, "drive_time_s"), _column(msgs, "host_time_s"),
                          _matrix(msgs, ch.JOINT_FIELDS),
                          _matrix(msgs, ch.STATUSWORD_FIELDS, dtype=np.int64))


def _poses(rows: list[tuple[int, Any]]) -> PoseSeries:
    t, msgs = _decode(rows)
    return PoseSeries(t, _column(msgs, "host_time_s"), _matrix(msgs, ch.POSE_FIELDS),
                      _column(msgs, "residual_mm"))


def _events(rows: list[tuple[int, Any]]) -> tuple[RecordedEvent, ...]:
    t, msgs = _decode(rows)
    return tuple(
        RecordedEvent(
            int(ts),
            m.get("host_time_s"),
            m["kind"],
            m.get("reason", ""),
            m.get("state") or None,
            m.get("joint") or None,
            {k: v for k, v in m.items() if k not in _EVENT_KEYS},
        )
        for ts, m in zip(t, msgs, strict=True)
    )


def _frames(rows: list[tuple[int, Any]]) -> tuple[RecordedFrame, ...]:
    t, msgs = _decode(rows)
    return tuple(
        RecordedFrame(
            int(ts),
            float(m["host_time_s"]),
            float(m["bus_time_s"]),
            ch.Direction(m["direction"]),
            int(m["arbitration_id"]),
            bool(m.get("is_extended_id", False)),
            bool(m.get("is_remote_frame", False)),
            bool(m.get("is_error_frame", False)),
            bool(m.get("is_fd", False)),
            bool(m.get("bitrate_switch", False)),
            int(m["dlc"]),
            bytes.fromhex(m["data_hex"]),
        )
        for ts, m in zip(t, msgs, strict=True)
    )


_EVENT_KEYS = frozenset({"host_time_s", "kind", "reason", "state", "joint"})


class _Raw(bytes):
    """A message kept as its encoded bytes (a protobuf channel)."""
