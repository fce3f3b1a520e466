"""``NullRecorder``: a recorder that records nothing (the default listener, never ``None``)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import can
from dockctl.host.recording.channels import Direction, EventKind
from dockctl.host.recording.writer import RecordingSummary


class NullRecorder:
    """Every public method of ``Recorder``, doing nothing; use it instead of ``recorder=None``."""

    path = Path(os.devnull)
    closed = False
    error: str | None = None

    def __enter__(self) -> NullRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def message_counts(self) -> dict[str, int]:
        return {}

    def plan(self, plan: Mapping[str, Any]) -> None:
        """Nothing recorded."""

    def fit(self, fit: Mapping[str, Any]) -> None:
        """Nothing recorded."""

    def setpoint(self, motion_time_s: float, host_time_s: float,
                 positions: Sequence[float]) -> None:
        """Nothing recorded."""

    def feedback(self, drive_time_s: float, host_time_s: float, positions: Sequence[float],
                 statuswords: Sequence[int]) -> None:
        """Nothing recorded."""

    def pose(self, host_time_s: float, pose: Sequence[float], residual_mm: float) -> None:
        """Nothing recorded."""

    def event(self, kind: EventKind, reason: str = "", *, state: Any = None,
              joint: str | None = None, host_time_s: float | None = None,
              **fields: Any) -> None:
        """Nothing recorded."""

    def can_frame(self, msg: can.Message, direction: Direction,
                  host_time_s: float | None = None) -> None:
        """Nothing recorded."""

    def scene(self, pose: Sequence[float], support_points_mm: Sequence[Sequence[float]],
              goal_pose: Sequence[float] | None = None) -> None:
        """Nothing recorded."""

    def stream_health(self, host_time_s: float, motion_time_s: float, receive_backlog_s: float,
                      stream_margin_s: float, sent_slot: int, drive_slot: float) -> None:
        """Nothing recorded."""

    def attach(self, sink: Any) -> None:
        """Nothing to mirror."""

    def flush(self) -> None:
        """Nothing to flush."""

    def close(self) -> RecordingSummary:
        """Nothing to finalise; an empty summary."""
        self.closed = True
        return RecordingSummary(self.path, {}, 0)
