"""End to end in-process with raw python-can frames, encoded and decoded by protocol's codecs.

The drive runs on a manual clock, so every exchange is reproducible tick by tick.
"""

from __future__ import annotations

import math

import pytest

from dockctl.protocol import ESTOP, decode
from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import SW_HOMED, SW_IP_MODE_ACTIVE, SW_TARGET_REACHED, OpMode, State
from dockctl.protocol.emcy import EmcyCode
from dockctl.protocol.frames import Emcy, Heartbeat, NmtCommandSpecifier, NmtState, Sync
from dockctl.protocol.pdo import FeedbackPdo, SetpointFlags, SetpointPdo, StatusPdo

NODE = 1
TICKS_PER_SLOT = 10  # 1 kHz drive tick, 0x60C2 default 10 ms


def hold_after_stop(rig, *nodes: int) -> None:
    """0x605A = 6 (what the host writes for the lifts): quick stop ends in QUICK STOP ACTIVE."""
    for node in nodes:
        rig.sdo_write(node, od.QUICK_STOP_OPTION_CODE, 0, 6, size=2, signed=True)


def emcys(rig, node: int = NODE) -> list[Emcy]:
    return [decode(i, d) for i, d in rig.take(0x80 + node)]


def stream(rig, positions: list[int], lookahead: int = 20, node: int = NODE) -> None:
    """Pre-fill, arm, start SYNC, then one setpoint per period, END on the last."""
    last = len(positions) - 1

    def send(k: int) -> None:
        flags = SetpointFlags.END if k == last else SetpointFlags.NONE
        rig.send_message(SetpointPdo(node, positions[k], k % 65536, flags))

    for k in range(min(lookahead, last + 1)):
        send(k)
    rig.control(node, 0x1F, OpMode.INTERPOLATED_POSITION)
    rig.send_message(Sync(1))
    for k in range(lookahead, last + 1):
        rig.step(TICKS_PER_SLOT)
        send(k)


def test_nmt_start_sends_tpdo2_and_enable_reports_each_state(rig) -> None:
    rig.take()
    rig.nmt(NmtCommandSpecifier.START)
    first = rig.take(0x281)[0]
    assert first == (0x281, bytes.fromhex("4002000000"))  # docs/protocol.md §15
    for word, expected in ((0x06, "2102070000"), (0x07, "3302070000"), (0x0F, "3706070000")):
        rig.control(NODE, word, OpMode.INTERPOLATED_POSITION)
        status = rig.take(0x281)
        assert status[0][1] == bytes.fromhex(expected)  # same bytes as §15, not yet homed
    assert rig.drives.drive(NODE).sm.transitions[-3:] == [2, 3, 4]


def test_interpolated_stream_moves_exactly_as_planned(rig) -> None:
    rig.enable(NODE, OpMode.INTERPOLATED_POSITION)
    start = rig.drives.drive(NODE).position_actual
    n = 200
    positions = [start + round(8000 * (1 - math.cos(math.pi * k / n)) / 2) for k in range(n + 1)]
    true_start = rig.drives.true_position(NODE)
    rig.take()
    stream(rig, positions)
    rig.step(20 * TICKS_PER_SLOT + 100)  # the 20 slots of lookahead, then standstill
    drive = rig.drives.drive(NODE)
    assert drive.error_code is EmcyCode.NO_ERROR
    assert rig.drives.true_position(NODE) - true_start == pytest.approx(8.0, abs=0.002)
    feedback = [FeedbackPdo.decode(i, d) for i, d in rig.take(0x181)]
    counters = [f.period_counter for f in feedback]
    assert counters[0] == 0 and counters == list(range(len(counters)))  # none lost
    # feedback of slot k is the sensor after applying slot k: within lag + one grating line
    for f in feedback[: n + 1]:
        assert abs(f.position_counts - positions[f.period_counter]) < 60
    assert feedback[-1].statusword & SW_TARGET_REACHED
    assert not feedback[-1].statusword & SW_IP_MODE_ACTIVE
    assert feedback[10].statusword & SW_IP_MODE_ACTIVE


