"""EMCY error codes of the KYCT drive and the error register bits each sets (CiA 301 §7.2.7).

An EMCY frame is ``u16 error code, u8 error register (0x1001), 5 manufacturer bytes``; this
drive fills the 5 bytes as ``u16 statusword, u16 slot, u8 detail`` (see :mod:`dockctl.protocol.frames`).
A receiver decodes every EMCY with :func:`decode`: the code counts whatever the other bytes are.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

from dockctl.protocol.cia402 import state_from_statusword
from dockctl.protocol.errors import DecodeError, EncodeError

# 0x1001 error register bits (CiA 301 table 48)
ER_GENERIC = 1 << 0
ER_CURRENT = 1 << 1
ER_VOLTAGE = 1 << 2
ER_TEMPERATURE = 1 << 3
ER_COMMUNICATION = 1 << 4
ER_DEVICE_PROFILE = 1 << 5
ER_MANUFACTURER = 1 << 7


class EmcyCode(enum.Enum):
    """Error codes this drive sends; value = the u16 on the wire."""

    NO_ERROR = 0x0000  # error reset: the latched condition was cleared
    HOST_HEARTBEAT_LOST = 0x8130  # CiA 301: life guard / heartbeat error (0x1016 timeout)
    FOLLOWING_ERROR = 0x8611  # CiA 402: |0x60F4| > 0x6065 for longer than 0x6066
    SOFTWARE_LIMIT = 0x8612  # CiA 402 "reference limit": a setpoint outside 0x607D
    MOTOR_BLOCKED = 0x7121  # CiA 402: stall / missed steps detected
    ENCODER_GLITCH = 0x7305  # CiA 402: incremental sensor 1 fault (feedback jump)
    NETWORK_ESTOP = 0x9000  # CiA 301 "external": NMT e-stop (abort connection)
    SETPOINT_UNDERRUN = 0xFF01  # the setpoint for a due slot had not arrived (late or never)
    SETPOINT_SEQUENCE = 0xFF02  # a setpoint with a slot other than the expected next one
    BUFFER_OVERFLOW = 0xFF03  # a setpoint arrived with the buffer full (0x60C4:02)
    POSITIVE_LIMIT_SWITCH = 0xFF10  # hardware limit switch tripped (outside homing)
    NEGATIVE_LIMIT_SWITCH = 0xFF11
    HOMING_FAILED = 0xFF20  # homing error (detail byte: HomingFailure)


#: Error register (0x1001) value that accompanies each code; 0 only for NO_ERROR.
ERROR_REGISTER: dict[EmcyCode, int] = {
    EmcyCode.NO_ERROR: 0,
    EmcyCode.HOST_HEARTBEAT_LOST: ER_GENERIC | ER_COMMUNICATION,
    EmcyCode.FOLLOWING_ERROR: ER_GENERIC | ER_DEVICE_PROFILE,
    EmcyCode.SOFTWARE_LIMIT: ER_GENERIC | ER_DEVICE_PROFILE,
    EmcyCode.MOTOR_BLOCKED: ER_GENERIC | ER_DEVICE_PROFILE,
    EmcyCode.ENCODER_GLITCH: ER_GENERIC | ER_DEVICE_PROFILE,
    EmcyCode.NETWORK_ESTOP: ER_GENERIC | ER_COMMUNICATION,
    EmcyCode.SETPOINT_UNDERRUN: ER_GENERIC | ER_COMMUNICATION | ER_MANUFACTURER,
    EmcyCode.SETPOINT_SEQUENCE: ER_GENERIC | ER_COMMUNICATION | ER_MANUFACTURER,
    EmcyCode.BUFFER_OVERFLOW: ER_GENERIC | ER_COMMUNICATION | ER_MANUFACTURER,
    EmcyCode.POSITIVE_LIMIT_SWITCH: ER_GENERIC | ER_DEVICE_PROFILE | ER_MANUFACTURER,
    EmcyCode.NEGATIVE_LIMIT_SWITCH: ER_GENERIC | ER_DEVICE_PROFILE | ER_MANUFACTURER,
    EmcyCode.HOMING_FAILED: ER_GENERIC | ER_DEVICE_PROFILE | ER_MANUFACTURER,
}


class Reaction(enum.Enum):
    """What the drive does on the condition (see docs/protocol.md §EMCY)."""

    NONE = "none"  # report only (NO_ERROR)
    FAULT = "fault"  # fault reaction (0x605E: quick-stop ramp), then FAULT, latched
    ABORT_CONNECTION = "abort connection"  # 0x6007 (default: quick stop, QUICK STOP ACTIVE)
    HOMING_ERROR = "homing error"  # stop at homing deceleration, statusword bit 13; no FAULT


REACTION: dict[EmcyCode, Reaction] = {
    EmcyCode.NO_ERROR: Reaction.NONE,
    EmcyCode.HOST_HEARTBEAT_LOST: Reaction.ABORT_CONNECTION,
    EmcyCode.FOLLOWING_ERROR: Reaction.FAULT,
    EmcyCode.SOFTWARE_LIMIT: Reaction.FAULT,
    EmcyCode.MOTOR_BLOCKED: Reaction.FAULT,
    EmcyCode.ENCODER_GLITCH: Reaction.FAULT,
    EmcyCode.NETWORK_ESTOP: Reaction.ABORT_CONNECTION,
    EmcyCode.SETPOINT_UNDERRUN: Reaction.FAULT,
    EmcyCode.SETPOINT_SEQUENCE: Reaction.FAULT,
    EmcyCode.BUFFER_OVERFLOW: Reaction.FAULT,
    EmcyCode.POSITIVE_LIMIT_SWITCH: Reaction.FAULT,
    EmcyCode.NEGATIVE_LIMIT_SWITCH: Reaction.FAULT,
    EmcyCode.HOMING_FAILED: Reaction.HOMING_ERROR,
}


class HomingFailure(enum.Enum):
    """EMCY detail byte for HOMING_FAILED."""

    TIMEOUT = 1  # homing did not complete within the drive's stroke-based timeout
    SWITCH_NOT_FOUND = 2  # reached a limit switch (or the stroke end) without the home switch
    UNSUPPORTED_METHOD = 3  # 0x6098 holds a method this drive does not implement
    HALTED = 4  # reserved: not sent (a halt interrupts homing like bit 4 falling, no EMCY)


class LimitSwitch(enum.Enum):
    """EMCY detail byte for the limit-switch codes and for SOFTWARE_LIMIT."""

    NEGATIVE = 1
    POSITIVE = 2


#: The CiA 301 error code classes (table 21: the high byte, or its high nibble); 0x00xx other
#: than 0x0000 (error reset) is no class.
_CLASSES: tuple[tuple[int, int, str], ...] = (
    (0xFF00, 0xFF00, "device specific"),
    (0xF000, 0xFF00, "additional functions"),
    (0x9000, 0xFF00, "external"),
    (0x8000, 0xF000, "monitoring"),
    (0x7000, 0xF000, "additional modules"),
    (0x6000, 0xF000, "device software"),
    (0x5000, 0xFF00, "device hardware"),
    (0x4000, 0xF000, "temperature"),
    (0x3000, 0xF000, "voltage"),
    (0x2000, 0xF000, "current"),
    (0x1000, 0xFF00, "generic"),
    (0x0000, 0xFF00, "unclassified"),
)


def code_from(value: int) -> EmcyCode | int:
    """The ``EmcyCode`` member of a u16 error code, or the int itself when this drive does not
    define it (a code from another device or a newer firmware: still an error).

    Raises:
        EncodeError: not an int within 0..0xFFFF.
    """
    if isinstance(value, EmcyCode):
        return value
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 0xFFFF:
        raise EncodeError(f"EMCY code {value!r} is not a u16")
    try:
        return EmcyCode(value)
    except ValueError:
        return value


def code_value(code: EmcyCode | int) -> int:
    """The u16 of a code given as a member or an int."""
    return code.value if isinstance(code, EmcyCode) else int(code)


def code_class(code: EmcyCode | int) -> str:
    """The CiA 301 class of an error code (``0x4310`` -> ``"temperature"``, ``0x9001`` ->
    ``"external"``); ``"reserved"`` for the ranges CiA 301 leaves unused."""
    value = code_value(code)
    for base, mask, name in _CLASSES:
        if value & mask == base:
            return name
    return "reserved"


def describe_emcy(code: EmcyCode | int) -> str:
    """One phrase for an error code: the name of a code this drive defines, else its CiA 301
    class with the raw value (``0x4310`` -> ``"temperature error 0x4310 (not a KYCT code)"``).
    """
    value = code_value(code)
    known = code_from(value)
    if isinstance(known, EmcyCode):
        return f"{known.name.lower().replace('_', ' ')} (0x{value:04X})"
    return f"{code_class(value)} error 0x{value:04X} (not a KYCT code)"


@dataclass(frozen=True)
class EmcyReport:
    """A received EMCY, decoded the one way the host decodes every EMCY (:func:`decode`).

    Any 8-byte EMCY decodes: the error code and register are CiA 301's and always present;
    the five manufacturer bytes are this drive's ``u16 statusword, u16 slot, u8 detail`` only
    when the statusword is one a CiA 402 drive can report (``statusword``, ``slot``,
    ``detail`` are None otherwise: a device of another make, or a corrupted frame, whose
    error code still counts).

    Attributes:
        node_id: the sender (COB-ID − 0x080).
        code: the :class:`EmcyCode` member, or the raw u16 for a code this drive does not use.
        error_register: 0x1001 as sent.
        manufacturer: the five manufacturer-specific bytes as sent.
        statusword, slot, detail: this drive's manufacturer field, or None.
    """

    node_id: int
    code: EmcyCode | int
    error_register: int
    manufacturer: bytes
    statusword: int | None = None
    slot: int | None = None
    detail: int | None = None

    @property
    def is_error(self) -> bool:
        """Every code but 0x0000 ("error reset / no error") reports an error."""
        return code_value(self.code) != 0

    @property
    def kyct(self) -> bool:
        """Whether the manufacturer bytes decoded as this drive's (statusword, slot, detail)."""
        return self.statusword is not None

    def data(self) -> bytes:
        """The 8 data bytes as received."""
        return _EMCY_HEAD.pack(code_value(self.code), self.error_register) + self.manufacturer


