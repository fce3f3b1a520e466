"""The stream clock: which slots are due, from the drives' own counters and frame timestamps.

Pure arithmetic (no bus, no threads), unit-tested on its own. Times are bus time: wall-clock
seconds on the time base of frame timestamps (:mod:`dockctl.host.transport.bus_clock`).

The drives consume slot ``k`` at ``k * period`` after the start SYNC, by their own clock
(docs/protocol.md §9). Each TPDO1 feedback frame carries the slot the drive applied in that
period, and its timestamp says when it came, so ``slot + (now - frame_s) / period`` is where that
drive is now — whether or not the host's receive thread handled the frame late. The host keeps
every drive ``lookahead`` slots ahead of the slowest drive, never more than its buffer holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Slots kept free in the drives' buffer (0x60C4:02) against an estimate that runs ahead.
BUFFER_GUARD_SLOTS = 4


@dataclass(frozen=True)
class StreamTiming:
    """The fixed numbers of one stream.

    Attributes:
        period_s: interpolation period (0x60C2).
        slots: number of slots in the profile (the last carries END).
        lookahead_slots: how far ahead of the drives the host keeps the buffer filled.
        buffer_slots: the drives' buffer size (0x60C4:02).
    """

    period_s: float
    slots: int
    lookahead_slots: int
    buffer_slots: int

    def __post_init__(self) -> None:
        if not (self.period_s > 0 and self.slots >= 2 and self.lookahead_slots >= 1):
            raise ValueError(f"bad stream timing {self}")
        if self.lookahead_slots + BUFFER_GUARD_SLOTS > self.buffer_slots:
            raise ValueError(f"lookahead {self.lookahead_slots} slots does not fit the drives' "
                             f"buffer of {self.buffer_slots} (0x60C4:02)")

    @property
    def prefill_slots(self) -> int:
        """Slots sent before the start SYNC: 0..lookahead (or the whole profile if shorter)."""
        return min(self.lookahead_slots + 1, self.slots)


class SendCounter:
    """The highest slot a stream has sent (written by the stream, read by the monitor)."""

    def __init__(self) -> None:
        self.highest = -1


class StreamClock:
    """Where the drives are in a stream, and how far ahead the host may send.

    Args:
        timing: the stream's fixed numbers.
        joints: how many drives report (8).
    """

    def __init__(self, timing: StreamTiming, joints: int = 8) -> None:
        self.timing = timing
        self.start_s: float | None = None
        self._reports: list[tuple[int, float] | None] = [None] * joints

    def start(self, start_s: float) -> None:
        """The start SYNC went out at ``start_s`` (its send stamp): slot 0 is due then."""
        self.start_s = start_s
        self._reports = [None] * len(self._reports)

    def plausible(self, slot: int, frame_s: float, window_slots: int) -> bool:
        """Whether a feedback frame's slot fits the host's clock (not a pre-start counter)."""
        if self.start_s is None:
            return False
        return abs(slot - (frame_s - self.start_s) / self.timing.period_s) < window_slots

    def report(self, joint: int, slot: int, frame_s: float) -> None:
        """A drive said it applied ``slot`` in the period stamped ``frame_s``."""
        prev = self._reports[joint]
        if prev is None or slot >= prev[0]:
            self._reports[joint] = (slot, frame_s)

    def drive_slot(self, now_s: float) -> float:
        """The slot the slowest drive applies at ``now_s`` (fractional).

        From each drive's newest report extrapolated at one slot per period; before every
        drive has reported, from the start SYNC.
        """
        if self.start_s is None:
            return -math.inf
        period = self.timing.period_s
        if any(r is None for r in self._reports):
            return (now_s - self.start_s) / period
        return min(slot + (now_s - frame_s) / period for slot, frame_s in self._reports)

    def reported_slot(self) -> int | None:
        """The lowest slot any drive has reported (None before all have)."""
        if any(r is None for r in self._reports):
            return None
        return min(r[0] for r in self._reports)

    def horizon(self, now_s: float) -> int:
        """The highest slot that may be sent at ``now_s``.

        ``lookahead`` slots past the slowest drive's estimated slot, but never more than the
        buffer holds past what the drives have confirmed (an estimate that runs ahead of a
        starved drive must not overflow it), and never past the last slot.
        """
        t = self.timing
        est = self.drive_slot(now_s)
        if est == -math.inf:
            return t.prefill_slots - 1
        horizon = math.floor(est) + t.lookahead_slots
        confirmed = self.reported_slot()
        if confirmed is not None:
            horizon = min(horizon, confirmed + t.buffer_slots - BUFFER_GUARD_SLOTS)
        return max(0, min(horizon, t.slots - 1))

    def margin_s(self, highest_sent: int, now_s: float) -> float:
        """How long the drives can run on what they hold: due time of the last slot sent - now.

        Once the last slot (END) is sent a small margin is no danger: the drives stop there
        on their own (see :meth:`complete`).
        """
        return (highest_sent - self.drive_slot(now_s)) * self.timing.period_s

    def complete(self, highest_sent: int) -> bool:
        """Whether the whole profile, END included, has been sent."""
        return highest_sent >= self.timing.slots - 1

    def motion_time_s(self, now_s: float) -> float:
        """Time since the start SYNC (0 before the start)."""
        return 0.0 if self.start_s is None else now_s - self.start_s