def test_underrun_decelerates_faults_and_never_makes_the_late_move(rig) -> None:
    rig.enable(NODE, OpMode.INTERPOLATED_POSITION)
    start = rig.drives.drive(NODE).position_actual
    positions = [start + 100 * k for k in range(30)]  # 10 mm/s
    for k in range(30):
        rig.send_message(SetpointPdo(NODE, positions[k], k))
    rig.control(NODE, 0x1F, OpMode.INTERPOLATED_POSITION)
    rig.take()
    rig.send_message(Sync(1))
    rig.step(29 * TICKS_PER_SLOT + 2)
    (emcy,) = emcys(rig)
    assert emcy.code is EmcyCode.SETPOINT_UNDERRUN and emcy.slot == 30
    drive = rig.drives.drive(NODE)
    assert drive.sm.state in (State.FAULT_REACTION_ACTIVE, State.FAULT)
    fault_at = rig.drives.true_position(NODE)
    rig.step(300)  # 10 mm/s at 0x6085 = 50 mm/s²: 0.2 s and 1 mm
    assert drive.sm.state is State.FAULT
    stopped_at = rig.drives.true_position(NODE)
    assert stopped_at - fault_at == pytest.approx(1.0, abs=0.05)
    # a late setpoint is discarded, nothing moves
    rig.send_message(SetpointPdo(NODE, start + 100 * 30 + 5000, 30))
    rig.step(50)
    assert rig.drives.true_position(NODE) == stopped_at
    status = [StatusPdo.decode(i, d) for i, d in rig.take(0x281)]
    assert any(s.error_code is EmcyCode.SETPOINT_UNDERRUN for s in status)


def test_sequence_gap_and_overflow_fault(rig_factory) -> None:
    rig = rig_factory()
    rig.enable(NODE, OpMode.INTERPOLATED_POSITION)
    pos = rig.drives.drive(NODE).position_actual
    rig.take()
    rig.send_message(SetpointPdo(NODE, pos, 0))
    rig.send_message(SetpointPdo(NODE, pos, 2))  # slot 1 lost
    rig.step(1)
    (emcy,) = emcys(rig)
    assert (emcy.code, emcy.slot) == (EmcyCode.SETPOINT_SEQUENCE, 2)
    rig.sdo_write(2, od.INTERPOLATION_DATA_CONFIGURATION, od.IP_BUFFER_ACTUAL_SIZE, 4)
    rig.enable(2, OpMode.INTERPOLATED_POSITION)
    pos = rig.drives.drive(2).position_actual
    for k in range(5):
        rig.send_message(SetpointPdo(2, pos, k))
    rig.step(1)
    assert [e.code for e in emcys(rig, 2)] == [EmcyCode.BUFFER_OVERFLOW]


def test_estop_frame_quick_stops_every_drive_with_emcy_9000(rig) -> None:
    hold_after_stop(rig, 1, 2, 3)
    for node in (1, 2, 3):
        rig.enable(node, OpMode.PROFILE_POSITION)
    rig.take()
    rig.send_message(ESTOP)
    rig.step(1)
    frames = rig.take()
    codes = {decode(i, d).node_id: decode(i, d) for i, d in frames if 0x81 <= i <= 0x88}
    assert set(codes) == {1, 2, 3}  # every drive whose power stage was on answers
    for node in (1, 2, 3):
        assert codes[node].code is EmcyCode.NETWORK_ESTOP and codes[node].detail == 0x80
        assert State.QUICK_STOP_ACTIVE is rig.drives.drive(node).sm.state
    assert rig.drives.drive(4).sm.state is State.SWITCH_ON_DISABLED
    rig.step(200)
    beats = [decode(i, d) for i, d in rig.take() if i == 0x701]
    assert beats and beats[-1] == Heartbeat(1, NmtState.PRE_OPERATIONAL)
    # leaving e-stop: NMT start, disable voltage (12) clears the condition with EMCY 0x0000
    rig.nmt(NmtCommandSpecifier.START)
    rig.control(1, 0x00, OpMode.PROFILE_POSITION)
    assert [e.code for e in emcys(rig)] == [EmcyCode.NO_ERROR]
    assert rig.drives.drive(1).sm.state is State.SWITCH_ON_DISABLED


def test_host_heartbeat_loss_quick_stops_within_its_time(rig) -> None:
    hold_after_stop(rig, NODE)
    rig.enable(NODE, OpMode.PROFILE_POSITION)
    rig.take()
    for _ in range(5):
        rig.send(0x77F, b"\x05")
        rig.step(50)
    assert not emcys(rig)
    rig.step(250)  # 0x1016 = 250 ms after the last heartbeat
    (emcy,) = emcys(rig)
    assert emcy.code is EmcyCode.HOST_HEARTBEAT_LOST
    assert rig.drives.drive(NODE).sm.state is State.QUICK_STOP_ACTIVE
    assert rig.drives.drive(NODE).nmt_state is NmtState.OPERATIONAL


def test_heartbeat_pause_and_resume(rig) -> None:
    rig.take()
    rig.step(200)
    assert len(rig.take(0x703)) == 2  # 0x1017 = 100 ms
    rig.drives.faults.pause_heartbeat(3)
    rig.step(300)
    assert rig.take(0x703) == []
    rig.drives.faults.resume_heartbeat(3)
    rig.step(200)
    assert len(rig.take(0x703)) == 2


