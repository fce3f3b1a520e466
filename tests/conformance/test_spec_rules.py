"""docs/protocol.md rule by rule against the virtual drive on its manual clock: NMT, boot,
TPDOs, e-stop, heartbeat, homing, profile position, objects (the stream: test_spec_stream.py)."""

from __future__ import annotations

import itertools
import struct

import can
from spec_wire import NODE, Wire, control, emcys, enable, hold_after_stop, position

from dockctl import protocol as p
from dockctl.protocol import cia402
from dockctl.protocol import objects as od


# --------------------------------------------------------------------------- NMT, boot, TPDOs
def test_boot_up_and_tpdo2_on_start(wire: Wire) -> None:
    wire.step()
    boots = [m for _, m in wire.received if isinstance(m, p.Heartbeat)]
    assert {m.node_id for m in boots if m.state is p.NmtState.BOOT_UP} == set(range(1, 9))
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.START, NODE))
    wire.step()
    status = wire.of(p.StatusPdo)
    assert status and status[0].statusword & 0x6F == 0x40  # SWITCH ON DISABLED
    assert status[0].op_mode_display is p.OpMode.NO_MODE


def test_enable_statuswords_and_tpdo1_cadence(wire: Wire) -> None:
    enable(wire)
    states = [p.state_from_statusword(m.statusword) for m in wire.of(p.StatusPdo)]
    assert states[-4:] == [
        p.State.SWITCH_ON_DISABLED,
        p.State.READY_TO_SWITCH_ON,
        p.State.SWITCHED_ON,
        p.State.OPERATION_ENABLED,
    ]
    assert wire.last_statusword() & cia402.SW_REMOTE
    mark = wire.ticks
    wire.step(100)
    feedback = wire.of(p.FeedbackPdo, since=mark)
    assert 9 <= len(feedback) <= 11  # every 10 ms (0x1800:05 = 0x60C2 by default)
    counters = [m.period_counter for m in feedback]
    assert all(b - a == 1 for a, b in itertools.pairwise(counters))


def test_heartbeat_period(wire: Wire) -> None:
    wire.step(1000)
    beats = [
        t
        for t, m in wire.received
        if isinstance(m, p.Heartbeat) and m.node_id == NODE and m.state is not p.NmtState.BOOT_UP
    ]
    assert len(beats) in (9, 10, 11)  # 0x1017 = 100 ms


# --------------------------------------------------------------------------- e-stop, heartbeat
def test_estop_frame(wire: Wire) -> None:
    hold_after_stop(wire)
    enable(wire)
    wire.send(p.ESTOP)
    frames = wire.step(1)
    estop = [m for m in frames if isinstance(m, p.Emcy) and m.code is p.EmcyCode.NETWORK_ESTOP]
    assert len(estop) == 1, "EMCY 0x9000 within one drive tick"
    assert p.state_from_statusword(estop[0].statusword) is p.State.QUICK_STOP_ACTIVE
    assert estop[0].detail == p.NmtCommandSpecifier.ENTER_PRE_OPERATIONAL.value
    wire.step(200)
    beats = [m for m in wire.of(p.Heartbeat) if m.node_id == NODE]
    assert beats[-1].state is p.NmtState.PRE_OPERATIONAL
    assert not wire.of(p.FeedbackPdo, since=wire.ticks - 150)  # no PDOs in PRE-OPERATIONAL
    statusword = wire.read(od.STATUSWORD)
    assert p.state_from_statusword(statusword) is p.State.QUICK_STOP_ACTIVE
    # leaving: NMT start, disable voltage (transition 12) clears it with EMCY 0x0000
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.START, 0))
    wire.step()
    control(wire, p.Command.DISABLE_VOLTAGE.value)
    assert p.state_from_statusword(wire.last_statusword()) is p.State.SWITCH_ON_DISABLED


def test_estop_also_stops_a_drive_enabled_in_pre_operational(wire: Wire) -> None:
    """§3: the abort-connection reaction happens whatever the NMT state was."""
    hold_after_stop(wire)
    for command in (p.Command.SHUTDOWN, p.Command.SWITCH_ON, p.Command.ENABLE_OPERATION):
        wire.write(od.CONTROLWORD, 0, command.value, 2)
    assert p.state_from_statusword(wire.read(od.STATUSWORD)) is p.State.OPERATION_ENABLED
    wire.send(p.ESTOP)
    wire.step(5)
    assert p.state_from_statusword(wire.read(od.STATUSWORD)) is p.State.QUICK_STOP_ACTIVE


