"""The host's connection to the bus: a python-canopen ``Network`` with taps.

python-canopen provides the SDO client, NMT master and the receive thread (a ``can.Notifier``);
dockctl adds a tap on every frame sent and received (for the byte-exact ``/can/frames``
recording) and drops the frames this host sent itself, which udp_multicast loops back.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import can
import canopen

from dockctl.host.errors import BusError

logger = logging.getLogger(__name__)

FrameTap = Callable[[can.Message, str], None]  # (message, "tx" | "rx")


class CanLink(canopen.Network):
    """A canopen ``Network`` on an already-open python-can bus, with frame taps.

    Args:
        bus: the open python-can bus (the link shuts it down on :meth:`close`).
    """

    def __init__(self, bus: can.BusABC) -> None:
        super().__init__(bus)
        self._taps: list[FrameTap] = []
        self.receive_error: Exception | None = None
        self._sent: dict[tuple[int, bytes], int] = {}
        self._sent_lock = threading.Lock()
        # udp_multicast delivers every frame back to its sender (NOTES.md); virtual does not.
        self._loops_back = type(bus).__name__ == "UdpMulticastBus"
        self.listeners.insert(0, _TapListener(self))
        self.connect()

    def add_tap(self, tap: FrameTap) -> None:
        """Call ``tap(msg, direction)`` for every frame sent and received."""
        self._taps.append(tap)

    def remove_tap(self, tap: FrameTap) -> None:
        if tap in self._taps:
            self._taps.remove(tap)

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        """Send one frame (CAN 2.0A) and report it to the taps.

        Raises:
            BusError: the bus refused the frame.
        """
        msg = can.Message(
            arbitration_id=can_id, data=bytes(data), is_extended_id=False, is_remote_frame=remote
        )
        if self._loops_back:
            key = (can_id, bytes(data))
            with self._sent_lock:
                self._sent[key] = self._sent.get(key, 0) + 1
        try:
            with self.send_lock:
                self.bus.send(msg)
        except (can.CanError, OSError) as err:
            raise BusError(f"CAN send of 0x{can_id:03X} failed: {err}") from err
        for tap in self._taps:
            tap(msg, "tx")

    def _is_own_echo(self, msg: can.Message) -> bool:
        if not self._loops_back:
            return False
        key = (msg.arbitration_id, bytes(msg.data))
        with self._sent_lock:
            n = self._sent.get(key, 0)
            if n == 0:
                return False
            if n == 1:
                del self._sent[key]
            else:
                self._sent[key] = n - 1
        return True

    def close(self) -> None:
        """Stop the receive thread and shut the bus down."""
        try:
            self.disconnect()
        except (can.CanError, OSError) as err:  # pragma: no cover - shutdown path
            logger.warning("bus shutdown: %s", err)


class _TapListener(can.Listener):
    """First listener on the notifier: filters own echoes, feeds the taps."""

    def __init__(self, link: CanLink) -> None:
        self._link = link

    def on_message_received(self, msg: can.Message) -> None:
        if self._link._is_own_echo(msg):
            # python-canopen's MessageListener still sees it, but the host subscribes to no
            # id it sends itself, so an echo reaches nobody; only the recording is spared it.
            return
        for tap in self._link._taps:
            tap(msg, "rx")

    def on_error(self, exc: Exception) -> None:  # pragma: no cover - bus failure path
        # The heartbeat monitor turns a dead bus into an E-STOP; here we only record why.
        self._link.receive_error = exc
        logger.error("CAN receive error: %s", exc)
