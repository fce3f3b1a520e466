"""MCAP recording of every home, jog and dock, and reading it back (replay, compare).

Writing (the executor's side)::

    from dockctl.host.recording import (Direction, EventKind, RecordingMetadata,
                                default_recording_path, open_recording)

    path = args.record or default_recording_path("dock")          # recordings/<UTC>-dock.mcap
    rec = open_recording(path, RecordingMetadata(verb="dock", config=cfg))  # BEFORE any motion
    try:                                                           # raises RecordingError
        rec.plan({...})                                            # once
        rec.event(EventKind.STATE, "enabled", state=MachineState.ENABLED)
        rec.setpoint(motion_time_s, host_due_time_s, positions8)   # streaming thread
        rec.can_frame(msg, Direction.TX)                           # whoever sends
        rec.can_frame(msg, Direction.RX)                           # bus receive thread,
        # or can.Notifier(bus, [RecordingListener(rec), ...])      # (the same, as a Listener)
        rec.feedback(drive_time_s, host_time_s, positions8, statuswords8)
        rec.pose(host_time_s, pose6, residual_mm)
        rec.scene(pose6, (support1_mm, support2_mm), goal_pose6)   # ~10 Hz, any time
        rec.stream_health(host_s, motion_s, backlog_s, margin_s, sent_slot, drive_slot)
        rec.event(EventKind.ESTOP, "setpoint underrun", joint=None)
    finally:
        rec.close()                     # always finalises; raises RecordingError if incomplete

``Recorder`` is also a context manager (``with open_recording(...) as rec:``); on the way out
of an exception ``close()`` errors are logged instead of masking the original exception.

Contract:
- Positions are eight values in joint order ``J1_mm, J2_mm, J3_mm, J4_deg, J5_mm … J8_deg``;
  poses six values ``[x_mm, y_mm, z_mm, yaw_deg, pitch_deg, roll_deg]``. Sequences or numpy
  arrays; a wrong length raises ``ValueError`` (a bug, not an input error).
- Time bases: MCAP log time = UTC wall clock ns (``time.time_ns()``, taken by the recorder).
  ``host_time_s`` = ``time.monotonic()``: for a setpoint the time it is *due* at the drives, for
  feedback the time it was received, so tracking error compares like with like.
  ``motion_time_s`` = trajectory clock, ``drive_time_s`` = the drives' clock.
- Every method is thread-safe (one lock) and cheap (5–7 µs per message); the lock is also
  held while a chunk is compressed and written (under a millisecond, every 0.5 s or 64 KiB).
  After ``close()`` further calls are dropped silently (the bus thread may deliver a last
  frame). A write error latches ``rec.error``, later calls are dropped and ``close()`` raises
  ``RecordingError``. Let Ctrl-C set the e-stop rather than raise ``KeyboardInterrupt`` inside
  a recorder call (an exception half-way through a write can damage the open chunk).
- Crash safety: a chunk is closed at least every 0.5 s (and every event and the plan are
  flushed at once), so a SIGKILL loses at most the last ~0.75 s; ``read_recording`` salvages
  the rest.

Reading::

    from dockctl.host.recording import read_recording
    recording = read_recording("run.mcap")      # -> Recording; InputError if missing/not MCAP
    recording.salvaged, recording.messages_read, recording.feedback.positions  # (N, 8)

    from dockctl.host.recording.analysis import recorded_profile   # for ``replay --execute``
    t_s, positions = recorded_profile(recording)           # motion time from 0, (N, 8)
"""

from __future__ import annotations

from dockctl.host.recording.channels import (
    JOINT_FIELDS,
    JOINT_NAMES,
    POSE_FIELDS,
    Direction,
    EventKind,
)
from dockctl.host.recording.errors import RecordingError
from dockctl.host.recording.listener import RecordingListener
from dockctl.host.recording.metadata import RecordingMetadata, default_recording_path
from dockctl.host.recording.null import NullRecorder
from dockctl.host.recording.reader import (
    FeedbackSeries,
    PoseSeries,
    RecordedEvent,
    RecordedFrame,
    Recording,
    SetpointSeries,
    read_recording,
)
from dockctl.host.recording.writer import Recorder, RecordingSummary, open_recording

__all__ = [
    "JOINT_FIELDS",
    "JOINT_NAMES",
    "POSE_FIELDS",
    "Direction",
    "EventKind",
    "FeedbackSeries",
    "NullRecorder",
    "PoseSeries",
    "RecordedEvent",
    "RecordedFrame",
    "Recorder",
    "RecordingListener",
    "Recording",
    "RecordingError",
    "RecordingMetadata",
    "RecordingSummary",
    "SetpointSeries",
    "default_recording_path",
    "open_recording",
    "read_recording",
]