def test_limit_switch_trip_faults_and_allows_moving_away(rig) -> None:
    rig.enable(NODE, OpMode.PROFILE_POSITION)
    rig.take()
    rig.drives.faults.trip_limit(NODE, positive=True)
    rig.step(2)
    (emcy,) = emcys(rig)
    assert (emcy.code, emcy.detail) == (EmcyCode.POSITIVE_LIMIT_SWITCH, 2)
    rig.step(10)
    rig.control(NODE, 0x80, OpMode.PROFILE_POSITION)  # fault reset
    rig.enable(NODE, OpMode.PROFILE_POSITION)
    drive = rig.drives.drive(NODE)
    assert drive.sm.state is State.OPERATION_ENABLED  # standing on the switch is allowed
    rig.sdo_write(NODE, od.TARGET_POSITION, 0, -2000, signed=True)
    rig.control(NODE, 0x5F, OpMode.PROFILE_POSITION)  # relative move away (bit 6)
    rig.step(500)
    assert drive.sm.state is State.OPERATION_ENABLED


def test_stall_is_detected_as_motor_blocked_and_unhomes(rig) -> None:
    rig.sdo_write(NODE, od.HOMING_METHOD, 0, 37, size=1, signed=True)
    rig.enable(NODE, OpMode.HOMING)
    rig.control(NODE, 0x1F, OpMode.HOMING)
    rig.step(2)
    assert rig.sdo_read(NODE, od.STATUSWORD) & SW_HOMED
    rig.control(NODE, 0x0F, OpMode.PROFILE_POSITION)
    rig.sdo_write(NODE, od.TARGET_POSITION, 0, 5000, signed=True)
    rig.drives.faults.stall(NODE, 1.0)
    before = rig.drives.true_position(NODE)
    rig.take()
    rig.control(NODE, 0x1F, OpMode.PROFILE_POSITION)
    rig.step(300)
    assert [e.code for e in emcys(rig)] == [EmcyCode.MOTOR_BLOCKED]
    assert rig.drives.true_position(NODE) == before
    assert not rig.sdo_read(NODE, od.STATUSWORD) & SW_HOMED


def test_encoder_glitch_and_following_error(rig) -> None:
    rig.enable(NODE, OpMode.PROFILE_POSITION)
    rig.take()
    rig.drives.faults.encoder_glitch(NODE, 5000)
    rig.step(2)
    assert [e.code for e in emcys(rig)] == [EmcyCode.ENCODER_GLITCH]
    rig.enable(2, OpMode.PROFILE_POSITION)
    rig.sdo_write(2, od.FOLLOWING_ERROR_WINDOW, 0, 15)  # 15 µm: the lag at 10 mm/s is more
    rig.sdo_write(2, od.TARGET_POSITION, 0, 20000, signed=True)
    rig.control(2, 0x5F, OpMode.PROFILE_POSITION)
    rig.step(1500)
    assert EmcyCode.FOLLOWING_ERROR in [e.code for e in emcys(rig, 2)]


def test_dropped_and_delayed_setpoints(rig) -> None:
    """Python fault API: a dropped RPDO2 is a sequence error; a delay longer than the
    lookahead an underrun."""
    rig.enable(NODE, OpMode.INTERPOLATED_POSITION)
    pos = rig.drives.drive(NODE).position_actual
    rig.take()
    rig.drives.faults.drop_rpdos(NODE, count=1)
    for k in range(3):
        rig.send_message(SetpointPdo(NODE, pos, k))
    rig.step(1)
    assert [(e.code, e.slot) for e in emcys(rig)] == [(EmcyCode.SETPOINT_SEQUENCE, 1)]
    # the 0x2020 object does the same over SDO
    rig.sdo_write(2, od.FAULT_INJECTION, od.FI_DROP_SETPOINTS, 1, size=1)
    rig.enable(2, OpMode.INTERPOLATED_POSITION)
    for k in range(3):
        rig.send_message(SetpointPdo(2, rig.drives.drive(2).position_actual, k))
    rig.step(1)
    assert rig.drives.drive(2).ip.fill == 0


