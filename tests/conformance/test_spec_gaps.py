"""The points docs/protocol.md once left open, each as the spec now states it, against the
virtual drive on its manual clock (a drive built from the spec passes them too)."""

from __future__ import annotations

from spec_wire import (
    IP,
    NODE,
    TICKS_PER_SLOT,
    Wire,
    control,
    emcys,
    enable,
    position,
    start_stream,
)

from dockctl import protocol as p
from dockctl.protocol import cia402
from dockctl.protocol import objects as od

PP, HM = p.OpMode.PROFILE_POSITION, p.OpMode.HOMING
BITS_10_12_13 = cia402.SW_TARGET_REACHED | cia402.SW_OP_MODE_12 | cia402.SW_OP_MODE_13


def home_here(wire: Wire) -> None:
    wire.write(od.HOMING_METHOD, 0, 37, 1)
    control(wire, 0x001F, HM)
    wire.step(5)
    control(wire, 0x000F, HM)


def test_rpdo1_applies_the_mode_before_the_controlword(wire: Wire) -> None:
    """§5: one RPDO1 'bit 4 rising, mode 6' from mode 1 starts homing in mode 6."""
    enable(wire, PP)
    wire.write(od.HOMING_METHOD, 0, 37, 1)
    wire.send(p.ControlPdo(NODE, 0x001F, HM))
    answer = [m for m in wire.step(1) if isinstance(m, p.StatusPdo)]
    assert answer[0].op_mode_display is HM and answer[0].statusword & BITS_10_12_13 == 0
    wire.step(5)
    assert p.homing_status(wire.last_statusword()) is p.HomingStatus.COMPLETED


def test_switch_positions_are_in_the_mechanism_frame(wire: Wire) -> None:
    """§13: 0x2030:01..03 are counts of the physical axis (0 = mid-stroke), whatever the
    position actual value reads (power-up count, home offset)."""
    before = [wire.read(od.AXIS_PHYSICS, sub, signed=True) for sub in (1, 2, 3)]
    assert before == [-102_000, 102_000, 0]  # J1: ±(100 mm stroke + 2 mm) at 1 µm per count
    enable(wire, HM)
    wire.write(od.HOME_OFFSET, 0, 12_345, 4)
    home_here(wire)
    assert position(wire) != round(wire.drives.true_position("J1") * 1000)
    assert [wire.read(od.AXIS_PHYSICS, sub, signed=True) for sub in (1, 2, 3)] == before


def test_a_latched_estop_is_cleared_from_switch_on_disabled_by_disable_voltage(
    wire: Wire,
) -> None:
    """§11 with 0x605A = 2: the e-stop ends in SWITCH ON DISABLED with 0x9000 latched in
    0x603F; the host clears it with NMT start and controlword 0x0000 (EMCY 0x0000)."""
    enable(wire)
    wire.send(p.ESTOP)
    wire.step(100)
    assert p.state_from_statusword(wire.read(od.STATUSWORD)) is p.State.SWITCH_ON_DISABLED
    assert wire.read(od.ERROR_CODE) == p.EmcyCode.NETWORK_ESTOP.value
    assert not emcys(wire, p.EmcyCode.NO_ERROR)
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.START, 0))
    wire.step()
    control(wire, 0x0000)
    assert emcys(wire, p.EmcyCode.NO_ERROR)
    assert wire.read(od.ERROR_CODE) == 0


def test_bits_10_12_13_outside_operation_enabled(wire: Wire) -> None:
    """§6: 0 in every state but OPERATION ENABLED, except bit 10 = standstill in QUICK STOP
    ACTIVE; in OPERATION ENABLED without a mode (0) bit 10 = standstill, 12/13 = 0."""
    wire.write(od.QUICK_STOP_OPTION_CODE, 0, 6, 2)
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.START, 0))
    wire.step()
    for word in (0x00, 0x06, 0x07):
        control(wire, word, p.OpMode.NO_MODE)
        assert wire.read(od.STATUSWORD) & BITS_10_12_13 == 0
    control(wire, 0x0F, p.OpMode.NO_MODE)
    assert wire.read(od.STATUSWORD) & BITS_10_12_13 == cia402.SW_TARGET_REACHED
    control(wire, 0x02, p.OpMode.NO_MODE)  # quick stop at standstill
    wire.step(2)
    assert wire.read(od.STATUSWORD) & BITS_10_12_13 == cia402.SW_TARGET_REACHED


