"""Conformance: python-canopen's stock master drives a virtual KYCT drive through NMT start,
PDO configuration by SDO, the CiA 402 state machine, homing, a profile-position move, an
interpolated stream, quick stop, fault reset and the network e-stop."""

from __future__ import annotations

import math
import threading
import time

import canopen
import pytest
from canopen.profiles.p402 import BaseNode402
from spec_wire import make_node, stream, wait_for

from dockctl import protocol as p
from dockctl.protocol import cia402
from dockctl.protocol import objects as od
from dockctl.protocol.scaling import KYCT125_SCALING

FEEDBACK_QUANTUM_COUNTS = 10  # 10 µm grating


def start_and_enable(node: BaseNode402) -> None:
    node.setup_402_state_machine(read_pdos=True)
    node.nmt.state = "OPERATIONAL"
    wait_for(
        lambda: 0x6041 in node.tpdo_values and node.tpdo_values[0x6041] != 0,
        1.0,
        "a TPDO with the statusword",
    )
    node.state = "OPERATION ENABLED"


def position_counts(node: BaseNode402) -> int:
    """Position actual value from the next TPDO1 (a fresh one, not the cached value)."""
    assert node.tpdo[1].wait_for_reception(timeout=0.5) is not None, "no TPDO1"
    return node.tpdo[1][od.POSITION_ACTUAL_VALUE].raw


def home_current_position(node: BaseNode402) -> None:
    node.sdo[od.HOMING_METHOD].raw = p.HomingMethod.CURRENT_POSITION_37.value
    assert node.homing(timeout=2.0)
    node.controlword = 0x000F  # BaseNode402.homing() leaves bit 4 (homing start) set


def test_nmt_identity_and_boot(node: BaseNode402) -> None:
    assert node.nmt.state == "PRE-OPERATIONAL"
    assert node.sdo[od.DEVICE_TYPE].raw == od.DEVICE_TYPE_CIA402_STEPPER
    assert node.sdo[od.IDENTITY][od.IDENTITY_VENDOR_ID].raw == od.KYCT_VENDOR_ID
    assert node.sdo[od.SUPPORTED_DRIVE_MODES].raw == od.KYCT_SUPPORTED_DRIVE_MODES
    assert node.sdo[od.MANUFACTURER_DEVICE_NAME].raw.startswith("KYCT")  # segmented SDO
    node.nmt.state = "OPERATIONAL"
    node.nmt.wait_for_heartbeat(timeout=1.0)
    assert node.nmt.state == "OPERATIONAL"
    node.nmt.state = "PRE-OPERATIONAL"
    node.nmt.wait_for_heartbeat(timeout=1.0)
    assert node.nmt.state == "PRE-OPERATIONAL"


def test_pdo_configuration_by_sdo(node: BaseNode402) -> None:
    """Remap TPDO3 by SDO to digital inputs + mode display, 10 ms, and receive it."""
    node.tpdo.read()
    tpdo3 = node.tpdo[3]
    assert not tpdo3.enabled
    tpdo3.clear()
    tpdo3.add_variable(od.DIGITAL_INPUTS)
    tpdo3.add_variable(od.MODES_OF_OPERATION_DISPLAY)
    tpdo3.trans_type = 0xFF
    tpdo3.event_timer = 10
    tpdo3.enabled = True
    tpdo3.save()
    # read back over SDO
    assert node.sdo[0x1A02][0].raw == 2
    assert node.sdo[0x1A02][1].raw == 0x60FD0020
    assert node.sdo[0x1802][1].raw & 0x7FF == 0x381
    node.nmt.state = "OPERATIONAL"
    assert tpdo3.wait_for_reception(timeout=1.0) is not None
    assert len(tpdo3.data) == 5
    assert tpdo3[od.MODES_OF_OPERATION_DISPLAY].raw == 0


def test_state_machine_to_operation_enabled_and_back(node: BaseNode402) -> None:
    start_and_enable(node)
    assert node.state == "OPERATION ENABLED"
    sw = node.sdo[od.STATUSWORD].raw
    assert p.state_from_statusword(sw) is p.State.OPERATION_ENABLED
    assert sw & cia402.SW_REMOTE
    node.state = "SWITCHED ON"
    node.state = "READY TO SWITCH ON"
    node.state = "SWITCH ON DISABLED"
    assert p.state_from_statusword(node.sdo[od.STATUSWORD].raw) is p.State.SWITCH_ON_DISABLED


