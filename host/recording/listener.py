"""A python-can ``Listener`` that records every received frame on ``/can/frames``.

Plug it into the receive side with ``can.Notifier(bus, [RecordingListener(recorder), ...])``;
record sent frames where they are sent (``recorder.can_frame(msg, Direction.TX)``). A bus that
hands a sender its own frames back (udp_multicast here) would record them twice: filter own
frames before this listener, as the transport already must.
"""

from __future__ import annotations

import time

import can
from dockctl.host.recording.channels import Direction
from dockctl.host.recording.writer import Recorder


class RecordingListener(can.Listener):
    """Records each received message as ``Direction.RX`` with the host time of arrival."""

    def __init__(self, recorder: Recorder) -> None:
        self._recorder = recorder

    def on_message_received(self, msg: can.Message) -> None:
        """Record ``msg`` (called by ``can.Notifier`` from its receive thread)."""
        self._recorder.can_frame(msg, Direction.RX, time.monotonic())

    def stop(self) -> None:
        """Nothing to release: the recorder is closed by its owner."""
