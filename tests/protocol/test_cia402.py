"""CiA 402 tables, cross-checked against python-canopen's independent ones where it has them."""

from __future__ import annotations

import pytest
from canopen.profiles.p402 import Homing, OperationMode, State402
from hypothesis import given
from hypothesis import strategies as st

from dockctl.protocol import cia402 as c
from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import Command, HomingStatus, OpMode, State
from dockctl.protocol.errors import DecodeError, EncodeError


@pytest.mark.parametrize("state", list(State))
def test_statusword_for_decodes_back(state: State) -> None:
    assert c.state_from_statusword(c.statusword_for(state)) is state
    assert c.state_from_statusword(c.statusword_for(state, c.SW_REMOTE | c.SW_HOMED)) is state


@given(st.sampled_from(list(State)), st.integers(0, 0xFFFF))
def test_extra_bits_never_change_the_state(state: State, extra: int) -> None:
    extra &= ~c.STATE_BITS_MASK
    assert c.state_from_statusword(c.statusword_for(state, extra)) is state


def test_extra_bits_may_not_touch_state_bits() -> None:
    with pytest.raises(EncodeError):
        c.statusword_for(State.FAULT, c.SW_QUICK_STOP)


@given(st.integers(0, 0xFFFF))
def test_state_decoding_agrees_with_python_canopen(statusword: int) -> None:
    theirs = [
        name for name, (mask, value) in State402.SW_MASK.items() if statusword & mask == value
    ]
    try:
        ours = c.state_from_statusword(statusword)
    except DecodeError:
        assert theirs == []
    else:
        assert theirs == [ours.value]


def test_transitions_agree_with_python_canopen() -> None:
    for (source, target), controlword in State402.TRANSITIONTABLE.items():
        if source in ("START", "NOT READY TO SWITCH ON", "FAULT REACTION ACTIVE"):
            continue  # automatic transitions 0, 1, 14
        command = c.command_from_controlword(controlword)
        assert command is not None
        to, _number = c.TRANSITIONS[(State(source), command)]
        assert to.value == target, (source, target, hex(controlword))


@pytest.mark.parametrize(
    ("controlword", "command"),
    [
        (0x0006, Command.SHUTDOWN),
        (0x000E, Command.SHUTDOWN),
        (0x0007, Command.SWITCH_ON),
        (0x000F, Command.ENABLE_OPERATION),
        (0x001F, Command.ENABLE_OPERATION),
        (0x0000, Command.DISABLE_VOLTAGE),
        (0x000D, Command.DISABLE_VOLTAGE),
        (0x0002, Command.QUICK_STOP),
        (0x000B, Command.QUICK_STOP),
        (0x0080, Command.FAULT_RESET),
        (0x008F, Command.FAULT_RESET),
        (0x0003, Command.QUICK_STOP),
        (0x0106, Command.SHUTDOWN),
    ],
)
def test_command_table(controlword: int, command: Command) -> None:
    assert c.command_from_controlword(controlword) is command


def test_transition_numbers_cover_the_used_set() -> None:
    numbers = {n for _to, n in c.TRANSITIONS.values()}
    assert numbers == {2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 15, 16}


def test_homing_status_agrees_with_python_canopen() -> None:
    names = {
        HomingStatus.IN_PROGRESS: "IN PROGRESS",
        HomingStatus.INTERRUPTED_OR_NOT_STARTED: "INTERRUPTED",
        HomingStatus.ATTAINED_TARGET_NOT_REACHED: "ATTAINED",
        HomingStatus.COMPLETED: "TARGET REACHED",
        HomingStatus.ERROR_MOVING: "ERROR VELOCITY IS NOT ZERO",
        HomingStatus.ERROR_STANDSTILL: "ERROR VELOCITY IS ZERO",
    }
    for status, name in names.items():
        mask, value = Homing.STATES[name]
        assert c.homing_status(value | 0x0237) is status
        assert value & mask == value
    with pytest.raises(DecodeError):
        c.homing_status(c.SW_HOMING_ERROR | c.SW_HOMING_ATTAINED)


def test_modes_and_supported_bits_agree_with_python_canopen() -> None:
    assert OpMode.PROFILE_POSITION.value == OperationMode.PROFILED_POSITION
    assert OpMode.HOMING.value == OperationMode.HOMING
    assert OpMode.INTERPOLATED_POSITION.value == OperationMode.INTERPOLATED_POSITION
    supported = sum(
        OperationMode.SUPPORTED[n] for n in ("PROFILED POSITION", "HOMING", "INTERPOLATED POSITION")
    )
    assert od.KYCT_SUPPORTED_DRIVE_MODES == supported
    with pytest.raises(DecodeError):
        c.op_mode_from_code(3)


def test_homing_method_numbers_agree_with_python_canopen() -> None:
    assert c.HomingMethod.NEGATIVE_LIMIT_SWITCH.value == Homing.HM_ON_THE_NEGATIVE_LIMIT_SWITCH
    assert c.HomingMethod.POSITIVE_LIMIT_SWITCH.value == Homing.HM_ON_THE_POSITIVE_LIMIT_SWITCH
    assert {
        c.HomingMethod.POSITIVE_HOME_SWITCH_NEGATIVE_EDGE.value,
        c.HomingMethod.POSITIVE_HOME_SWITCH_POSITIVE_EDGE.value,
    } == set(Homing.HM_ON_THE_POSITIVE_HOME_SWITCH)
    assert {
        c.HomingMethod.NEGATIVE_HOME_SWITCH_POSITIVE_EDGE.value,
        c.HomingMethod.NEGATIVE_HOME_SWITCH_NEGATIVE_EDGE.value,
    } == set(Homing.HM_ON_THE_NEGATIVE_HOME_SWITCH)
    assert c.HomingMethod.CURRENT_POSITION.value == Homing.HM_ON_CURRENT_POSITION
