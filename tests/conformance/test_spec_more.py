"""More docs/protocol.md rules on the manual clock: NMT Stop and resets, quick stop option 2,
homing clears the homed bit until done, a jump at stream start, SYNC without counter, halt."""

from __future__ import annotations

from spec_wire import (
    NODE,
    TICKS_PER_SLOT,
    Wire,
    control,
    emcys,
    enable,
    hold_after_stop,
    position,
)

from dockctl import protocol as p
from dockctl.protocol import cia402
from dockctl.protocol import objects as od


def test_nmt_stop_is_an_abort_connection_event(wire: Wire) -> None:
    hold_after_stop(wire)
    enable(wire)
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.STOP, NODE))
    wire.step(150)
    beats = wire.of(p.Heartbeat)
    assert beats[-1].state is p.NmtState.STOPPED
    assert not emcys(wire, p.EmcyCode.NETWORK_ESTOP)  # a STOPPED node sends no EMCY
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.ENTER_PRE_OPERATIONAL, NODE))
    wire.step(5)
    assert p.state_from_statusword(wire.read(od.STATUSWORD)) is p.State.QUICK_STOP_ACTIVE


def test_reset_node_boots_unhomed(wire: Wire) -> None:
    enable(wire, p.OpMode.HOMING)
    wire.write(od.HOMING_METHOD, 0, 37, 1)
    control(wire, 0x001F, p.OpMode.HOMING)
    wire.step(10)
    assert wire.last_statusword() & cia402.SW_HOMED
    mark = wire.ticks
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.RESET_NODE, NODE))
    wire.step(20)
    boots = [m for m in wire.of(p.Heartbeat, since=mark) if m.state is p.NmtState.BOOT_UP]
    assert boots
    statusword = wire.read(od.STATUSWORD)
    assert p.state_from_statusword(statusword) is p.State.SWITCH_ON_DISABLED
    assert not statusword & cia402.SW_HOMED


def test_quick_stop_option_2_ends_in_switch_on_disabled(wire: Wire) -> None:
    wire.write(od.QUICK_STOP_OPTION_CODE, 0, 2, 2)
    enable(wire)
    control(wire, p.Command.QUICK_STOP.value)
    wire.step(50)
    assert p.state_from_statusword(wire.last_statusword()) is p.State.SWITCH_ON_DISABLED


def test_a_new_homing_clears_the_homed_bit_until_done(wire: Wire) -> None:
    enable(wire, p.OpMode.HOMING)
    wire.write(od.HOMING_METHOD, 0, 37, 1)
    control(wire, 0x001F, p.OpMode.HOMING)
    wire.step(10)
    assert wire.last_statusword() & cia402.SW_HOMED
    control(wire, 0x000F, p.OpMode.HOMING)
    wire.write(od.HOMING_METHOD, 0, 19, 1)
    wire.write(od.HOMING_SPEEDS, 1, 20000, 4)
    wire.write(od.HOMING_SPEEDS, 2, 2000, 4)
    wire.write(od.HOMING_ACCELERATION, 0, 200000, 4)
    control(wire, 0x001F, p.OpMode.HOMING)
    wire.step(5)
    statusword = wire.last_statusword()
    assert p.homing_status(statusword) is p.HomingStatus.IN_PROGRESS
    assert not statusword & cia402.SW_HOMED
    wire.step(3000)
    statusword = wire.last_statusword()
    assert p.homing_status(statusword) is p.HomingStatus.COMPLETED
    assert statusword & cia402.SW_HOMED


def test_a_jump_at_stream_start_is_a_following_error_not_a_jump(wire: Wire) -> None:
    enable(wire)
    here = position(wire)
    far = here + 20000  # 20 mm away, 0x6065 = 1 mm
    for slot in range(60):
        wire.send(p.SetpointPdo(NODE, far, slot))
    control(wire, 0x001F)
    wire.send(p.Sync(1))
    wire.step(100)
    assert emcys(wire, p.EmcyCode.FOLLOWING_ERROR)
    assert abs(position(wire) - here) < 5000


def test_sync_without_counter_starts_a_stream(wire: Wire) -> None:
    enable(wire)
    here = position(wire)
    for slot in range(10):
        flags = p.SetpointFlags.END if slot == 9 else p.SetpointFlags.NONE
        wire.send(p.SetpointPdo(NODE, here, slot, flags))
    control(wire, 0x001F)
    wire.send(p.Sync(None))  # python-canopen's SyncProducer sends no counter by default
    wire.step(12 * TICKS_PER_SLOT)
    assert not wire.of(p.Emcy)
    assert wire.last_statusword() & cia402.SW_TARGET_REACHED
    assert not wire.last_statusword() & cia402.SW_IP_MODE_ACTIVE


def test_halt_in_profile_position(wire: Wire) -> None:
    enable(wire, p.OpMode.PROFILE_POSITION)
    start = position(wire)
    wire.write(od.PROFILE_ACCELERATION, 0, 100000, 4)
    wire.write(od.PROFILE_DECELERATION, 0, 100000, 4)
    wire.send(p.TargetPdo(NODE, start + 30000, 10000))
    control(wire, 0x001F, p.OpMode.PROFILE_POSITION)
    control(wire, 0x000F, p.OpMode.PROFILE_POSITION)
    wire.step(300)
    control(wire, 0x000F | cia402.CW_HALT, p.OpMode.PROFILE_POSITION)
    wire.step(300)
    halted = position(wire)
    assert wire.last_statusword() & cia402.SW_TARGET_REACHED  # set at standstill under halt
    wire.step(100)
    assert abs(position(wire) - halted) <= 10
    assert start + 1000 < halted < start + 30000
    control(wire, 0x000F, p.OpMode.PROFILE_POSITION)  # clearing halt resumes
    wire.step(3500)
    assert abs(position(wire) - (start + 30000)) <= 10
