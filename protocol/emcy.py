"""EMCY error codes of the KYCT drive and the error register bits each sets (CiA 301 §7.2.7).

An EMCY frame is ``u16 error code, u8 error register (0x1001), 5 manufacturer bytes``; this
drive fills the 5 bytes as ``u16 statusword, u16 slot, u8 detail`` (see :mod:`dockctl.protocol.frames`).
"""

from __future__ import annotations

import enum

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
    NETWORK_ESTOP = 0x9000  # CiA 301 "external error": NMT e-stop (abort connection)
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
    HALTED = 4  # controlword halt (bit 8) interrupted the homing


class LimitSwitch(enum.Enum):
    """EMCY detail byte for the limit-switch codes and for SOFTWARE_LIMIT."""

    NEGATIVE = 1
    POSITIVE = 2