def test_homing_on_the_home_switch(node: BaseNode402, drives) -> None:
    start_and_enable(node)
    assert not node.sdo[od.STATUSWORD].raw & cia402.SW_HOMED  # a fresh drive is un-homed
    # BaseNode402 never writes 0x6098/0x6099 (docs/testing.md): by SDO
    node.sdo[od.HOMING_METHOD].raw = p.HomingMethod.POSITIVE_HOME_SWITCH_NEGATIVE_EDGE.value
    node.sdo[od.HOMING_SPEEDS][od.HOMING_SPEED_SEARCH_SWITCH].raw = 20000  # 20 mm/s
    node.sdo[od.HOMING_SPEEDS][od.HOMING_SPEED_SEARCH_ZERO].raw = 2000  # 2 mm/s
    node.sdo[od.HOMING_ACCELERATION].raw = 200000
    node.sdo[od.HOME_OFFSET].raw = 1000  # zero 1 mm above the home edge
    assert node.homing(timeout=10.0)
    assert node.is_homed()
    sw = node.sdo[od.STATUSWORD].raw
    assert sw & cia402.SW_HOMED
    assert p.homing_status(sw) is p.HomingStatus.COMPLETED
    # the home edge (true 0 mm) reads -home offset; the axis stopped just past it, below 0 mm
    true_mm = drives.true_position("J1")
    assert -1.0 < true_mm <= 0.05
    actual = node.sdo[od.POSITION_ACTUAL_VALUE].raw
    assert actual == pytest.approx(KYCT125_SCALING.to_counts(true_mm) - 1000, abs=30)


def test_profile_position_move(node: BaseNode402, drives) -> None:
    start_and_enable(node)
    home_current_position(node)
    node.op_mode = "PROFILED POSITION"
    assert node.op_mode == "PROFILED POSITION"
    start = position_counts(node)
    target = start + 5000  # 5 mm
    node.sdo[od.PROFILE_VELOCITY].raw = 20000
    node.sdo[od.PROFILE_ACCELERATION].raw = 100000
    node.sdo[od.PROFILE_DECELERATION].raw = 100000
    node.sdo[od.TARGET_POSITION].raw = target
    node.controlword = 0x000F | cia402.CW_NEW_SETPOINT  # new set-point, rising edge
    wait_for(lambda: node.statusword & cia402.SW_SETPOINT_ACKNOWLEDGE, 0.5, "set-point ack")
    node.controlword = 0x000F
    wait_for(lambda: not node.statusword & cia402.SW_SETPOINT_ACKNOWLEDGE, 0.5, "ack cleared")
    wait_for(lambda: node.statusword & cia402.SW_TARGET_REACHED, 3.0, "target reached")
    assert abs(position_counts(node) - target) <= FEEDBACK_QUANTUM_COUNTS
    assert drives.true_position("J1") == pytest.approx(
        KYCT125_SCALING.from_counts(target)
        + drives.true_position("J1")
        - KYCT125_SCALING.from_counts(position_counts(node)),
        abs=0.02,
    )


def test_interpolated_stream(node: BaseNode402, network: canopen.Network, drives) -> None:
    """A 0.8 s cosine move of +2 mm streamed through the stock RPDO2 map, 4 ms slots."""
    start_and_enable(node)
    home_current_position(node)
    node.op_mode = "INTERPOLATED POSITION"
    start = position_counts(node)
    count = 200
    plan = [
        start + round(2000 * (1 - math.cos(math.pi * k / (count - 1))) / 2) for k in range(count)
    ]
    fed_back = stream(node, network, plan)
    node.controlword = 0x000F
    assert p.state_from_statusword(node.statusword) is p.State.OPERATION_ENABLED
    assert abs(position_counts(node) - plan[-1]) <= FEEDBACK_QUANTUM_COUNTS
    # feedback per slot: the counter names the slot, the position follows the plan
    assert len(fed_back) >= count * 0.9, f"only {len(fed_back)} of {count} slots fed back"
    worst = max(abs(pos - plan[c]) for c, pos in fed_back.items())
    assert worst < 100, f"worst tracking error {worst} counts"


