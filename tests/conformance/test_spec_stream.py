"""docs/protocol.md §9 rule by rule against the virtual drive on its manual clock: the
interpolated setpoint stream (start, counter, END, underrun, sequence, overflow, alignment)."""

from __future__ import annotations

from spec_wire import IP, NODE, TICKS_PER_SLOT, Wire, control, emcys, enable, position, start_stream

from dockctl import protocol as p
from dockctl.protocol import cia402
from dockctl.protocol import objects as od


# --------------------------------------------------------------------------- the stream
def test_stream_start_counter_and_tracking(wire: Wire) -> None:
    enable(wire)
    here = position(wire)
    plan = [here + 5 * k for k in range(60)]
    start_stream(wire, plan[:30])
    applied = wire.step(1)
    next_slot = 30
    while next_slot < len(plan):
        applied += wire.step(1)
        if wire.ticks % TICKS_PER_SLOT == 0:
            flags = p.SetpointFlags.END if next_slot == len(plan) - 1 else p.SetpointFlags.NONE
            wire.send(p.SetpointPdo(NODE, plan[next_slot], next_slot, flags))
            next_slot += 1
    applied += wire.step(60 * TICKS_PER_SLOT)
    feedback = [
        m
        for m in applied
        if isinstance(m, p.FeedbackPdo) and m.statusword & cia402.SW_IP_MODE_ACTIVE
    ]
    assert feedback[0].period_counter == 0  # zeroed at the start SYNC
    assert not emcys(wire, p.EmcyCode.SETPOINT_UNDERRUN)
    final = wire.of(p.FeedbackPdo)[-1]
    assert final.statusword & cia402.SW_TARGET_REACHED
    assert not final.statusword & cia402.SW_IP_MODE_ACTIVE
    assert abs(final.position_counts - plan[-1]) <= 10


def test_underrun_is_a_latched_fault_and_late_setpoints_never_move(wire: Wire) -> None:
    enable(wire)
    here = position(wire)
    start_stream(wire, [here] * 5)
    wire.step(10 * TICKS_PER_SLOT)
    underruns = emcys(wire, p.EmcyCode.SETPOINT_UNDERRUN)
    assert len(underruns) == 1
    assert underruns[0].slot == 5  # the missing slot
    assert underruns[0].error_register & 0x01
    assert p.state_from_statusword(underruns[0].statusword) in (
        p.State.FAULT_REACTION_ACTIVE,
        p.State.FAULT,
    )
    wire.send(p.SetpointPdo(NODE, here + 20000, 5))  # late
    wire.step(50)
    assert p.state_from_statusword(wire.last_statusword()) is p.State.FAULT
    assert abs(position(wire) - here) <= 10
    assert wire.read(od.ERROR_CODE) == p.EmcyCode.SETPOINT_UNDERRUN.value
    control(wire, 0x0000)
    control(wire, cia402.CW_FAULT_RESET)  # transition 15
    assert p.state_from_statusword(wire.last_statusword()) is p.State.SWITCH_ON_DISABLED
    assert emcys(wire, p.EmcyCode.NO_ERROR)


def test_sequence_error(wire: Wire) -> None:
    enable(wire)
    here = position(wire)
    wire.send(p.SetpointPdo(NODE, here, 0))
    wire.send(p.SetpointPdo(NODE, here, 2))  # slot 1 lost
    wire.step(3)
    errors = emcys(wire, p.EmcyCode.SETPOINT_SEQUENCE)
    assert len(errors) == 1 and errors[0].slot == 2


def test_buffer_overflow(wire: Wire) -> None:
    enable(wire)
    wire.write(od.INTERPOLATION_DATA_CONFIGURATION, od.IP_BUFFER_ACTUAL_SIZE, 4, 4)
    here = position(wire)
    for slot in range(5):
        wire.send(p.SetpointPdo(NODE, here, slot))
    wire.step(3)
    assert emcys(wire, p.EmcyCode.BUFFER_OVERFLOW)


def test_setpoints_outside_mode_7_are_discarded(wire: Wire) -> None:
    enable(wire, p.OpMode.PROFILE_POSITION)
    here = position(wire)
    wire.send(p.SetpointPdo(NODE, here + 5000, 0))
    wire.step(50)
    assert not wire.of(p.Emcy)
    assert abs(position(wire) - here) <= 10
    assert wire.read(od.IP_DIAGNOSTICS, od.IP_DIAG_DISCARDED) >= 1


def test_start_needs_slot_one_in_the_buffer(wire: Wire) -> None:
    enable(wire)
    start_stream(wire, [position(wire)])  # only slot 0, no END
    wire.step(2)
    assert emcys(wire, p.EmcyCode.SETPOINT_UNDERRUN)


def test_all_eight_start_at_the_same_sync_and_align_to_later_syncs(wire: Wire) -> None:
    """§9 rules 7 and 11: one start SYNC starts every armed drive in the same tick; a SYNC
    sent exactly 0x1006 later shows zero alignment error in 0x2012:05."""
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.START, 0))
    wire.step()
    nodes = range(1, 9)
    for command in (p.Command.SHUTDOWN, p.Command.SWITCH_ON, p.Command.ENABLE_OPERATION):
        for n in nodes:
            wire.send(p.ControlPdo(n, command.value, IP))
        wire.step()
    wire.step(8)
    here = {n: wire.of(p.FeedbackPdo, node=n)[-1].position_counts for n in nodes}
    for n in nodes:
        for slot in range(40):
            flags = p.SetpointFlags.END if slot == 39 else p.SetpointFlags.NONE
            wire.send(p.SetpointPdo(n, here[n], slot, flags))
        wire.send(p.ControlPdo(n, 0x001F, IP))
    wire.step(3)  # arming is not starting: nothing moves before the SYNC
    mark = wire.ticks
    wire.send(p.Sync(1))
    wire.step(100)
    wire.send(p.Sync(2))  # exactly 100 ms = 0x1006 after the start SYNC
    wire.step(60)
    starts = set()
    for n in nodes:
        fed = [
            (t, m)
            for t, m in wire.received
            if t > mark
            and isinstance(m, p.FeedbackPdo)
            and m.node_id == n
            and m.statusword & cia402.SW_IP_MODE_ACTIVE
        ]
        assert fed[0][1].period_counter == 0, n
        starts.add(fed[0][0])
    assert len(starts) == 1, f"drives started in different ticks: {sorted(starts)}"
    assert not [m for m in wire.of(p.Emcy) if m.code is not p.EmcyCode.NO_ERROR]
    for n in nodes:
        error_us = wire.read(od.IP_DIAGNOSTICS, od.IP_DIAG_SYNC_ERROR_US, signed=True, node=n)
        assert abs(error_us) <= 1000, (n, error_us)  # within one drive tick
