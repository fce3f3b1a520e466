"""CiA 402 drive profile: states, modes, controlword commands and statusword bits.

The state machine is CiA 402 §6.3 (figure in docs/protocol.md). States and modes are
``enum.Enum`` members; :func:`state_from_statusword` is the only place that decodes bits 0-6.
"""

from __future__ import annotations

import enum

from dockctl.protocol.errors import DecodeError, EncodeError

# --- controlword (0x6040) bits ------------------------------------------------------------
CW_SWITCH_ON = 1 << 0
CW_ENABLE_VOLTAGE = 1 << 1
CW_QUICK_STOP = 1 << 2  # active LOW: 0 requests a quick stop
CW_ENABLE_OPERATION = 1 << 3
CW_NEW_SETPOINT = 1 << 4  # pp: new set-point; hm: homing operation start; ip: ip enable
CW_HOMING_START = CW_NEW_SETPOINT
CW_IP_ENABLE = CW_NEW_SETPOINT
CW_CHANGE_SET_IMMEDIATELY = 1 << 5  # pp only
CW_ABS_REL = 1 << 6  # pp only: 1 = target is relative
CW_FAULT_RESET = 1 << 7  # rising edge
CW_HALT = 1 << 8

# --- statusword (0x6041) bits -------------------------------------------------------------
SW_READY_TO_SWITCH_ON = 1 << 0
SW_SWITCHED_ON = 1 << 1
SW_OPERATION_ENABLED = 1 << 2
SW_FAULT = 1 << 3
SW_VOLTAGE_ENABLED = 1 << 4
SW_QUICK_STOP = 1 << 5  # active LOW: 0 = quick stop active
SW_SWITCH_ON_DISABLED = 1 << 6
SW_WARNING = 1 << 7
SW_REMOTE = 1 << 9  # always 1: controlword is obeyed
SW_TARGET_REACHED = 1 << 10
SW_INTERNAL_LIMIT_ACTIVE = 1 << 11  # a limit switch or 0x607D limit is active
SW_OP_MODE_12 = 1 << 12  # pp: set-point acknowledge; hm: homing attained; ip: ip mode active
SW_OP_MODE_13 = 1 << 13  # pp: following error; hm: homing error; ip: following error
SW_SETPOINT_ACKNOWLEDGE = SW_OP_MODE_12
SW_HOMING_ATTAINED = SW_OP_MODE_12
SW_IP_MODE_ACTIVE = SW_OP_MODE_12
SW_HOMING_ERROR = SW_OP_MODE_13
SW_FOLLOWING_ERROR = SW_OP_MODE_13
SW_BRAKE_ENGAGED = 1 << 14  # manufacturer: the holding brake holds (0x2050:03)
SW_HOMED = 1 << 15  # manufacturer: position referenced (cleared at power-up, reset, stall)


class State(enum.Enum):
    """CiA 402 power drive system states (value = the name CiA 402 uses)."""

    NOT_READY_TO_SWITCH_ON = "NOT READY TO SWITCH ON"
    SWITCH_ON_DISABLED = "SWITCH ON DISABLED"
    READY_TO_SWITCH_ON = "READY TO SWITCH ON"
    SWITCHED_ON = "SWITCHED ON"
    OPERATION_ENABLED = "OPERATION ENABLED"
    QUICK_STOP_ACTIVE = "QUICK STOP ACTIVE"
    FAULT_REACTION_ACTIVE = "FAULT REACTION ACTIVE"
    FAULT = "FAULT"


# (mask, value) on statusword bits 0-3, 5, 6 (CiA 402 table 30)
_STATE_BITS: tuple[tuple[State, int, int], ...] = (
    (State.NOT_READY_TO_SWITCH_ON, 0x4F, 0x00),
    (State.SWITCH_ON_DISABLED, 0x4F, 0x40),
    (State.READY_TO_SWITCH_ON, 0x6F, 0x21),
    (State.SWITCHED_ON, 0x6F, 0x23),
    (State.OPERATION_ENABLED, 0x6F, 0x27),
    (State.QUICK_STOP_ACTIVE, 0x6F, 0x07),
    (State.FAULT_REACTION_ACTIVE, 0x4F, 0x0F),
    (State.FAULT, 0x4F, 0x08),
)

#: The statusword bits 0-6 a drive reports in each state (what a drive sets).
STATE_STATUSWORD_BITS: dict[State, int] = {
    State.NOT_READY_TO_SWITCH_ON: 0x00,
    State.SWITCH_ON_DISABLED: 0x40,
    State.READY_TO_SWITCH_ON: 0x21,
    State.SWITCHED_ON: 0x23,
    State.OPERATION_ENABLED: 0x27,
    State.QUICK_STOP_ACTIVE: 0x07,
    State.FAULT_REACTION_ACTIVE: 0x0F,
    State.FAULT: 0x08,
}
# Bit 4 (voltage enabled) is 1 in SWITCHED ON, OPERATION ENABLED, QUICK STOP ACTIVE and
# FAULT REACTION ACTIVE on this drive; it is outside the masks above.

