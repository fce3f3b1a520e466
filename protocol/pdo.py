"""The PDO mappings of the KYCT drive and their codecs (default mapping after power-up).

========  ===========  ======  ==========================================================
PDO       COB-ID       Bytes   Content (little endian)
========  ===========  ======  ==========================================================
RPDO1     0x200+node   3       controlword u16 (0x6040), modes of operation i8 (0x6060)
RPDO2     0x300+node   7       ip setpoint i32 (0x60C1:01), slot u16 (0x2010:01),
                               flags u8 (0x2010:02)
RPDO3     0x400+node   8       target position i32 (0x607A), profile velocity u32 (0x6081)
TPDO1     0x180+node   8       position actual i32 (0x6064), statusword u16 (0x6041),
                               drive period counter u16 (0x2011)
TPDO2     0x280+node   5       statusword u16 (0x6041), modes of operation display i8
                               (0x6061), error code u16 (0x603F); on change + 100 ms
TPDO3     0x380+node   8       velocity actual i32 (0x606C), following error actual i32
                               (0x60F4) -- disabled by default
========  ===========  ======  ==========================================================

RPDO4 and TPDO4 exist but are disabled (COB-ID bit 31 set) and unmapped.
"""

from __future__ import annotations

import contextlib
import enum
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar

from dockctl.protocol import objects as od
from dockctl.protocol import timing
from dockctl.protocol._fields import I32, U16, U32, check_enum, check_int, check_length, enum_from
from dockctl.protocol.cia402 import OpMode, state_from_statusword
from dockctl.protocol.cobid import Function, check_node_id, cob_id, parse_cob_id
from dockctl.protocol.emcy import EmcyCode, code_from, code_value
from dockctl.protocol.errors import DecodeError, EncodeError


@dataclass(frozen=True)
class MappedObject:
    """One PDO mapping entry: object (index, subindex) and its size in bits."""

    index: int
    subindex: int
    bits: int

    @property
    def mapping_value(self) -> int:
        """The UNSIGNED32 written to 0x16xx / 0x1Axx: ``index << 16 | subindex << 8 | bits``."""
        return self.index << 16 | self.subindex << 8 | self.bits


@dataclass(frozen=True)
class PdoMapping:
    """A PDO's communication and mapping parameters as this drive ships them."""

    function: Function
    number: int  # 1..4
    entries: tuple[MappedObject, ...]
    transmission_type: int
    event_timer_ms: int = 0
    enabled: bool = True

    @property
    def is_rpdo(self) -> bool:
        return self.function.name.startswith("RPDO")

    @property
    def comm_index(self) -> int:
        base = od.RPDO_COMM_BASE if self.is_rpdo else od.TPDO_COMM_BASE
        return base + self.number - 1

    @property
    def map_index(self) -> int:
        base = od.RPDO_MAP_BASE if self.is_rpdo else od.TPDO_MAP_BASE
        return base + self.number - 1

    @property
    def length(self) -> int:
        return sum(e.bits for e in self.entries) // 8

    def cob_id_value(self, node_id: int) -> int:
        """0x14xx/0x18xx sub 1: the COB-ID with bit 31 set when disabled."""
        value = cob_id(self.function, node_id)
        return value | (0 if self.enabled else od.PDO_COB_ID_INVALID)


RPDO1_CONTROL = PdoMapping(
    Function.RPDO1,
    1,
    (MappedObject(od.CONTROLWORD, 0, 16), MappedObject(od.MODES_OF_OPERATION, 0, 8)),
    od.TRANSMISSION_TYPE_EVENT_MANUFACTURER,
)
RPDO2_SETPOINT = PdoMapping(
    Function.RPDO2,
    2,
    (
        MappedObject(od.INTERPOLATION_DATA_RECORD, od.INTERPOLATION_DATA_POSITION, 32),
        MappedObject(od.SETPOINT_TAG, od.SETPOINT_TAG_SLOT, 16),
        MappedObject(od.SETPOINT_TAG, od.SETPOINT_TAG_FLAGS, 8),
    ),
    od.TRANSMISSION_TYPE_EVENT_MANUFACTURER,
)
RPDO3_TARGET = PdoMapping(
    Function.RPDO3,
    3,
    (MappedObject(od.TARGET_POSITION, 0, 32), MappedObject(od.PROFILE_VELOCITY, 0, 32)),
    od.TRANSMISSION_TYPE_EVENT_MANUFACTURER,
)
RPDO4_UNUSED = PdoMapping(
    Function.RPDO4, 4, (), od.TRANSMISSION_TYPE_EVENT_MANUFACTURER, enabled=False
)
TPDO1_FEEDBACK = PdoMapping(
    Function.TPDO1,
    1,
    (
        MappedObject(od.POSITION_ACTUAL_VALUE, 0, 32),
        MappedObject(od.STATUSWORD, 0, 16),
        MappedObject(od.DRIVE_PERIOD_COUNTER, 0, 16),
    ),
    od.TRANSMISSION_TYPE_EVENT_MANUFACTURER,
    event_timer_ms=timing.DEFAULT_PERIOD_US // 1000,  # one per interpolation period
)
TPDO2_STATUS = PdoMapping(
    Function.TPDO2,
    2,
    (
        MappedObject(od.STATUSWORD, 0, 16),
        MappedObject(od.MODES_OF_OPERATION_DISPLAY, 0, 8),
        MappedObject(od.ERROR_CODE, 0, 16),
    ),
    od.TRANSMISSION_TYPE_EVENT_MANUFACTURER,
    event_timer_ms=100,  # keep-alive: python-canopen waits <= 0.2 s for a "periodic" TPDO
)
TPDO3_DIAGNOSTICS = PdoMapping(
    Function.TPDO3,
    3,
    (
        MappedObject(od.VELOCITY_ACTUAL_VALUE, 0, 32),
        MappedObject(od.FOLLOWING_ERROR_ACTUAL_VALUE, 0, 32),
    ),
    od.TRANSMISSION_TYPE_EVENT_MANUFACTURER,
    event_timer_ms=timing.DEFAULT_PERIOD_US // 1000,
    enabled=False,
)
TPDO4_UNUSED = PdoMapping(
    Function.TPDO4, 4, (), od.TRANSMISSION_TYPE_EVENT_MANUFACTURER, enabled=False
)

