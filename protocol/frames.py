"""Codecs of the CiA 301 service frames: NMT, SYNC, heartbeat / boot-up, EMCY.

Every message is a frozen dataclass with ``encode() -> (can_id, bytes)`` and a
``decode(can_id, data)`` classmethod; :func:`dockctl.protocol.codec.decode` dispatches on the CAN id.
Byte order is little endian (CiA 301).
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

from dockctl.protocol._fields import U8, U16, check_enum, check_int, check_length, enum_from
from dockctl.protocol.cia402 import state_from_statusword
from dockctl.protocol.cobid import (
    NMT_COB_ID,
    SYNC_COB_ID,
    Function,
    check_node_id,
    cob_id,
    parse_cob_id,
)
from dockctl.protocol.emcy import EmcyCode, code_from, code_value
from dockctl.protocol.errors import DecodeError, EncodeError
from dockctl.protocol.timing import SYNC_COUNTER_OVERFLOW


def _expect(can_id: int, function: Function) -> int | None:
    found, node_id = parse_cob_id(can_id)
    if found is not function:
        raise DecodeError(f"CAN id 0x{can_id:03X} is {found.name}, not {function.name}")
    return node_id


class NmtCommandSpecifier(enum.Enum):
    """NMT node control command specifiers (CiA 301 §7.2.8.3.1)."""

    START = 0x01  # -> OPERATIONAL
    STOP = 0x02  # -> STOPPED (an abort-connection event on this drive)
    ENTER_PRE_OPERATIONAL = 0x80  # -> PRE-OPERATIONAL (the e-stop frame when broadcast)
    RESET_NODE = 0x81
    RESET_COMMUNICATION = 0x82


@dataclass(frozen=True)
class NmtCommand:
    """NMT node control, COB-ID 0x000: ``[command, node id]``; node id 0 = all nodes."""

    command: NmtCommandSpecifier
    node_id: int = 0  # 0 broadcast

    def __post_init__(self) -> None:
        check_enum("command", self.command, NmtCommandSpecifier)
        if self.node_id != 0:
            check_node_id(self.node_id)

    def encode(self) -> tuple[int, bytes]:
        return NMT_COB_ID, bytes((self.command.value, self.node_id))

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> NmtCommand:
        _expect(can_id, Function.NMT)
        check_length("NMT", data, 2)
        command = enum_from("NMT command", data[0], NmtCommandSpecifier)
        if data[1] > 127:
            raise DecodeError(f"NMT node id {data[1]} outside 0..127")
        return cls(command, data[1])


#: The e-stop frame: NMT Enter-Pre-operational to all nodes (``000#8000``).
ESTOP = NmtCommand(NmtCommandSpecifier.ENTER_PRE_OPERATIONAL, 0)


@dataclass(frozen=True)
class Sync:
    """SYNC, COB-ID 0x080: no data, or one counter byte 1..240 (0x1019)."""

    counter: int | None = None

    def __post_init__(self) -> None:
        if self.counter is not None:
            check_int("SYNC counter", self.counter, (1, SYNC_COUNTER_OVERFLOW))

    def encode(self) -> tuple[int, bytes]:
        return SYNC_COB_ID, b"" if self.counter is None else bytes((self.counter,))

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> Sync:
        _expect(can_id, Function.SYNC)
        check_length("SYNC", data, 0, 1)
        if not data:
            return cls(None)
        if not 1 <= data[0] <= SYNC_COUNTER_OVERFLOW:
            raise DecodeError(f"SYNC counter {data[0]} outside 1..{SYNC_COUNTER_OVERFLOW}")
        return cls(data[0])


class NmtState(enum.Enum):
    """Heartbeat state byte (CiA 301 §7.2.8.3.2.1); BOOT_UP is the boot-up message."""

    BOOT_UP = 0x00
    STOPPED = 0x04
    OPERATIONAL = 0x05
    PRE_OPERATIONAL = 0x7F


@dataclass(frozen=True)
class Heartbeat:
    """Heartbeat / boot-up, COB-ID 0x700 + node id: one state byte (no toggle bit)."""

    node_id: int
    state: NmtState

    def __post_init__(self) -> None:
        check_node_id(self.node_id)
        check_enum("state", self.state, NmtState)

    def encode(self) -> tuple[int, bytes]:
        return cob_id(Function.HEARTBEAT, self.node_id), bytes((self.state.value,))

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> Heartbeat:
        node_id = _expect(can_id, Function.HEARTBEAT)
        check_length("heartbeat", data, 1)
        return cls(node_id, enum_from("heartbeat state", data[0], NmtState))


_EMCY = struct.Struct("<HBHHB")


@dataclass(frozen=True)
class Emcy:
    """EMCY, COB-ID 0x080 + node id, 8 bytes.

    Layout: ``u16 error code, u8 error register (0x1001), u16 statusword, u16 slot, u8 detail``.
    The last five are this drive's manufacturer-specific field: the statusword at the event
    (so the host sees the resulting CiA 402 state even where PDOs are off), the interpolation
    slot (mod 2^16) being applied (or the period counter outside a stream) and a code-specific
    detail byte (:class:`dockctl.protocol.emcy.HomingFailure`, :class:`dockctl.protocol.emcy.LimitSwitch`, 0).

    ``code`` is the :class:`EmcyCode` member when this drive defines the value, else the raw
    int (any u16 decodes: an unknown code is still an error, see ``describe_emcy``); an int
    that names a known code is stored as its member, so both spellings compare equal.
    """

    node_id: int
    code: EmcyCode | int
    error_register: int
    statusword: int
    slot: int = 0
    detail: int = 0

    def __post_init__(self) -> None:
        check_node_id(self.node_id)
        object.__setattr__(self, "code", code_from(self.code))
        check_int("error_register", self.error_register, U8)
        check_int("statusword", self.statusword, U16)
        check_int("slot", self.slot, U16)
        check_int("detail", self.detail, U8)
        try:
            state_from_statusword(self.statusword)
        except DecodeError as err:
            raise EncodeError(str(err)) from err

    def encode(self) -> tuple[int, bytes]:
        data = _EMCY.pack(
            code_value(self.code), self.error_register, self.statusword, self.slot, self.detail
        )
        return cob_id(Function.EMCY, self.node_id), data

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> Emcy:
        node_id = _expect(can_id, Function.EMCY)
        check_length("EMCY", data, 8)
        code, register, statusword, slot, detail = _EMCY.unpack(data)
        try:
            return cls(node_id, code_from(code), register, statusword, slot, detail)
        except EncodeError as err:
            raise DecodeError(f"EMCY: {err}") from err