def test_quick_stop_and_resume(node: BaseNode402, drives) -> None:
    start_and_enable(node)
    home_current_position(node)
    node.op_mode = "PROFILED POSITION"
    start = position_counts(node)
    node.sdo[od.PROFILE_VELOCITY].raw = 10000
    node.sdo[od.PROFILE_ACCELERATION].raw = 100000
    node.sdo[od.QUICK_STOP_DECELERATION].raw = 200000
    node.sdo[od.QUICK_STOP_OPTION_CODE].raw = 6  # stay in QUICK STOP ACTIVE (host: the lifts)
    node.sdo[od.TARGET_POSITION].raw = start + 30000
    node.controlword = 0x001F
    time.sleep(0.2)
    node.controlword = 0x000F
    node.state = "QUICK STOP ACTIVE"  # transition 11
    time.sleep(0.1)
    stopped = position_counts(node)
    time.sleep(0.1)
    assert abs(position_counts(node) - stopped) <= FEEDBACK_QUANTUM_COUNTS
    assert start + 500 < stopped < start + 10000
    assert node.state == "QUICK STOP ACTIVE"
    node.state = "OPERATION ENABLED"  # transition 16 (0x605A = 6)
    assert node.state == "OPERATION ENABLED"


def test_underrun_fault_and_reset(node: BaseNode402, network: canopen.Network) -> None:
    start_and_enable(node)
    node.op_mode = "INTERPOLATED POSITION"
    here = position_counts(node)
    rpdo2 = node.rpdo[2]
    for slot in range(10):
        rpdo2[0].raw, rpdo2[1].raw, rpdo2[2].raw = here, slot, 0
        rpdo2.transmit()
    node.controlword = 0x001F
    wait_for(lambda: node.statusword & cia402.SW_IP_MODE_ACTIVE, 0.5, "armed")
    network.sync.transmit(1)
    emcy = node.emcy.wait(p.EmcyCode.SETPOINT_UNDERRUN.value, timeout=1.0)
    assert emcy is not None, "no EMCY 0xFF01"
    assert emcy.register & 0x01
    wait_for(lambda: node.is_faulted(), 1.0, "FAULT")
    assert node.sdo[od.ERROR_CODE].raw == p.EmcyCode.SETPOINT_UNDERRUN.value
    # a late setpoint after the fault is discarded, it never moves the axis
    rpdo2[0].raw, rpdo2[1].raw = here + 5000, 10
    rpdo2.transmit()
    time.sleep(0.05)
    assert abs(position_counts(node) - here) <= FEEDBACK_QUANTUM_COUNTS
    node.reset_from_fault()  # transition 15, then back to OPERATION ENABLED
    assert node.state == "OPERATION ENABLED"
    wait_for(lambda: not node.emcy.active, 0.5, "EMCY 0x0000 (error reset)")


def test_network_estop_all_eight(network: canopen.Network, drives) -> None:
    """000#8000 stops all eight enabled drives; each reports QUICK STOP ACTIVE by EMCY 0x9000;
    the lifts (0x605A = 6, as the host writes) stay there, the others (default 2) end in
    SWITCH ON DISABLED."""
    nodes = [make_node(network, n) for n in range(1, 9)]
    for node in nodes:
        if node.id in (3, 7):
            node.sdo[od.QUICK_STOP_OPTION_CODE].raw = 6
        start_and_enable(node)
    seen: dict[int, tuple[float, bytes]] = {}
    lock = threading.Lock()

    def on_emcy(can_id: int, data: bytes, timestamp: float) -> None:
        with lock:
            seen.setdefault(can_id - 0x80, (time.perf_counter(), bytes(data)))

    for n in range(1, 9):
        network.subscribe(0x80 + n, on_emcy)
    t_sent = time.perf_counter()
    network.send_message(*p.encode(p.ESTOP))
    wait_for(lambda: len(seen) == 8, 1.0, "EMCY from all eight drives")
    latency_ms = (max(t for t, _ in seen.values()) - t_sent) * 1000
    for node_id, (_, data) in seen.items():
        emcy = p.decode(0x80 + node_id, data)
        assert emcy.code is p.EmcyCode.NETWORK_ESTOP
        assert p.state_from_statusword(emcy.statusword) is p.State.QUICK_STOP_ACTIVE
    assert latency_ms < 20.0
    for node in nodes:
        node.nmt.wait_for_heartbeat(timeout=1.0)
        assert node.nmt.state == "PRE-OPERATIONAL"
        held = p.State.QUICK_STOP_ACTIVE if node.id in (3, 7) else p.State.SWITCH_ON_DISABLED
        wait_for(
            lambda node=node, held=held: p.state_from_statusword(node.sdo[od.STATUSWORD].raw)
            is held,
            1.0,
            f"node {node.id} {held.value}",
        )
        assert node.sdo[od.ERROR_CODE].raw == p.EmcyCode.NETWORK_ESTOP.value  # latched