_EMCY_HEAD = struct.Struct("<HB")
_KYCT_FIELD = struct.Struct("<HHB")
EMCY_BASE = 0x080
EMCY_LENGTH = 8


def decode(can_id: int, data: bytes) -> EmcyReport:
    """Decode an EMCY frame (COB-ID 0x081..0x0FF, 8 bytes), whatever its manufacturer bytes.

    Raises:
        DecodeError: not an EMCY COB-ID, or not 8 bytes (CiA 301 §7.2.7.3.1).
    """
    node_id = can_id - EMCY_BASE
    if isinstance(can_id, bool) or not isinstance(can_id, int) or not 1 <= node_id <= 127:
        raise DecodeError(f"CAN id {can_id!r} is not an EMCY COB-ID (0x081..0x0FF)")
    data = bytes(data)
    if len(data) != EMCY_LENGTH:
        raise DecodeError(f"EMCY: {len(data)} bytes, CiA 301 sends {EMCY_LENGTH}")
    value, register = _EMCY_HEAD.unpack_from(data)
    manufacturer = data[_EMCY_HEAD.size:]
    statusword, slot, detail = _KYCT_FIELD.unpack(manufacturer)
    try:
        state_from_statusword(statusword)
    except DecodeError:
        return EmcyReport(node_id, code_from(value), register, manufacturer)
    return EmcyReport(node_id, code_from(value), register, manufacturer, statusword, slot, detail)
