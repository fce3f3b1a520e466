"""The host's connection to the bus: a python-canopen ``Network`` with taps and bus time.

python-canopen provides the SDO client, NMT master and the receive thread (a ``can.Notifier``);
dockctl replaces its single listener with one that, for every received frame, in this order:

1. notes the frame's timestamp on the :class:`~dockctl.host.transport.bus_clock.BusClock` (bus time,
   receive backlog);
2. drops the frames this host sent itself, which udp_multicast loops back (docs/testing.md):
   every id only a master sends (RPDOs, SDO requests) at once by id, the NMT, SYNC and host
   heartbeat ids by matching them against what this host sent — anything else on those ids is
   another master on the bus (:attr:`CanLink.foreign_master`);
3. feeds the taps (the ``/can/frames`` recording);
4. dispatches to python-canopen's subscribers (drives, SDO client) with the frame timestamp.

Sent frames are stamped just before they go out, so a reply can never precede its request in
the recording.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

import can
import canopen
from dockctl.host.errors import BusError
from dockctl.host.transport.bus_clock import BusClock, wall_time_s
from dockctl.protocol.cobid import HOST_NODE_ID, Function, cob_id

logger = logging.getLogger(__name__)

FrameTap = Callable[[can.Message, str], None]  # (message, "tx" | "rx")

#: Ids on which only a master transmits and which this host also sends: heard from someone
#: else, they mean a second master on the bus.
MASTER_IDS = {
    cob_id(Function.NMT): "NMT command",
    cob_id(Function.SYNC): "SYNC",
    cob_id(Function.HEARTBEAT, HOST_NODE_ID): "host heartbeat 0x77F",
}


def _master_only(can_id: int) -> bool:
    """RPDO1-4 (0x200/0x300/0x400/0x500 + node) and SDO request (0x600 + node) ids: a drive
    never transmits on them (its TPDOs are 0x180/0x280/0x380/0x480 + node)."""
    return (can_id & 0x780) in (0x200, 0x300, 0x400, 0x500, 0x600) and can_id & 0x7F != 0


@dataclass(frozen=True)
class ForeignMaster:
    """A frame on a master's id that this host did not send."""

    what: str
    can_id: int
    frame_s: float


class CanLink(canopen.Network):
    """A canopen ``Network`` on an already-open python-can bus, with taps and bus time.

    Args:
        bus: the open python-can bus (the link shuts it down on :meth:`close`).
    """

    def __init__(self, bus: can.BusABC) -> None:
        super().__init__(bus)
        self._taps: list[FrameTap] = []
        self.clock = BusClock()
        self.receive_error: Exception | None = None
        self.foreign_master: ForeignMaster | None = None
        self.malformed_dropped = 0  # drive COB-IDs with a length no drive sends
        self._malformed_ids: set[int] = set()
        self.handler_errors = 0  # frames whose handler raised (logged; the thread goes on)
        self.echoes_dropped = 0
        self._sent: dict[tuple[int, bytes], int] = {}
        self._sent_lock = threading.Lock()
        # udp_multicast delivers every frame back to its sender (docs/testing.md); virtual
        # and SocketCAN (without receive_own_messages) do not.
        self._loops_back = type(bus).__name__ == "UdpMulticastBus"
        self.listeners = [_ReceiveListener(self)]
        self.connect()

    def add_tap(self, tap: FrameTap) -> None:
        """Call ``tap(msg, direction)`` for every frame sent and received."""
        self._taps.append(tap)

    def remove_tap(self, tap: FrameTap) -> None:
        if tap in self._taps:
            self._taps.remove(tap)

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        """Send one frame (CAN 2.0A), stamped now, and report it to the taps.

        Raises:
            BusError: the bus refused the frame.
        """
        msg = can.Message(timestamp=wall_time_s(), arbitration_id=can_id, data=bytes(data),
                          is_extended_id=False, is_remote_frame=remote, is_rx=False)
        if self._loops_back and can_id in MASTER_IDS:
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

    def _own_echo(self, can_id: int, data: bytes) -> bool:
        """Whether a received frame on a master id is this host's own (consumes the match)."""
        if not self._loops_back:
            return False
        key = (can_id, data)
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


#: COB-ID function (id >> 7) of a drive-produced frame -> its length (docs/protocol.md §2):
#: EMCY, TPDO1, TPDO2, TPDO3, SDO response, heartbeat
_DRIVE_FRAME_LENGTHS = {0x1: 8, 0x3: 8, 0x5: 5, 0x7: 8, 0xB: 8, 0xE: 1}


class _ReceiveListener(can.Listener):
    """The only listener on the notifier: bus time, own echoes, taps, then python-canopen."""

    def __init__(self, link: CanLink) -> None:
        self._link = link

    def on_message_received(self, msg: can.Message) -> None:
        link = self._link
        frame_s = link.clock.on_frame(msg.timestamp)
        if msg.is_error_frame or msg.is_remote_frame:
            return
        can_id = msg.arbitration_id
        if link._loops_back and _master_only(can_id):
            link.echoes_dropped += 1
            return
        if can_id in MASTER_IDS:
            if link._own_echo(can_id, bytes(msg.data)):
                link.echoes_dropped += 1
                return
            if link.foreign_master is None:
                link.foreign_master = ForeignMaster(MASTER_IDS[can_id], can_id, frame_s)
                logger.warning("another master on the bus: %s", MASTER_IDS[can_id])
        for tap in link._taps:
            tap(msg, "rx")
        want = _DRIVE_FRAME_LENGTHS.get(can_id >> 7)
        if want is not None and can_id & 0x7F and len(msg.data) != want:
            # a frame no drive of this protocol sends (docs/protocol.md §2): recorded above,
            # never handed on (python-canopen's handlers would raise on it in this thread)
            link.malformed_dropped += 1
            if link.malformed_dropped == 1 or can_id not in link._malformed_ids:
                link._malformed_ids.add(can_id)
                logger.warning("dropped a frame of wrong length: 0x%03X with %d bytes "
                               "(%d expected)", can_id, len(msg.data), want)
            return
        try:
            link.notify(can_id, msg.data, frame_s)
        except Exception as err:  # noqa: BLE001 - the receive thread must survive any frame
            link.handler_errors += 1
            logger.warning("frame 0x%03X not handled: %s: %s", can_id, type(err).__name__, err)

    def on_error(self, exc: Exception) -> None:  # pragma: no cover - bus failure path
        # The heartbeat monitor turns a dead bus into an E-STOP; here we only record why.
        self._link.receive_error = exc
        logger.error("CAN receive error: %s", exc)