def test_pdo_mapping_written_by_sdo_takes_effect_at_nmt_start(rig) -> None:
    """Remap TPDO3 (disabled by default) to velocity + statusword, SYNC-triggered."""
    tpdo3 = od.TPDO_COMM_BASE + 2
    rig.sdo_write(NODE, tpdo3, od.PDO_COMM_COB_ID, 0x80000381)
    rig.sdo_write(NODE, od.TPDO_MAP_BASE + 2, 0, 0, size=1)
    rig.sdo_write(NODE, od.TPDO_MAP_BASE + 2, 1, 0x60410010)
    rig.sdo_write(NODE, od.TPDO_MAP_BASE + 2, 2, 0x60640020)
    rig.sdo_write(NODE, od.TPDO_MAP_BASE + 2, 0, 2, size=1)
    rig.sdo_write(NODE, tpdo3, od.PDO_COMM_TRANSMISSION_TYPE, 1, size=1)
    rig.sdo_write(NODE, tpdo3, od.PDO_COMM_COB_ID, 0x381)
    bad = rig.sdo_write(NODE, od.TPDO_MAP_BASE + 2, 3, 0x10080008)  # a string: not mappable
    assert bad.abort_code == 0x06040041
    rig.step(10)
    assert rig.take(0x381) == []  # not before NMT start
    rig.nmt(NmtCommandSpecifier.START)
    rig.send_message(Sync())
    rig.step(1)
    frames = rig.take(0x381)
    assert len(frames) == 1 and len(frames[0][1]) == 6
    status = int.from_bytes(frames[0][1][:2], "little")
    assert status & 0x4F == 0x40  # SWITCH ON DISABLED


def test_unsupported_mode_frame_is_discarded(rig) -> None:
    rig.nmt(NmtCommandSpecifier.START)
    rig.send(0x201, bytes([0x06, 0x00, 3]))  # profile velocity: not supported
    rig.step(1)
    assert rig.drives.drive(NODE).sm.state is State.SWITCH_ON_DISABLED
    assert rig.drives.drive(NODE).values[(od.MODES_OF_OPERATION, 0)] == 0
    refused = rig.sdo_write(NODE, od.MODES_OF_OPERATION, 0, 3, size=1, signed=True)
    assert refused.abort_code == 0x06090030


def test_muted_drive_answers_nothing(rig) -> None:
    rig.drives.faults.mute(4)
    rig.take()
    rig.step(300)
    assert not [f for f in rig.take() if f[0] & 0x7F == 4]
    rig.drives.faults.unmute(4)
    rig.step(1)
    assert (0x704, b"\x00") in rig.take(0x704)


def test_disable_operation_ramps_down_at_the_profile_deceleration(rig) -> None:
    rig.enable(NODE, OpMode.PROFILE_POSITION)
    rig.sdo_write(NODE, od.TARGET_POSITION, 0, 50000, signed=True)
    rig.control(NODE, 0x5F, OpMode.PROFILE_POSITION)
    rig.step(1000)  # cruising at 10 mm/s (0x6081 = 10000 counts/s)
    before = rig.drives.true_position(NODE)
    rig.control(NODE, 0x07, OpMode.PROFILE_POSITION)  # disable operation: transition 5
    assert rig.drives.drive(NODE).sm.state is State.SWITCHED_ON
    rig.step(1500)
    # v²/2a = 10²/(2·10) mm = 5 mm at 0x6084 = 10000 counts/s²
    assert rig.drives.true_position(NODE) - before == pytest.approx(5.0, abs=0.1)


def test_delayed_setpoints_arrive_late_and_underrun(rig) -> None:
    rig.enable(NODE, OpMode.INTERPOLATED_POSITION)
    pos = rig.drives.drive(NODE).position_actual
    for k in range(10):
        rig.send_message(SetpointPdo(NODE, pos, k))
    rig.control(NODE, 0x1F, OpMode.INTERPOLATED_POSITION)
    rig.send_message(Sync(1))
    rig.step(1)
    rig.take()
    rig.drives.faults.delay_rpdos(NODE, 0.2)  # 200 ms late, the buffer holds 90 ms
    for k in range(10, 20):
        rig.send_message(SetpointPdo(NODE, pos, k))
    rig.step(150)
    (emcy,) = emcys(rig)
    assert (emcy.code, emcy.slot) == (EmcyCode.SETPOINT_UNDERRUN, 10)


def test_nmt_stop_stops_the_axis_without_emcy(rig) -> None:
    hold_after_stop(rig, NODE)
    rig.enable(NODE, OpMode.PROFILE_POSITION)
    rig.take()
    rig.nmt(NmtCommandSpecifier.STOP, NODE)
    assert rig.drives.drive(NODE).sm.state is State.QUICK_STOP_ACTIVE
    assert emcys(rig) == []
    rig.step(100)
    beats = [decode(i, d) for i, d in rig.take(0x700 + NODE)]
    assert beats[-1].state is NmtState.STOPPED
    assert rig.take(0x580 + NODE) == []
