"""CiA 402 power state machine: every transition by number, fault reset on the edge only."""

from __future__ import annotations

import pytest

from dockctl.protocol.cia402 import State, state_from_statusword, statusword_for
from dockctl.virtual_axes.cia402 import StateMachine

SHUTDOWN, SWITCH_ON, ENABLE, DISABLE_VOLTAGE, QUICK_STOP, FAULT_RESET = (
    0x06,
    0x07,
    0x0F,
    0x00,
    0x02,
    0x80,
)


def machine_in(state: State, qs_option: int = 6) -> StateMachine:
    sm = StateMachine()
    sm.initialised()
    path = {
        State.SWITCH_ON_DISABLED: [],
        State.READY_TO_SWITCH_ON: [SHUTDOWN],
        State.SWITCHED_ON: [SHUTDOWN, SWITCH_ON],
        State.OPERATION_ENABLED: [SHUTDOWN, SWITCH_ON, ENABLE],
        State.QUICK_STOP_ACTIVE: [SHUTDOWN, SWITCH_ON, ENABLE, QUICK_STOP],
    }
    if state is State.FAULT:
        sm.fault()
        sm.fault_reaction_done()
        return sm
    for word in path[state]:
        sm.on_controlword(word, qs_option)
    assert sm.state is state
    return sm


def test_power_up_is_transitions_0_and_1() -> None:
    sm = StateMachine()
    assert sm.state is State.NOT_READY_TO_SWITCH_ON
    assert sm.initialised() == 1
    assert sm.state is State.SWITCH_ON_DISABLED
    assert sm.transitions == [0, 1]


@pytest.mark.parametrize(
    ("start", "word", "number", "end"),
    [
        (State.SWITCH_ON_DISABLED, SHUTDOWN, 2, State.READY_TO_SWITCH_ON),
        (State.READY_TO_SWITCH_ON, SWITCH_ON, 3, State.SWITCHED_ON),
        (State.SWITCHED_ON, ENABLE, 4, State.OPERATION_ENABLED),
        (State.OPERATION_ENABLED, SWITCH_ON, 5, State.SWITCHED_ON),  # disable operation
        (State.SWITCHED_ON, SHUTDOWN, 6, State.READY_TO_SWITCH_ON),
        (State.READY_TO_SWITCH_ON, DISABLE_VOLTAGE, 7, State.SWITCH_ON_DISABLED),
        (State.READY_TO_SWITCH_ON, QUICK_STOP, 7, State.SWITCH_ON_DISABLED),
        (State.OPERATION_ENABLED, SHUTDOWN, 8, State.READY_TO_SWITCH_ON),
        (State.OPERATION_ENABLED, DISABLE_VOLTAGE, 9, State.SWITCH_ON_DISABLED),
        (State.SWITCHED_ON, DISABLE_VOLTAGE, 10, State.SWITCH_ON_DISABLED),
        (State.SWITCHED_ON, QUICK_STOP, 10, State.SWITCH_ON_DISABLED),
        (State.OPERATION_ENABLED, QUICK_STOP, 11, State.QUICK_STOP_ACTIVE),
        (State.QUICK_STOP_ACTIVE, DISABLE_VOLTAGE, 12, State.SWITCH_ON_DISABLED),
        (State.FAULT, FAULT_RESET, 15, State.SWITCH_ON_DISABLED),
        (State.QUICK_STOP_ACTIVE, ENABLE, 16, State.OPERATION_ENABLED),
    ],
)
def test_controlword_transitions(start: State, word: int, number: int, end: State) -> None:
    sm = machine_in(start)
    assert sm.on_controlword(word, 6) == number
    assert sm.state is end
    assert state_from_statusword(statusword_for(sm.state)) is end


def test_switch_on_and_enable_in_one_word_takes_3_then_4() -> None:
    sm = machine_in(State.READY_TO_SWITCH_ON)
    assert sm.on_controlword(ENABLE, 6) == 4
    assert sm.transitions[-2:] == [3, 4]


def test_transition_16_only_for_option_codes_5_to_8() -> None:
    sm = machine_in(State.QUICK_STOP_ACTIVE, qs_option=2)
    assert sm.on_controlword(ENABLE, 2) is None
    assert sm.state is State.QUICK_STOP_ACTIVE


def test_quick_stop_done_goes_on_only_for_option_codes_0_to_4() -> None:
    sm = machine_in(State.QUICK_STOP_ACTIVE)
    assert sm.quick_stop_done(6) is None
    assert sm.state is State.QUICK_STOP_ACTIVE
    assert sm.quick_stop_done(2) == 12
    assert sm.state is State.SWITCH_ON_DISABLED


@pytest.mark.parametrize(
    "start",
    [
        State.SWITCH_ON_DISABLED,
        State.READY_TO_SWITCH_ON,
        State.SWITCHED_ON,
        State.OPERATION_ENABLED,
        State.QUICK_STOP_ACTIVE,
    ],
)
def test_fault_from_any_state_is_13_then_14(start: State) -> None:
    sm = machine_in(start)
    assert sm.fault() == 13
    assert sm.state is State.FAULT_REACTION_ACTIVE
    assert sm.fault() is None  # already reacting
    assert sm.fault_reaction_done() == 14
    assert sm.state is State.FAULT


def test_fault_reset_acts_on_the_rising_edge_only() -> None:
    sm = machine_in(State.FAULT)
    sm.on_controlword(0x00, 6)
    assert sm.on_controlword(FAULT_RESET, 6) == 15
    sm.fault()
    sm.fault_reaction_done()
    assert sm.on_controlword(FAULT_RESET, 6) is None  # bit 7 still high: no new edge
    assert sm.state is State.FAULT
    sm.on_controlword(0x00, 6)
    assert sm.on_controlword(FAULT_RESET, 6) == 15


def test_commands_that_do_not_apply_change_nothing() -> None:
    sm = machine_in(State.SWITCH_ON_DISABLED)
    assert sm.on_controlword(ENABLE, 6) is None
    assert sm.state is State.SWITCH_ON_DISABLED
    sm = machine_in(State.FAULT)
    assert sm.on_controlword(SHUTDOWN, 6) is None
    assert sm.state is State.FAULT


def test_drive_initiated_quick_stop_and_disable_voltage() -> None:
    sm = machine_in(State.OPERATION_ENABLED)
    assert sm.quick_stop() == 11
    assert sm.disable_voltage() == 12
    sm = machine_in(State.READY_TO_SWITCH_ON)
    assert sm.quick_stop() == 7
    sm = machine_in(State.SWITCHED_ON)
    assert sm.quick_stop() == 10
    sm = machine_in(State.QUICK_STOP_ACTIVE)
    assert sm.quick_stop() is None  # a second e-stop changes nothing
    assert sm.state is State.QUICK_STOP_ACTIVE