def test_host_heartbeat_loss(wire: Wire) -> None:
    hold_after_stop(wire)
    enable(wire)
    wire.send(p.Heartbeat(p.HOST_NODE_ID, p.NmtState.OPERATIONAL))
    wire.step(240)
    assert not emcys(wire, p.EmcyCode.HOST_HEARTBEAT_LOST)
    wire.step(20)  # 0x1016:01 = 250 ms after the last host heartbeat
    lost = emcys(wire, p.EmcyCode.HOST_HEARTBEAT_LOST)
    assert len(lost) == 1
    assert p.state_from_statusword(lost[0].statusword) is p.State.QUICK_STOP_ACTIVE
    wire.step(20)
    assert wire.of(p.FeedbackPdo, since=wire.ticks - 15)  # still OPERATIONAL: PDOs flow


def test_no_heartbeat_monitoring_before_the_first_host_heartbeat(wire: Wire) -> None:
    enable(wire)
    wire.step(400)
    assert not emcys(wire, p.EmcyCode.HOST_HEARTBEAT_LOST)


# --------------------------------------------------------------------------- homing, pp
def test_homing_current_position_applies_home_offset(wire: Wire) -> None:
    enable(wire, p.OpMode.HOMING)
    wire.write(od.HOMING_METHOD, 0, 37, 1)
    wire.write(od.HOME_OFFSET, 0, 2500, 4)
    status = p.homing_status(wire.last_statusword())
    assert status is p.HomingStatus.INTERRUPTED_OR_NOT_STARTED
    control(wire, 0x001F, p.OpMode.HOMING)
    wire.step(10)
    statusword = wire.last_statusword()
    assert p.homing_status(statusword) is p.HomingStatus.COMPLETED
    assert statusword & cia402.SW_HOMED
    assert abs(position(wire) - (-2500)) <= 10  # the home position reads -0x607C


def test_unsupported_homing_method_is_a_homing_error(wire: Wire) -> None:
    enable(wire, p.OpMode.HOMING)
    wire.write(od.HOMING_METHOD, 0, 1, 1)  # method 1 needs an index pulse
    control(wire, 0x001F, p.OpMode.HOMING)
    wire.step(10)
    failed = emcys(wire, p.EmcyCode.HOMING_FAILED)
    assert failed and failed[0].detail == p.emcy.HomingFailure.UNSUPPORTED_METHOD.value
    assert p.homing_status(wire.last_statusword()) is p.HomingStatus.ERROR_STANDSTILL
    assert p.state_from_statusword(wire.last_statusword()) is p.State.OPERATION_ENABLED


def test_pp_handshake(wire: Wire) -> None:
    enable(wire, p.OpMode.PROFILE_POSITION)
    target = position(wire) + 3000
    wire.send(p.TargetPdo(NODE, target, 20000))
    control(wire, 0x001F, p.OpMode.PROFILE_POSITION)
    wire.step()
    assert wire.last_statusword() & cia402.SW_SETPOINT_ACKNOWLEDGE
    assert not wire.last_statusword() & cia402.SW_TARGET_REACHED
    control(wire, 0x000F, p.OpMode.PROFILE_POSITION)
    wire.step()
    assert not wire.last_statusword() & cia402.SW_SETPOINT_ACKNOWLEDGE
    wire.step(1500)  # 3 mm at 0x6083 = 10 mm/s2: 1.1 s
    assert wire.last_statusword() & cia402.SW_TARGET_REACHED
    assert abs(position(wire) - target) <= 10


def test_pp_target_outside_software_limits_faults(wire: Wire) -> None:
    enable(wire, p.OpMode.HOMING)
    wire.write(od.HOMING_METHOD, 0, 37, 1)
    control(wire, 0x001F, p.OpMode.HOMING)
    wire.step(10)
    control(wire, 0x000F, p.OpMode.PROFILE_POSITION)
    wire.write(od.SOFTWARE_POSITION_LIMIT, 2, 10000, 4)
    wire.send(p.TargetPdo(NODE, 20000, 20000))
    control(wire, 0x001F, p.OpMode.PROFILE_POSITION)
    wire.step(5)
    limit = emcys(wire, p.EmcyCode.SOFTWARE_LIMIT)
    assert limit and limit[0].detail == p.emcy.LimitSwitch.POSITIVE.value


def test_quick_stop_by_controlword(wire: Wire) -> None:
    wire.write(od.QUICK_STOP_OPTION_CODE, 0, 6, 2)  # what the host writes for a held axis
    enable(wire)
    control(wire, p.Command.QUICK_STOP.value)
    assert p.state_from_statusword(wire.last_statusword()) is p.State.QUICK_STOP_ACTIVE
    assert not emcys(wire, p.EmcyCode.NETWORK_ESTOP)
    control(wire, p.Command.ENABLE_OPERATION.value)  # transition 16 (0x605A = 6)
    assert p.state_from_statusword(wire.last_statusword()) is p.State.OPERATION_ENABLED