STATE_BITS_MASK = 0x6F


def state_from_statusword(statusword: int) -> State:
    """The CiA 402 state encoded in ``statusword`` bits 0-3, 5, 6.

    Raises:
        DecodeError: the bits match no state (CiA 402 leaves such patterns undefined).
    """
    if not 0 <= statusword <= 0xFFFF:
        raise DecodeError(f"statusword {statusword!r} outside 0..0xFFFF")
    for state, mask, value in _STATE_BITS:
        if statusword & mask == value:
            return state
    raise DecodeError(f"statusword 0x{statusword:04X} encodes no CiA 402 state")


def statusword_for(state: State, extra_bits: int = 0) -> int:
    """A statusword for a drive in ``state`` with ``extra_bits`` (bits 4 and 7-15) set.

    Raises:
        EncodeError: ``extra_bits`` touches a state bit (0-3, 5, 6).
    """
    if extra_bits & STATE_BITS_MASK or not 0 <= extra_bits <= 0xFFFF:
        raise EncodeError(f"extra statusword bits 0x{extra_bits:X} overlap the state bits")
    voltage = SW_VOLTAGE_ENABLED if state in _VOLTAGE_ON else 0
    return STATE_STATUSWORD_BITS[state] | voltage | extra_bits


_VOLTAGE_ON = frozenset(
    {
        State.SWITCHED_ON,
        State.OPERATION_ENABLED,
        State.QUICK_STOP_ACTIVE,
        State.FAULT_REACTION_ACTIVE,
    }
)


class Command(enum.Enum):
    """Device control commands (CiA 402 table 28); value = controlword bits 0-3 and 7."""

    SHUTDOWN = 0x0006  # transitions 2, 6, 8
    SWITCH_ON = 0x0007  # transition 3; from OPERATION ENABLED "disable operation", transition 5
    ENABLE_OPERATION = 0x000F  # transitions 4, 16
    DISABLE_VOLTAGE = 0x0000  # transitions 7, 9, 10, 12
    QUICK_STOP = 0x0002  # transitions 7, 10, 11
    FAULT_RESET = 0x0080  # transition 15 (on the rising edge of bit 7)


def command_from_controlword(controlword: int) -> Command | None:
    """The device control command in ``controlword`` (CiA 402 table 28), fault reset first.

    Bit 7 set is reported as FAULT_RESET; the drive acts on its rising edge only (a drive keeps
    the previous controlword to see the edge). Returns None when bits 0-3 form no command.
    "Disable operation" has the bits of SWITCH_ON (0x0007) and is returned as SWITCH_ON.

    Raises:
        DecodeError: ``controlword`` outside 0..0xFFFF.
    """
    if not 0 <= controlword <= 0xFFFF:
        raise DecodeError(f"controlword {controlword!r} outside 0..0xFFFF")
    if controlword & CW_FAULT_RESET:
        return Command.FAULT_RESET
    low = controlword & 0x0F
    if low & CW_ENABLE_VOLTAGE == 0:
        return Command.DISABLE_VOLTAGE  # xxx0x: disable voltage
    if low & CW_QUICK_STOP == 0:
        return Command.QUICK_STOP  # xx01x: quick stop
    if low & 0x07 == 0x06:
        return Command.SHUTDOWN  # 0xxx x110: bit 3 is "don't care"
    if low == 0x07:
        return Command.SWITCH_ON
    if low == 0x0F:
        return Command.ENABLE_OPERATION
    return None


#: State transitions this protocol uses: (from, command) -> (to, CiA 402 transition number).
#: Transitions 0, 1 (automatic after power-up), 13, 14 (fault) are made by the drive itself.
TRANSITIONS: dict[tuple[State, Command], tuple[State, int]] = {
    (State.SWITCH_ON_DISABLED, Command.SHUTDOWN): (State.READY_TO_SWITCH_ON, 2),
    (State.READY_TO_SWITCH_ON, Command.SWITCH_ON): (State.SWITCHED_ON, 3),
    (State.SWITCHED_ON, Command.ENABLE_OPERATION): (State.OPERATION_ENABLED, 4),
    (State.OPERATION_ENABLED, Command.SWITCH_ON): (State.SWITCHED_ON, 5),
    (State.SWITCHED_ON, Command.SHUTDOWN): (State.READY_TO_SWITCH_ON, 6),
    (State.READY_TO_SWITCH_ON, Command.DISABLE_VOLTAGE): (State.SWITCH_ON_DISABLED, 7),
    (State.READY_TO_SWITCH_ON, Command.QUICK_STOP): (State.SWITCH_ON_DISABLED, 7),
    (State.OPERATION_ENABLED, Command.SHUTDOWN): (State.READY_TO_SWITCH_ON, 8),
    (State.OPERATION_ENABLED, Command.DISABLE_VOLTAGE): (State.SWITCH_ON_DISABLED, 9),
    (State.SWITCHED_ON, Command.DISABLE_VOLTAGE): (State.SWITCH_ON_DISABLED, 10),
    (State.SWITCHED_ON, Command.QUICK_STOP): (State.SWITCH_ON_DISABLED, 10),
    (State.OPERATION_ENABLED, Command.QUICK_STOP): (State.QUICK_STOP_ACTIVE, 11),
    (State.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE): (State.SWITCH_ON_DISABLED, 12),
    (State.FAULT, Command.FAULT_RESET): (State.SWITCH_ON_DISABLED, 15),
    (State.QUICK_STOP_ACTIVE, Command.ENABLE_OPERATION): (State.OPERATION_ENABLED, 16),
}