RPDOS = (RPDO1_CONTROL, RPDO2_SETPOINT, RPDO3_TARGET, RPDO4_UNUSED)
TPDOS = (TPDO1_FEEDBACK, TPDO2_STATUS, TPDO3_DIAGNOSTICS, TPDO4_UNUSED)


def _expect(can_id: int, function: Function) -> int:
    found, node_id = parse_cob_id(can_id)
    if found is not function or node_id is None:
        raise DecodeError(f"CAN id 0x{can_id:03X} is {found.name}, not {function.name}")
    return node_id


def _check_statusword(statusword: int) -> None:
    check_int("statusword", statusword, U16)
    try:
        state_from_statusword(statusword)
    except DecodeError as err:
        raise EncodeError(str(err)) from err


@contextlib.contextmanager
def _decoding(what: str) -> Iterator[None]:
    """Turn EncodeError raised while building a decoded message into DecodeError."""
    try:
        yield
    except EncodeError as err:
        raise DecodeError(f"{what}: {err}") from err


class _Pdo:
    """What every PDO codec below shares: its CAN function and its byte layout (the table
    above); ``node_id`` is each message's first field."""

    _function: ClassVar[Function]
    _layout: ClassVar[struct.Struct]
    node_id: int  # a field of each message (a dataclass takes no field from this base)

    def _frame(self, *values: int) -> tuple[int, bytes]:
        return cob_id(self._function, self.node_id), self._layout.pack(*values)

    @classmethod
    def _unpack(cls, can_id: int, data: bytes) -> tuple[int, tuple]:
        """(node id, the values in layout order) of a frame of this PDO."""
        node_id = _expect(can_id, cls._function)
        check_length(cls._function.name, data, cls._layout.size)
        return node_id, cls._layout.unpack(data)


@dataclass(frozen=True)
class ControlPdo(_Pdo):
    """RPDO1: controlword and mode of operation (event-driven, acted on at reception)."""

    _function = Function.RPDO1
    _layout = struct.Struct("<Hb")

    node_id: int
    controlword: int
    op_mode: OpMode

    def __post_init__(self) -> None:
        check_node_id(self.node_id)
        check_int("controlword", self.controlword, U16)
        check_enum("op_mode", self.op_mode, OpMode)

    def encode(self) -> tuple[int, bytes]:
        return self._frame(self.controlword, self.op_mode.value)

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> ControlPdo:
        node_id, values = cls._unpack(can_id, data)
        controlword, mode = values
        with _decoding("RPDO1"):
            return cls(node_id, controlword, enum_from("op_mode", mode, OpMode))


class SetpointFlags(enum.IntFlag):
    """0x2010:02 setpoint flags; bits 1-7 reserved (must be 0)."""

    NONE = 0
    END = 1  # last setpoint of the stream: hold it afterwards, no underrun


