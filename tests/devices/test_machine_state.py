"""The machine state table (host/devices/state.py), without a bus."""

from __future__ import annotations

import pytest
from dockctl.host.devices.state import (
    TRANSITIONS,
    Machine,
    MachineEvent,
    MachineState,
    StateChange,
)
from dockctl.host.errors import MotionAborted

S, E = MachineState, MachineEvent


def _machine_in(state: MachineState, changes: list[StateChange] | None = None) -> Machine:
    """A machine brought to ``state`` through the table's own events."""
    path = {
        S.DISCONNECTED: [],
        S.CONNECTED: [E.CONNECT],
        S.ENABLED: [E.CONNECT, E.ENABLE],
        S.HOMED: [E.CONNECT, E.ENABLE, E.HOMED],
        S.MOVING: [E.CONNECT, E.ENABLE, E.HOMED, E.START],
        S.ESTOP: [E.CONNECT, E.TRIP],
    }[state]
    m = Machine(on_change=None if changes is None else changes.append)
    for event in path:
        m.handle(event, "setup")
    assert m.state is state
    return m


@pytest.mark.parametrize("state", list(MachineState))
@pytest.mark.parametrize("event", [e for e in MachineEvent if e not in (E.TRIP, E.RESET)])
def test_every_event_follows_the_table_or_is_refused(state, event) -> None:
    m = _machine_in(state)
    want = TRANSITIONS.get((state, event))
    if want is None:
        with pytest.raises(MotionAborted, match="E-STOP" if state is S.ESTOP else "cannot"):
            m.handle(event, "test")
        assert m.state is state
    else:
        assert m.handle(event, "test") is want
        assert m.state is want


@pytest.mark.parametrize("state", list(MachineState))
def test_trip_latches_from_every_state_once(state) -> None:
    changes: list[StateChange] = []
    m = _machine_in(state, changes)
    before = len(changes)
    assert m.trip("limit") is (state is not S.ESTOP)
    assert m.state is S.ESTOP and m.estopped.is_set()
    assert m.trip("again") is False
    if state is not S.ESTOP:
        assert changes[before:] == [StateChange(state, S.ESTOP, "limit")]
        assert m.estop_reason == "limit"


def test_reset_leaves_estop_for_connected_only_from_estop() -> None:
    m = _machine_in(S.HOMED)
    m.reset()  # not in E-STOP: nothing happens
    assert m.state is S.HOMED
    m.trip("operator")
    with pytest.raises(MotionAborted, match=r"E-STOP \(operator\); run reset"):
        m.handle(E.ENABLE, "test")
    m.handle(E.RESET, "operator")
    assert m.state is S.CONNECTED and not m.estopped.is_set() and m.estop_reason is None


def test_a_motion_of_the_homed_machine_ends_homed_a_homing_ends_enabled() -> None:
    m = _machine_in(S.ENABLED)
    m.handle(E.START, "homing")
    assert m.handle(E.HOMING_FINISH, "done") is S.ENABLED
    m = _machine_in(S.MOVING)
    assert m.handle(E.FINISH, "stream done") is S.HOMED


def test_homed_needs_every_drive_and_no_lost_position() -> None:
    m = _machine_in(S.ENABLED)
    assert m.confirm_homed(False, "drives") is False
    assert m.state is S.ENABLED
    m.lose_position("J6: positive limit switch")
    assert m.confirm_homed(True, "drives report homed") is False  # the bits are not enough
    assert m.state is S.ENABLED and m.position_lost == "J6: positive limit switch"
    assert m.confirm_homed(False, "partial homing", homing_done=True) is False
    assert m.position_lost is not None  # a drive still un-homed: nothing found again
    assert m.confirm_homed(True, "all joints homed", homing_done=True) is True
    assert m.state is S.HOMED and m.position_lost is None


def test_the_table_names_every_state_and_trip_from_each() -> None:
    assert {s for s, _ in TRANSITIONS} == set(MachineState)
    assert all(TRANSITIONS[(s, E.TRIP)] is S.ESTOP for s in MachineState)
    assert [e for (s, e) in TRANSITIONS if s is S.ESTOP] == [E.RESET, E.DISCONNECT, E.TRIP]
