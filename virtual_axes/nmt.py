"""NMT slave, heartbeat producer (0x1017) and heartbeat consumer (0x1016) of one drive.

python-canopen's ``NmtSlave`` runs its heartbeat on a python-can periodic task (one thread per
node); here the heartbeat is produced from the drive's own tick, so eight drives share the one
drive thread, and a test can pause it (fault injection) without touching python-can.
"""

from __future__ import annotations

from collections.abc import Callable

from dockctl.protocol.frames import NmtCommandSpecifier, NmtState

#: NMT command specifier -> state after the command (reset commands boot into pre-operational)
COMMAND_TO_STATE = {
    NmtCommandSpecifier.START.value: NmtState.OPERATIONAL,
    NmtCommandSpecifier.STOP.value: NmtState.STOPPED,
    NmtCommandSpecifier.ENTER_PRE_OPERATIONAL.value: NmtState.PRE_OPERATIONAL,
}
RESET_NODE = NmtCommandSpecifier.RESET_NODE.value
RESET_COMMUNICATION = NmtCommandSpecifier.RESET_COMMUNICATION.value


class HeartbeatProducer:
    """Sends ``0x700 + node`` with the NMT state every ``period_ms`` (0 = off).

    Args:
        send: ``send(can_id, data)``.
        node_id: the drive.
        tick_us: drive tick length.
    """

    def __init__(self, send: Callable[[int, bytes], None], node_id: int, tick_us: int) -> None:
        self._send = send
        self.cob_id = 0x700 + node_id
        self.tick_us = tick_us
        self.period_ticks = 0
        self._next_tick = 0
        self.paused = False

    def configure(self, period_ms: int, now_ticks: int) -> None:
        """Set 0x1017; the next heartbeat follows one period after now."""
        self.period_ticks = max(0, round(period_ms * 1000 / self.tick_us))
        self._next_tick = now_ticks + self.period_ticks

    def boot_up(self) -> None:
        """The boot-up message (state byte 0)."""
        self._send(self.cob_id, b"\x00")

    def tick(self, now_ticks: int, state: NmtState) -> None:
        if self.period_ticks and now_ticks >= self._next_tick:
            self._next_tick = now_ticks + self.period_ticks
            if not self.paused:
                self._send(self.cob_id, bytes((state.value,)))


class HeartbeatConsumer:
    """Watches one producer (0x1016 sub 1: ``node_id << 16 | time_ms``).

    Monitoring starts with the first heartbeat received (CiA 301 §7.2.8.3.2.2); a gap longer
    than ``time_ms`` is reported once per loss by ``tick`` returning True.
    """

    def __init__(self, tick_us: int) -> None:
        self.tick_us = tick_us
        self.node_id = 0
        self.timeout_ticks = 0
        self._last_tick: int | None = None
        self.lost = False

    def configure(self, entry: int) -> None:
        self.node_id = (entry >> 16) & 0x7F
        time_ms = entry & 0xFFFF
        self.timeout_ticks = round(time_ms * 1000 / self.tick_us) if self.node_id else 0
        self._last_tick = None
        self.lost = False

    @property
    def cob_id(self) -> int | None:
        return 0x700 + self.node_id if self.timeout_ticks else None

    def received(self, now_ticks: int) -> None:
        self._last_tick = now_ticks
        self.lost = False

    def tick(self, now_ticks: int) -> bool:
        """True exactly once when the producer has gone silent for longer than its time."""
        last = self._last_tick
        if last is None or self.lost or not self.timeout_ticks:
            return False
        if now_ticks - last > self.timeout_ticks:
            self.lost = True
            return True
        return False