@dataclass(frozen=True)
class SetpointPdo(_Pdo):
    """RPDO2: one interpolated-position setpoint for one slot (one frame per axis per period).

    Attributes:
        position_counts: 0x60C1:01, where the axis must be at motion time ``slot * period``.
        slot: 0x2010:01, slot index mod 2^16 (0 = the slot applied at the start SYNC).
        flags: 0x2010:02, :class:`SetpointFlags`.
    """

    _function = Function.RPDO2
    _layout = struct.Struct("<iHB")

    node_id: int
    position_counts: int
    slot: int
    flags: SetpointFlags = SetpointFlags.NONE

    def __post_init__(self) -> None:
        check_node_id(self.node_id)
        check_int("position_counts", self.position_counts, I32)
        check_int("slot", self.slot, U16)
        if not isinstance(self.flags, SetpointFlags):
            raise EncodeError(f"flags must be SetpointFlags, got {self.flags!r}")

    def encode(self) -> tuple[int, bytes]:
        return self._frame(self.position_counts, self.slot, int(self.flags))

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> SetpointPdo:
        node_id, values = cls._unpack(can_id, data)
        position, slot, flags = values
        if flags & ~int(SetpointFlags.END):
            raise DecodeError(f"RPDO2: reserved setpoint flag bits set in 0x{flags:02X}")
        return cls(node_id, position, slot, SetpointFlags(flags))


@dataclass(frozen=True)
class TargetPdo(_Pdo):
    """RPDO3: profile-position target (0x607A) and profile velocity (0x6081), counts, counts/s.

    Taken on the next rising edge of controlword bit 4 (new set-point) in mode 1.
    """

    _function = Function.RPDO3
    _layout = struct.Struct("<iI")

    node_id: int
    target_position_counts: int
    profile_velocity_counts_s: int

    def __post_init__(self) -> None:
        check_node_id(self.node_id)
        check_int("target_position_counts", self.target_position_counts, I32)
        check_int("profile_velocity_counts_s", self.profile_velocity_counts_s, U32)

    def encode(self) -> tuple[int, bytes]:
        return self._frame(self.target_position_counts, self.profile_velocity_counts_s)

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> TargetPdo:
        node_id, values = cls._unpack(can_id, data)
        return cls(node_id, *values)


@dataclass(frozen=True)
class FeedbackPdo(_Pdo):
    """TPDO1: feedback once per interpolation period (0x60C2) by the drive's clock.

    Attributes:
        position_counts: 0x6064 position actual value (quantised by the feedback sensor).
        statusword: 0x6041.
        period_counter: 0x2011, +1 per interpolation period (mod 2^16); zeroed at the start
            SYNC, so during a stream it is the slot applied in this period. A step of more than
            one between consecutive frames means a lost frame.
    """

    _function = Function.TPDO1
    _layout = struct.Struct("<iHH")

    node_id: int
    position_counts: int
    statusword: int
    period_counter: int

    def __post_init__(self) -> None:
        check_node_id(self.node_id)
        check_int("position_counts", self.position_counts, I32)
        _check_statusword(self.statusword)
        check_int("period_counter", self.period_counter, U16)

    def encode(self) -> tuple[int, bytes]:
        return self._frame(self.position_counts, self.statusword, self.period_counter)

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> FeedbackPdo:
        node_id, values = cls._unpack(can_id, data)
        with _decoding("TPDO1"):
            return cls(node_id, *values)


@dataclass(frozen=True)
class StatusPdo(_Pdo):
    """TPDO2: sent at once whenever statusword, mode display or error code changes, and every
    0x1801:05 ms (default 100 ms) without a change."""

    _function = Function.TPDO2
    _layout = struct.Struct("<HbH")

    node_id: int
    statusword: int
    op_mode_display: OpMode
    error_code: EmcyCode | int  # 0x603F: the member when known, else the raw u16 (as Emcy)

    def __post_init__(self) -> None:
        check_node_id(self.node_id)
        _check_statusword(self.statusword)
        check_enum("op_mode_display", self.op_mode_display, OpMode)
        object.__setattr__(self, "error_code", code_from(self.error_code))

    def encode(self) -> tuple[int, bytes]:
        return self._frame(self.statusword, self.op_mode_display.value,
                           code_value(self.error_code))

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> StatusPdo:
        node_id, values = cls._unpack(can_id, data)
        statusword, mode, code = values
        with _decoding("TPDO2"):
            return cls(
                node_id,
                statusword,
                enum_from("op_mode_display", mode, OpMode),
                code_from(code),
            )


@dataclass(frozen=True)
class DiagnosticsPdo(_Pdo):
    """TPDO3 (disabled by default): velocity actual (counts/s), following error (counts)."""

    _function = Function.TPDO3
    _layout = struct.Struct("<ii")

    node_id: int
    velocity_counts_s: int
    following_error_counts: int

    def __post_init__(self) -> None:
        check_node_id(self.node_id)
        check_int("velocity_counts_s", self.velocity_counts_s, I32)
        check_int("following_error_counts", self.following_error_counts, I32)

    def encode(self) -> tuple[int, bytes]:
        return self._frame(self.velocity_counts_s, self.following_error_counts)

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> DiagnosticsPdo:
        node_id, values = cls._unpack(can_id, data)
        return cls(node_id, *values)
