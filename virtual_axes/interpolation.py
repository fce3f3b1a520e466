"""Interpolated position mode (7): the setpoint buffer and its clock (docs/protocol.md §9).

Each setpoint (RPDO2) carries a position in counts and a slot number (u16 on the wire,
unwrapped against the next expected slot). Slot ``k`` is where the axis must be at motion time
``t_k = t0 + k·T`` (T = 0x60C2); t0 is the drive tick in which the drive processes the *start
SYNC*, the first SYNC after arming (controlword bit 4 rising in mode 7, OPERATION ENABLED).
Between slots the demand is linear in time; setpoint ``k+1`` is due at ``t_k``.

Rule breaches return an ``IpEvent``; the drive faults with its EMCY code, and the fault
reaction ramps down with the quick-stop deceleration — never a late move:

- a setpoint whose slot is not the next expected one, or any after END: ``SETPOINT_SEQUENCE``;
- a setpoint arriving with ``0x60C4:02`` setpoints waiting: ``BUFFER_OVERFLOW``;
- at the start SYNC slot 0 (and slot 1 unless slot 0 is END) missing, or at ``t_k`` slot
  ``k+1`` missing: ``SETPOINT_UNDERRUN`` (slot field: the missing slot).

After the END slot the drive holds its position (target reached, ip active cleared). The period
counter (0x2011) counts periods of the drive clock, restarting at 0 at the start SYNC;
``ticks_since_phase`` phases the feedback TPDO to it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from dockctl.protocol.emcy import EmcyCode
from dockctl.protocol.pdo import SetpointFlags
from dockctl.protocol.timing import unwrap_slot

_END = int(SetpointFlags.END)


@dataclass(frozen=True)
class IpEvent:
    """A breach of the buffer rules; the drive faults with ``code`` (EMCY slot field ``slot``)."""

    code: EmcyCode
    slot: int


class InterpolationBuffer:
    """Setpoint FIFO and stream clock of one drive.

    Args:
        tick_us: drive tick length.
    """

    def __init__(self, tick_us: int) -> None:
        self.tick_us = tick_us
        self.period_ticks = 4
        self.size = 512
        self.queue: deque[tuple[int, float, bool]] = deque()  # (slot, position, end)
        self.enabled = False  # armed: controlword bit 4 in mode 7
        self.start_tick: int | None = None
        self.next_slot = 0
        self.applied_slot = 0
        self.discarded = 0
        self.sync_error_us = 0
        self.period_counter = 0
        self.ticks_since_phase = 0
        self.finished = False
        self._ended = False  # END received: any further setpoint is a sequence error
        self._end_slot: int | None = None
        self._end_position = 0.0

    def configure(self, period_us: int, size: int) -> None:
        """0x60C2 period (µs) and 0x60C4:02 buffer size (setpoints)."""
        self.period_ticks = max(1, round(period_us / self.tick_us))
        self.size = size

    @property
    def fill(self) -> int:
        return len(self.queue)

    # ----------------------------------------------------------------------------- control
    def arm(self) -> None:
        """Controlword bit 4 rising in mode 7: wait for the start SYNC."""
        self.enabled = True
        self.start_tick = None
        self.finished = False
        self._end_slot = None

    def disable(self) -> None:
        """Bit 4 falling, mode change, enable, fault, quick stop, e-stop: stop and clear."""
        self.enabled = False
        self.start_tick = None
        self.finished = False
        self.clear()

    def clear(self) -> None:
        """Empty the buffer; the next setpoint must be slot 0."""
        self.queue.clear()
        self.next_slot = 0
        self._ended = False
        self._end_slot = None

    # ----------------------------------------------------------------------------- inputs
    def push(
        self, position: int, wire_slot: int | None, flags: int, accepting: bool
    ) -> IpEvent | None:
        """A received setpoint; ``accepting`` is OPERATION ENABLED in mode 7."""
        if not accepting:
            self.discarded += 1
            return None
        slot = self.next_slot if wire_slot is None else unwrap_slot(wire_slot, self.next_slot)
        if slot != self.next_slot or self._ended:
            return IpEvent(EmcyCode.SETPOINT_SEQUENCE, slot)
        if len(self.queue) >= self.size:
            return IpEvent(EmcyCode.BUFFER_OVERFLOW, slot)
        end = bool(flags & _END)
        self.queue.append((slot, float(position), end))
        self.next_slot = slot + 1
        self._ended = end
        return None

    def on_sync(self, now_ticks: int) -> IpEvent | None:
        """A SYNC processed after drive tick ``now_ticks``: maybe the start SYNC."""
        if not self.enabled or self.start_tick is not None:
            return None
        self.start_tick = now_ticks + 1  # the next drive tick is t0
        queue = self.queue
        if not queue or queue[0][0] != 0:
            return IpEvent(EmcyCode.SETPOINT_UNDERRUN, 0)
        if not queue[0][2] and (len(queue) < 2 or queue[1][0] != 1):
            return IpEvent(EmcyCode.SETPOINT_UNDERRUN, 1)
        return None

    # ----------------------------------------------------------------------------- clock
    def tick(self, now_ticks: int) -> None:
        """Period bookkeeping for drive tick ``now_ticks`` (called before ``demand``)."""
        if self.start_tick == now_ticks:  # t0: counter and feedback phase restart
            self.period_counter = 0
            self.ticks_since_phase = 0
            return
        self.ticks_since_phase += 1
        if self.ticks_since_phase % self.period_ticks == 0:
            self.period_counter += 1

    def demand(self, now_ticks: int) -> tuple[float | None, IpEvent | None]:
        """The position demand of this tick: ``(None, None)`` before the start SYNC, else the
        interpolated position, or the rule breach."""
        start = self.start_tick
        if start is None or not self.enabled or now_ticks < start:
            return None, None
        if self._end_slot is not None:
            self.finished = True
            return self._end_position, None
        slot_a, frac_ticks = divmod(now_ticks - start, self.period_ticks)
        queue = self.queue
        while queue and queue[0][0] < slot_a:
            queue.popleft()  # slots the clock has passed
        if not queue or queue[0][0] != slot_a:
            return None, IpEvent(EmcyCode.SETPOINT_UNDERRUN, slot_a)
        first = queue[0]
        self.applied_slot = slot_a
        if first[2]:  # END: hold it from now on
            self._end_slot = slot_a
            self._end_position = first[1]
            queue.popleft()
            self.finished = True
            return first[1], None
        if len(queue) < 2:
            return None, IpEvent(EmcyCode.SETPOINT_UNDERRUN, slot_a + 1)
        fraction = frac_ticks / self.period_ticks
        return first[1] + (queue[1][1] - first[1]) * fraction, None