class OpMode(enum.Enum):
    """Modes of operation (0x6060 / 0x6061) this drive supports (0 = no mode)."""

    NO_MODE = 0
    PROFILE_POSITION = 1
    HOMING = 6
    INTERPOLATED_POSITION = 7


def op_mode_from_code(code: int) -> OpMode:
    """The :class:`OpMode` for a 0x6061 value.

    Raises:
        DecodeError: a mode this drive does not support.
    """
    try:
        return OpMode(code)
    except ValueError as err:
        raise DecodeError(f"mode of operation {code!r} not supported (0, 1, 6, 7)") from err


class HomingMethod(enum.Enum):
    """Homing methods (0x6098) this drive supports (CiA 402 §10.5, no index pulse)."""

    NEGATIVE_LIMIT_SWITCH = 17
    POSITIVE_LIMIT_SWITCH = 18
    POSITIVE_HOME_SWITCH_NEGATIVE_EDGE = 19  # edge approached moving negative
    POSITIVE_HOME_SWITCH_POSITIVE_EDGE = 20  # edge approached moving positive
    NEGATIVE_HOME_SWITCH_POSITIVE_EDGE = 21  # edge approached moving positive
    NEGATIVE_HOME_SWITCH_NEGATIVE_EDGE = 22  # edge approached moving negative
    CURRENT_POSITION = 35  # CiA 402 (2002) number
    CURRENT_POSITION_37 = 37  # CiA 402 (2016) number for the same method


class HomingStatus(enum.Enum):
    """Homing state from statusword bits 13, 12, 10 (CiA 402 table 62)."""

    IN_PROGRESS = (0, 0, 0)
    INTERRUPTED_OR_NOT_STARTED = (0, 0, 1)
    ATTAINED_TARGET_NOT_REACHED = (0, 1, 0)
    COMPLETED = (0, 1, 1)
    ERROR_MOVING = (1, 0, 0)
    ERROR_STANDSTILL = (1, 0, 1)


def homing_status(statusword: int) -> HomingStatus:
    """The homing status in ``statusword`` (meaningful in mode 6 only).

    Raises:
        DecodeError: bits 13 and 12 both set (reserved) or statusword out of range.
    """
    if not 0 <= statusword <= 0xFFFF:
        raise DecodeError(f"statusword {statusword!r} outside 0..0xFFFF")
    key = (
        int(bool(statusword & SW_HOMING_ERROR)),
        int(bool(statusword & SW_HOMING_ATTAINED)),
        int(bool(statusword & SW_TARGET_REACHED)),
    )
    try:
        return HomingStatus(key)
    except ValueError as err:
        raise DecodeError(f"statusword 0x{statusword:04X}: reserved homing bits") from err


class QuickStopOption(enum.Enum):
    """0x605A quick stop option codes used here (CiA 402 table 41)."""

    RAMP_THEN_SWITCH_ON_DISABLED = 2  # quick stop ramp, then transition 12 (CiA 402 default)
    RAMP_THEN_STAY = 6  # quick stop ramp, stay in QUICK STOP ACTIVE holding (the lifts)


#: 0x605A at power-up: the CiA 402 default (the host writes 6 where an axis must hold).
DEFAULT_QUICK_STOP_OPTION = QuickStopOption.RAMP_THEN_SWITCH_ON_DISABLED


class FaultReactionOption(enum.Enum):
    """0x605E fault reaction option codes used here."""

    DISABLE_DRIVE = 0
    QUICK_STOP_RAMP = 2  # default here


class AbortConnectionOption(enum.Enum):
    """0x6007: reaction to an abort-connection event (host heartbeat lost, NMT leaves OP)."""

    NO_ACTION = 0
    FAULT = 1
    DISABLE_VOLTAGE = 2
    QUICK_STOP = 3  # default here
