"""Timing rules of the interpolated stream, heartbeats and SYNC (docs/protocol.md §Streaming).

Time bases: ``motion_time_s`` is the trajectory clock (0 at the start SYNC); the drive's own
clock counts ``drive_ticks`` (>= 1 kHz) and interpolation periods; the host uses monotonic
``host_time_s``. Slot ``k`` of a stream is applied by every drive at motion time
``k * period_s`` (slot 0 at the start SYNC).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dockctl.protocol.errors import DecodeError, EncodeError

SLOT_MODULUS = 1 << 16  # slots travel as u16 on the wire
#: A received u16 slot is resolved to the full slot nearest the reference, within this window.
SLOT_WINDOW = SLOT_MODULUS // 2

#: 100 Hz setpoints and feedback. Measured: at 4 ms one process hosting the host and the eight
#: embedded drives saturated a core; docking moves are slow (<= 20 mm/s), 10 ms is plenty.
DEFAULT_PERIOD_US = 10_000
SUPPORTED_PERIODS_US = (2000, 4000, 10000)  # 500, 250, 100 Hz (event timer in whole ms)
#: The host keeps this much motion buffered in every drive (e-stop never waits for it).
DEFAULT_LOOKAHEAD_S = 1.0
#: Slack above the lookahead the buffer must have (the host may be up to this far ahead).
LOOKAHEAD_MARGIN_S = 0.25
#: 0x60C4:01 maximum buffer size, setpoints: 5.12 s at 10 ms, 2.05 s at 4 ms, 1.02 s at 2 ms
#: (so a 1 s lookahead plus margin fits at 10 and 4 ms; at 2 ms keep the lookahead <= 0.75 s).
DEFAULT_BUFFER_SIZE = 512
INTERPOLATION_TIME_UNITS_SUB = 1  # 0x60C2:01 (protocol.objects.INTERPOLATION_TIME_UNITS)
INTERPOLATION_TIME_INDEX_SUB = 2  # 0x60C2:02
DEFAULT_SYNC_CYCLE_US = 100_000  # 0x1006: SYNC every 100 ms during a stream (clock alignment)
SYNC_COUNTER_OVERFLOW = 240  # 0x1019: SYNC counter runs 1..240
DRIVE_TICK_US = 1000  # minimum drive tick: 1 kHz

HOST_HEARTBEAT_PERIOD_MS = 50  # host producer heartbeat (node 0x7F)
#: 0x1016:01 time the host writes to every drive (and the drives' power-up value): five host
#: periods, so one late host heartbeat under load does not stop the machine.
HOST_HEARTBEAT_TIMEOUT_MS = 250
DRIVE_HEARTBEAT_PERIOD_MS = 100  # 0x1017 default on every drive


@dataclass(frozen=True)
class InterpolationPeriod:
    """0x60C2 interpolation time period: ``units * 10**index`` seconds."""

    units: int  # 0x60C2:01, UNSIGNED8
    index: int  # 0x60C2:02, INTEGER8 (-3 = ms, -4 = 100 µs)

    def __post_init__(self) -> None:
        if not 1 <= self.units <= 255:
            raise EncodeError(f"0x60C2:01 units {self.units} outside 1..255")
        if not -6 <= self.index <= -1:
            raise EncodeError(f"0x60C2:02 index {self.index} outside -6..-1")

    @property
    def period_us(self) -> int:
        """The period in µs (rounded; exact for index >= -6)."""
        return round(self.units * 10 ** (self.index + 6))

    @classmethod
    def from_period_us(cls, period_us: int) -> InterpolationPeriod:
        """The 0x60C2 encoding of ``period_us`` with the largest exponent that gives a whole
        mantissa (10 ms = 1 × 10^-2 s, 4 ms = 4 × 10^-3 s).

        Raises:
            EncodeError: the period is not representable (1..255 × 10^n µs).
        """
        if period_us <= 0:
            raise EncodeError(f"period {period_us} µs must be > 0")
        for index in (-1, -2, -3, -4, -5, -6):  # the smallest mantissa: 10 ms = 1 × 10^-2 s
            scale = 10 ** (index + 6)
            if period_us % scale == 0 and 1 <= period_us // scale <= 255:
                return cls(period_us // scale, index)
        raise EncodeError(f"period {period_us} µs is not 1..255 × 10^n µs")


#: the interpolation periods a KYCT drive supports (0x60C2, docs/protocol.md §4), µs
SUPPORTED_PERIODS_US = (2000, 4000, 10_000)


def period_writes(units: int, index: int, period_us: int) -> list[tuple[int, int]]:
    """The writes ``(0x60C2 sub-index, value)`` that take a drive holding ``units × 10^index``
    s to ``period_us`` with every intermediate period supported (a drive checks each write).

    A period the drive's own exponent can express is one write of 0x60C2:01; otherwise the
    sub-index whose write alone gives a supported period goes first.

    Raises:
        EncodeError: ``period_us`` is not supported, or no order of two writes stays on
            supported periods.
    """
    if period_us not in SUPPORTED_PERIODS_US:
        raise EncodeError(f"interpolation period {period_us} µs is not one of "
                          f"{', '.join(str(p) for p in SUPPORTED_PERIODS_US)} µs")

    def period(u: int, i: int) -> int:
        return round(u * 10 ** (i + 6))

    if period(units, index) == period_us:
        return []
    scale = 10 ** (index + 6)
    if period_us % scale == 0 and 1 <= period_us // scale <= 255:
        return [(INTERPOLATION_TIME_UNITS_SUB, period_us // scale)]
    for i in range(-1, -7, -1):
        step = 10 ** (i + 6)
        if period_us % step or not 1 <= period_us // step <= 255:
            continue
        u = period_us // step
        if period(u, index) in SUPPORTED_PERIODS_US:
            return [(INTERPOLATION_TIME_UNITS_SUB, u), (INTERPOLATION_TIME_INDEX_SUB, i)]
        if period(units, i) in SUPPORTED_PERIODS_US:
            return [(INTERPOLATION_TIME_INDEX_SUB, i), (INTERPOLATION_TIME_UNITS_SUB, u)]
    raise EncodeError(f"0x60C2 = {units} x 10^{index} s cannot reach {period_us} µs through "
                      "supported periods")


def slot_to_wire(slot: int) -> int:
    """The u16 wire value of full slot number ``slot`` (>= 0)."""
    if slot < 0:
        raise EncodeError(f"slot {slot} must be >= 0")
    return slot % SLOT_MODULUS


def unwrap_slot(wire_slot: int, reference_slot: int) -> int:
    """The full slot number whose u16 is ``wire_slot``, nearest ``reference_slot``.

    The window is ±32768 slots (131 s at 500 Hz): far more than any lookahead.

    Raises:
        DecodeError: ``wire_slot`` outside 0..65535.
    """
    if not 0 <= wire_slot < SLOT_MODULUS:
        raise DecodeError(f"slot {wire_slot} outside 0..65535")
    delta = (wire_slot - reference_slot) % SLOT_MODULUS
    if delta >= SLOT_WINDOW:
        delta -= SLOT_MODULUS
    return reference_slot + delta


def slots_for(duration_s: float, period_us: int) -> int:
    """Number of whole slots covering ``duration_s`` (ceil), e.g. the lookahead in slots."""
    if not math.isfinite(duration_s) or duration_s < 0:
        raise EncodeError(f"duration {duration_s!r} s must be finite and >= 0")
    return math.ceil(duration_s * 1e6 / period_us - 1e-9)


def sync_counter_after(counter: int, steps: int = 1) -> int:
    """The SYNC counter ``steps`` SYNCs after ``counter`` (1..240 cyclic, CiA 301 §7.2.5)."""
    if not 1 <= counter <= SYNC_COUNTER_OVERFLOW:
        raise EncodeError(f"SYNC counter {counter} outside 1..{SYNC_COUNTER_OVERFLOW}")
    return (counter - 1 + steps) % SYNC_COUNTER_OVERFLOW + 1


def sync_counter_steps(previous: int, current: int) -> int:
    """How many SYNC cycles lie between two counters (1..240; 240 when equal)."""
    for value in (previous, current):
        if not 1 <= value <= SYNC_COUNTER_OVERFLOW:
            raise DecodeError(f"SYNC counter {value} outside 1..{SYNC_COUNTER_OVERFLOW}")
    steps = (current - previous) % SYNC_COUNTER_OVERFLOW
    return steps or SYNC_COUNTER_OVERFLOW
