"""docs/protocol.md §4/§12 against the virtual drive: the drive powers up with CiA 402
defaults and honours what the host configures at connect (identity, scaling, 0x607D, 0x605A,
heartbeat times)."""

from __future__ import annotations

import pytest
from spec_wire import Wire, control, enable, hold_after_stop

from dockctl import protocol as p
from dockctl.protocol import joints
from dockctl.protocol import objects as od
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind, SdoResponseKind

PP = p.OpMode.PROFILE_POSITION
J4 = joints.joint("J4")


def _download(wire: Wire, node: int, index: int, sub: int, data: bytes):
    return wire.sdo(SdoRequest(node, SdoRequestKind.DOWNLOAD, index, sub, data))


def write_scaling(wire: Wire, node: int, scaling: p.AxisScaling) -> None:
    for (index, sub), value in scaling.objects().items():
        wire.write(index, sub, value, 4, node=node)


def test_identity_of_every_joint_matches_the_joint_table(wire: Wire) -> None:
    for j in joints.JOINTS:
        found = tuple(wire.read(od.IDENTITY, sub, node=j.node_id) for sub in (1, 2, 3))
        assert found == (j.identity.vendor_id, j.identity.product_code, j.identity.revision)
        assert wire.read(od.IDENTITY, od.IDENTITY_SERIAL, node=j.node_id) == j.node_id


def test_rotary_counts_follow_the_scaling_the_host_writes(wire: Wire) -> None:
    """With the KYCT140 scaling written, 2500 counts are 1 degree of the table (0.0004°/count);
    with the power-up defaults they would be 2.5 degrees."""
    write_scaling(wire, J4.node_id, J4.scaling)
    for (index, sub), value in J4.scaling.objects().items():
        assert wire.read(index, sub, node=J4.node_id) == value
    wire.write(od.HOMING_METHOD, 0, 37, 1, node=J4.node_id)
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.START, 0))
    wire.step()
    for word in (0x06, 0x07, 0x0F):
        wire.send(p.ControlPdo(J4.node_id, word, p.OpMode.HOMING))
        wire.step()
    wire.send(p.ControlPdo(J4.node_id, 0x1F, p.OpMode.HOMING))
    wire.step(20)
    start_deg = wire.drives.true_position("J4")
    wire.write(od.PROFILE_VELOCITY, 0, 20_000, 4, node=J4.node_id)
    wire.send(p.ControlPdo(J4.node_id, 0x0F, PP))
    wire.send(p.TargetPdo(J4.node_id, 2500, 20_000))
    wire.send(p.ControlPdo(J4.node_id, 0x1F, PP))
    wire.step(2000)
    assert wire.drives.true_position("J4") - start_deg == pytest.approx(1.0, abs=0.001)
    assert abs(wire.read(od.POSITION_ACTUAL_VALUE, signed=True, node=J4.node_id) - 2500) <= 1


def test_scaling_is_refused_while_energised_and_when_zero(wire: Wire) -> None:
    enable(wire, PP)
    answer = _download(wire, 1, od.FEED_CONSTANT, 1, (4000).to_bytes(4, "little"))
    assert answer.kind is SdoResponseKind.ABORT and answer.abort_code == 0x08000022
    control(wire, 0x0000, PP)
    answer = _download(wire, 1, od.FEED_CONSTANT, 1, (0).to_bytes(4, "little"))
    assert answer.kind is SdoResponseKind.ABORT
    assert wire.read(od.FEED_CONSTANT, 1) == 5000  # unchanged


def test_quick_stop_option_code_default_and_supported_values(wire: Wire) -> None:
    assert wire.read(od.QUICK_STOP_OPTION_CODE, signed=True) == 2  # CiA 402 default
    answer = _download(wire, 1, od.QUICK_STOP_OPTION_CODE, 0, (3).to_bytes(2, "little"))
    assert answer.kind is SdoResponseKind.ABORT and answer.abort_code == 0x06090030
    hold_after_stop(wire)
    assert wire.read(od.QUICK_STOP_OPTION_CODE, signed=True) == 6


def test_power_up_defaults_no_limits_and_heartbeat_times(wire: Wire) -> None:
    assert wire.read(od.SOFTWARE_POSITION_LIMIT, 1, signed=True) == -(2**31)
    assert wire.read(od.SOFTWARE_POSITION_LIMIT, 2, signed=True) == 2**31 - 1
    assert wire.read(od.CONSUMER_HEARTBEAT_TIME, 1) == p.HOST_NODE_ID << 16 | 250
    assert wire.read(od.PRODUCER_HEARTBEAT_TIME) == 100
    wire.write(od.PRODUCER_HEARTBEAT_TIME, 0, 50, 2)
    mark = wire.ticks
    wire.step(500)
    beats = [m for m in wire.of(p.Heartbeat, since=mark) if m.node_id == 1]
    assert len(beats) in (9, 10, 11)


def test_software_limits_the_host_writes_fault_an_ip_setpoint_outside(wire: Wire) -> None:
    enable(wire, p.OpMode.HOMING)
    wire.write(od.HOMING_METHOD, 0, 37, 1)
    control(wire, 0x001F, p.OpMode.HOMING)
    wire.step(10)
    control(wire, 0x000F, p.OpMode.INTERPOLATED_POSITION)
    wire.write(od.SOFTWARE_POSITION_LIMIT, 1, -50_000, 4)
    wire.write(od.SOFTWARE_POSITION_LIMIT, 2, 50_000, 4)
    wire.send(p.SetpointPdo(1, 0, 0))
    wire.send(p.SetpointPdo(1, -60_000, 1))
    wire.step(5)
    limit = [m for m in wire.of(p.Emcy) if m.code is p.EmcyCode.SOFTWARE_LIMIT]
    assert limit and limit[0].detail == p.emcy.LimitSwitch.NEGATIVE.value
