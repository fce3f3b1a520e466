"""CAN logs: a recording's ``/can/frames`` in every format python-can writes, and a python-can
``can.io`` plugin for ``.mcap`` files.

- ``export_frames`` writes the frames through ``can.Logger`` (the format by suffix: Vector
  ``.blf`` / ``.asc``, PEAK ``.trc``, ``.csv``, candump ``.log``), byte-identical, both
  directions (``is_rx``), timed from the recording: UTC seconds of the first frame's log time
  plus the host-clock spacing of the frames' ``host_time_s``.
- ``McapReader`` / ``McapWriter`` are registered as the entry points
  ``can.io.message_reader`` / ``can.io.message_writer`` for ``.mcap``, so
  ``python -m can.player run.mcap`` replays a recording's frames and
  ``python -m can.logger -f run.mcap`` records a bus into a dockctl recording.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import can
from can.io.generic import MessageReader, MessageWriter
from dockctl.host.errors import InputError
from dockctl.host.recording.channels import TOPIC_CAN, Direction
from dockctl.host.recording.metadata import RecordingMetadata
from dockctl.host.recording.reader import RecordedFrame, Recording, read_recording

logger = logging.getLogger(__name__)

EXPORT_SUFFIXES = (".blf", ".asc", ".trc", ".csv", ".log")
"""The CAN log formats ``replay --export`` writes (python-can's writers, by suffix)."""


def check_export_path(text: str) -> Path:
    """The ``--export`` path, checked before anything is read or written.

    Raises:
        InputError: unknown suffix (the line lists the formats) or the file exists (exit 2).
    """
    path = Path(text)
    if path.suffix.lower() not in EXPORT_SUFFIXES:
        raise InputError(f"--export {text}: unknown CAN log format {path.suffix or '(none)'!r}; "
                         f"use one of {', '.join(EXPORT_SUFFIXES)}")
    if path.exists():
        raise InputError(f"--export {text}: file exists (never overwritten)")
    return path


def frame_messages(frames: tuple[RecordedFrame, ...] | list[RecordedFrame],
                   ) -> Iterator[can.Message]:
    """python-can messages of recorded frames, timed from the recording (see module doc)."""
    if not frames:
        return
    t0_s = frames[0].log_time_ns / 1e9
    h0_s = frames[0].host_time_s
    for f in frames:
        yield f.to_message(t0_s + (f.host_time_s - h0_s), is_rx=f.direction is Direction.RX,
                           channel=0)


def _window(rec: Recording, start_s: float | None, end_s: float | None) -> list[RecordedFrame]:
    frames = list(rec.can_frames)
    if start_s is None and end_s is None:
        return frames
    import numpy as np
    from dockctl.host.recording.analysis import window_mask

    times = np.array([f.log_time_ns for f in frames], dtype=np.int64)
    mask = window_mask(times, rec, start_s, end_s)
    return [f for f, keep in zip(frames, mask, strict=True) if keep]


def export_frames(rec: Recording, out: str | Path, start_s: float | None = None,
                  end_s: float | None = None) -> dict[str, Any]:
    """Write the recording's CAN frames (in the window) as a CAN log through ``can.Logger``.

    The log is written under a temporary name beside ``out`` and renamed when complete, so
    there is never a half-written file.

    Returns:
        ``{"path": str, "frames": n, "format": suffix}``.

    Raises:
        InputError: unknown format, the file exists, or it cannot be written (exit 2).
    """
    out = check_export_path(str(out))
    frames = _window(rec, start_s, end_s)
    partial = out.with_name(f".{out.stem}.partial{out.suffix}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        writer = can.Logger(partial)
        try:
            for msg in frame_messages(frames):
                writer.on_message_received(msg)
        finally:
            writer.stop()
        partial.rename(out)
    except OSError as err:
        with contextlib.suppress(OSError):
            partial.unlink()
        raise InputError(f"--export {out}: cannot write ({err.strerror or err})") from err
    return {"path": str(out), "frames": len(frames), "format": out.suffix.lower()}


def _path(file: Any) -> Path:
    """A path given as str / PathLike, or the name of an open file object."""
    if isinstance(file, (str, os.PathLike)):
        return Path(file)
    return Path(file.name)


class McapReader(MessageReader):
    """python-can reader of a dockctl recording's ``/can/frames`` (``can.io.message_reader``).

    Args:
        file: the ``.mcap`` recording (a salvaged file is read up to its last complete chunk).
    """

    def __init__(self, file: Any, **kwargs: Any) -> None:
        self._recording = read_recording(_path(file), topics=(TOPIC_CAN,))

    def __iter__(self) -> Iterator[can.Message]:
        return frame_messages(self._recording.can_frames)

    def stop(self) -> None:
        """Nothing to release: the file was read when opened."""


class McapWriter(MessageWriter):
    """python-can writer into a new dockctl recording (``can.io.message_writer``).

    Every message goes to ``/can/frames`` as received (``rx``), with its bus timestamp; the
    recording's metadata names the verb ``can.logger``.

    Args:
        file: the ``.mcap`` path (must not exist).
    """

    def __init__(self, file: Any, **kwargs: Any) -> None:
        from dockctl.host.recording.writer import open_recording

        self._recorder = open_recording(_path(file), RecordingMetadata(verb="can-logger"))

    def on_message_received(self, msg: can.Message) -> None:
        """Record one frame."""
        self._recorder.can_frame(msg, Direction.RX, time.monotonic())

    def stop(self) -> None:
        """Finalise the recording."""
        self._recorder.close()
