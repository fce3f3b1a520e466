"""A recorder that records nothing: the default observer of the executor (no ``None`` checks)."""

from __future__ import annotations

from typing import Any


class NullRecorder:
    """Every public method of :class:`dockctl.host.recording.Recorder`, doing nothing."""

    closed = False
    error = None

    def plan(self, *args: Any, **kwargs: Any) -> None:
        """Nothing recorded."""

    setpoint = feedback = pose = event = can_frame = scene = stream_health = plan

    def flush(self) -> None:
        """Nothing to flush."""

    def close(self) -> None:
        """Nothing to close."""