def test_every_tpdo_layout_matches_the_eds_defaults(wire: Wire) -> None:
    """The drive's own idea of its PDOs equals protocol.pdo (read back over SDO)."""
    for mapping in (*p.pdo.RPDOS, *p.pdo.TPDOS):
        assert wire.read(mapping.comm_index, 1) == mapping.cob_id_value(NODE)
        assert wire.read(mapping.map_index, 0) == len(mapping.entries)
        for sub, entry in enumerate(mapping.entries, start=1):
            assert wire.read(mapping.map_index, sub) == entry.mapping_value
    assert struct.calcsize("<iHH") == p.pdo.TPDO1_FEEDBACK.length


def test_doc_examples_are_what_the_drive_sends(wire: Wire) -> None:
    """docs/protocol.md §15 byte for byte: enable in mode 7 (homed), e-stop answer."""
    enable(wire, p.OpMode.HOMING)
    wire.write(od.HOMING_METHOD, 0, 37, 1)
    control(wire, 0x001F, p.OpMode.HOMING)
    wire.step(10)
    control(wire, p.Command.DISABLE_VOLTAGE.value, p.OpMode.HOMING)
    wire.step(10)
    mark = wire.ticks
    for data in ("060007", "070007", "0F0007"):
        wire.bus.send(
            can.Message(arbitration_id=0x201, data=bytes.fromhex(data), is_extended_id=False)
        )
        wire.step()
    status = [p.encode(m) for m in wire.of(p.StatusPdo, since=mark)]
    assert status[:3] == [
        (0x281, bytes.fromhex(h)) for h in ("2182070000", "3382070000", "3786070000")
    ]
    wire.send(p.ESTOP)
    estop = [p.encode(m) for m in wire.step() if isinstance(m, p.Emcy)]
    assert len(estop) == 1
    can_id, data = estop[0]
    # doc: 081#0090111782020180 from a moving drive; a drive at rest also has bit 10 (0x8617),
    # and the slot bytes 5-6 are its period counter
    assert can_id == 0x081 and data[:4] == bytes.fromhex("00901117") and data[7] == 0x80
    assert data[4] & ~0x04 == 0x82


LIVE = {
    od.ERROR_REGISTER,
    od.DRIVE_CLOCK,
    od.DRIVE_PERIOD_COUNTER,
    od.STATUSWORD,
    od.POSITION_ACTUAL_VALUE,
    od.VELOCITY_ACTUAL_VALUE,
    od.FOLLOWING_ERROR_ACTUAL_VALUE,
    od.DIGITAL_INPUTS,
    od.IP_DIAGNOSTICS,
    od.AXIS_PHYSICS,
    od.CONTROLWORD,
}
#: per-device or live sub-indices: the serial number (the virtual drive uses its node id) and
#: the number of buffered setpoints
LIVE_SUBS = {
    (od.IDENTITY, od.IDENTITY_SERIAL),
    (od.INTERPOLATION_DATA_CONFIGURATION, od.IP_BUFFER_POSITION),
}


def test_every_eds_object_reads_back_its_default(wire: Wire) -> None:
    """Each object of the EDS exists on the drive with the EDS default (J1 is linear)."""
    from dockctl.protocol.od_table import OBJECTS, DataType

    wrong = []
    for obj in OBJECTS:
        if obj.index in LIVE or obj.index == od.FAULT_INJECTION:
            continue
        for sub, entry in obj.entries:
            if entry.data_type is DataType.VISIBLE_STRING or (obj.index, sub) in LIVE_SUBS:
                continue
            default = entry.default
            if isinstance(default, str):  # $NODEID+0x...
                default = int(default.replace("$NODEID+", ""), 0) + NODE
            signed = entry.data_type.name.startswith("INTEGER")
            value = wire.read(obj.index, sub, signed=signed)
            if value != default:
                wrong.append(f"0x{obj.index:04X}:{sub} {entry.name} = {value}, EDS {default}")
    assert not wrong, wrong


def test_rotary_drive_powers_up_with_default_scaling_and_its_own_identity(wire: Wire) -> None:
    """J4 (node 4) is a KYCT140: its identity says so; its scaling objects hold the CiA 402
    (EDS) defaults until the host writes the rotary values (§4, §12)."""
    for (index, sub), value in p.KYCT125_SCALING.objects().items():  # the EDS defaults
        assert wire.read(index, sub, node=4) == value, hex(index)
    assert wire.read(od.IDENTITY, od.IDENTITY_PRODUCT_CODE, node=4) == od.PRODUCT_CODE_ROTARY
    assert wire.read(od.IDENTITY, od.IDENTITY_VENDOR_ID, node=4) == od.KYCT_VENDOR_ID
    assert wire.read(od.IDENTITY, od.IDENTITY_REVISION, node=4) == od.REVISION_ROTARY
    assert wire.read(od.AXIS_PHYSICS, od.AP_AXIS_KIND, node=4) == 1
    assert wire.read(od.IDENTITY, od.IDENTITY_PRODUCT_CODE, node=1) == od.PRODUCT_CODE_LINEAR
    assert wire.read(od.IDENTITY, od.IDENTITY_REVISION, node=1) == od.REVISION_LINEAR