def test_bit_4_falling_mid_stream_decelerates_at_0x6085_without_fault(wire: Wire) -> None:
    """§9: the buffer is cleared and the axis stops on the quick-stop ramp; no EMCY."""
    enable(wire)
    here = position(wire)
    plan = [here + 200 * k for k in range(100)]  # 20 mm/s
    start_stream(wire, plan[:60])
    wire.step(30 * TICKS_PER_SLOT)
    falling_at = wire.drives.true_position("J1")
    control(wire, 0x000F)  # bit 4 falls
    wire.step(600)
    assert not wire.of(p.Emcy)
    status = wire.read(od.STATUSWORD)
    assert p.state_from_statusword(status) is p.State.OPERATION_ENABLED
    assert status & cia402.SW_TARGET_REACHED and not status & cia402.SW_IP_MODE_ACTIVE
    stopped = wire.drives.true_position("J1")
    wire.step(100)
    assert wire.drives.true_position("J1") == stopped
    # 20 mm/s on the 0x6085 ramp (50 000 counts/s² = 50 mm/s²): 20²/(2·50) = 4 mm, onwards
    assert 3.0 < stopped - falling_at < 4.5
    assert wire.read(od.IP_DIAGNOSTICS, od.IP_DIAG_BUFFER_FILL) == 0


def test_a_setpoint_after_end_was_received_is_a_sequence_error(wire: Wire) -> None:
    """§9 rule 3: 'after END' = after END was received, even before it is applied."""
    enable(wire)
    here = position(wire)
    for slot in range(5):
        flags = p.SetpointFlags.END if slot == 4 else p.SetpointFlags.NONE
        wire.send(p.SetpointPdo(NODE, here, slot, flags))
    wire.send(p.SetpointPdo(NODE, here, 5))
    wire.step(1)
    errors = emcys(wire, p.EmcyCode.SETPOINT_SEQUENCE)
    assert errors and errors[0].slot == 5


def test_underrun_slot_field_at_the_start_sync(wire: Wire) -> None:
    """§10: at the start SYNC 0xFF01 names the missing slot: 1 when only slot 0 is there."""
    enable(wire)
    start_stream(wire, [position(wire)])
    wire.step(1)
    underrun = emcys(wire, p.EmcyCode.SETPOINT_UNDERRUN)
    assert len(underrun) == 1 and underrun[0].slot == 1


def test_underrun_slot_field_with_an_empty_buffer(wire: Wire) -> None:
    enable(wire)
    start_stream(wire, [])
    wire.step(1)
    underrun = emcys(wire, p.EmcyCode.SETPOINT_UNDERRUN)
    assert len(underrun) == 1 and underrun[0].slot == 0


def test_drive_clock_counts_microseconds_and_is_informational(wire: Wire) -> None:
    """§13: 0x2000 advances by the drive tick; the host needs it for nothing."""
    first = wire.read(od.DRIVE_CLOCK)
    wire.step(100)
    assert wire.read(od.DRIVE_CLOCK) - first == 101_000  # 100 ticks + the SDO round trip


def test_a_homing_error_while_moving_has_no_bit_10(wire: Wire) -> None:
    """§15: the EMCY 0xFF20 of 'switch not found' is sent in the tick of the error, while the
    axis still moves (bit 13 = 1, bit 10 = 0); bit 10 follows at standstill."""
    enable(wire, HM)
    wire.write(od.HOMING_METHOD, 0, 21, 1)  # needs a negative home switch: J1's is positive
    wire.write(od.HOMING_SPEEDS, 1, 20_000, 4)
    wire.write(od.HOMING_ACCELERATION, 0, 200_000, 4)  # stops within 1 mm, before the end stop
    control(wire, 0x001F, HM)
    for _ in range(80):
        wire.step(100)
        if emcys(wire, p.EmcyCode.HOMING_FAILED):
            break
    failed = emcys(wire, p.EmcyCode.HOMING_FAILED)
    assert failed and failed[0].detail == p.emcy.HomingFailure.SWITCH_NOT_FOUND.value
    assert p.homing_status(failed[0].statusword) is p.HomingStatus.ERROR_MOVING
    wire.step(500)
    assert p.homing_status(wire.last_statusword()) is p.HomingStatus.ERROR_STANDSTILL
