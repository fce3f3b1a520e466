"""Conformance across processes: the virtual axes in their own process (``python -m
virtual_axes``) on udp_multicast (interface-local group, a port of this test's own), driven by
python-canopen's stock master in this process."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import canopen
import pytest
from canopen.profiles.p402 import BaseNode402
from spec_wire import stream

from dockctl import protocol as p
from dockctl.protocol import EDS_PATH, cia402
from dockctl.protocol import objects as od

pytestmark = pytest.mark.multiprocess

GROUP = "ff11:7079:7468:6f6e:6465:6d6f:6d63:6173"  # docs/testing.md: interface-local, never leaves
ROOT = Path(__file__).resolve().parents[2]

#: udp_multicast hands a bus its own frames back (docs/testing.md). python-canopen's PdoMap takes an
#: echoed RPDO for a received one, measures a "period" from two echoes, and from then on its
#: controlword setter no longer transmits (it believes a periodic task does). So the master
#: accepts only what drives produce: EMCY, TPDO1-4, SDO responses, heartbeats.
DRIVE_PRODUCED = [
    {"can_id": base, "can_mask": 0x780}
    for base in (0x080, 0x180, 0x280, 0x380, 0x480, 0x580, 0x700)
]


def _port() -> int:
    # unique per process and parallel worker; clear of the default 43113
    return 44000 + (os.getpid() % 5000) * 3


@pytest.fixture
def udp_axes(tmp_path: Path):
    port = _port()
    log = tmp_path / "virtual_axes.log"
    with log.open("w") as err:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "dockctl.virtual_axes",
                "--interface",
                "udp_multicast",
                "--channel",
                GROUP,
                "--port",
                str(port),
            ],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=err,
        )
    try:
        yield port, proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        tail = log.read_text(errors="replace")[-2000:]
        assert proc.returncode == 0, f"virtual axes exited {proc.returncode}: {tail}"


@pytest.fixture
def udp_network(udp_axes):
    port, _proc = udp_axes
    net = canopen.Network()
    net.connect(
        interface="udp_multicast",
        channel=GROUP,
        port=port,
        receive_own_messages=False,
        can_filters=DRIVE_PRODUCED,
    )
    try:
        yield net
    finally:
        net.disconnect()


def _wait(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.002)


def test_stock_master_across_processes(udp_network: canopen.Network) -> None:
    nodes = []
    for node_id in range(1, 9):
        node = BaseNode402(node_id, str(EDS_PATH))
        udp_network.add_node(node)
        node.nmt.wait_for_heartbeat(timeout=10.0)  # the process may still be starting
        nodes.append(node)
    node = nodes[0]
    assert node.sdo[od.DEVICE_TYPE].raw == od.DEVICE_TYPE_CIA402_STEPPER
    for n in nodes:
        n.setup_402_state_machine(read_pdos=True)
    udp_network.nmt.state = "OPERATIONAL"  # broadcast start
    for n in nodes:
        _wait(lambda n=n: n.tpdo_values.get(od.STATUSWORD, 0) != 0, 2.0, f"TPDO of {n.id}")
        n.state = "OPERATION ENABLED"
    # homing on the current position, then a 2 mm profile-position move of J1
    node.sdo[od.HOMING_METHOD].raw = p.HomingMethod.CURRENT_POSITION.value
    assert node.homing(timeout=3.0)
    node.controlword = 0x000F
    node.op_mode = "PROFILED POSITION"
    node.sdo[od.PROFILE_VELOCITY].raw = 20000
    node.sdo[od.PROFILE_ACCELERATION].raw = 100000
    node.sdo[od.TARGET_POSITION].raw = 2000
    node.controlword = 0x001F
    _wait(lambda: node.statusword & cia402.SW_SETPOINT_ACKNOWLEDGE, 1.0, "set-point ack")
    node.controlword = 0x000F
    _wait(lambda: node.statusword & cia402.SW_TARGET_REACHED, 3.0, "target reached")
    assert node.tpdo[1].wait_for_reception(timeout=0.5) is not None
    assert abs(node.tpdo[1][od.POSITION_ACTUAL_VALUE].raw - 2000) <= 10
    # an interpolated stream of J1: +1 mm cosine over 100 slots of 10 ms
    node.op_mode = "INTERPOLATED POSITION"
    assert node.tpdo[1].wait_for_reception(timeout=0.5) is not None
    here = node.tpdo[1][od.POSITION_ACTUAL_VALUE].raw
    plan = [here + round(500 * (1 - math.cos(math.pi * k / 99))) for k in range(100)]
    fed_back = stream(node, udp_network, plan)
    node.controlword = 0x000F
    assert len(fed_back) >= 90, f"{len(fed_back)} of 100 slots fed back across processes"
    assert max(abs(pos - plan[c]) for c, pos in fed_back.items()) < 100
    # quick stop and back (transitions 11 and 16, which need 0x605A = 6, as the host writes)
    node.sdo[od.QUICK_STOP_OPTION_CODE].raw = p.cia402.QuickStopOption.RAMP_THEN_STAY.value
    node.state = "QUICK STOP ACTIVE"
    node.state = "OPERATION ENABLED"
    # underrun: five slots, then nothing -> EMCY 0xFF01, FAULT; fault reset
    rpdo2 = node.rpdo[2]
    for slot in range(5):
        rpdo2[0].raw, rpdo2[1].raw, rpdo2[2].raw = plan[-1], slot, 0
        rpdo2.transmit()
    node.controlword = 0x001F
    _wait(lambda: node.statusword & cia402.SW_IP_MODE_ACTIVE, 1.0, "armed")
    udp_network.sync.transmit(1)
    underrun = p.EmcyCode.SETPOINT_UNDERRUN.value
    _wait(lambda: any(e.code == underrun for e in node.emcy.log), 1.0, "EMCY 0xFF01")
    _wait(node.is_faulted, 1.0, "FAULT")
    node.reset_from_fault()
    assert node.state == "OPERATION ENABLED"
    # the network e-stop: every enabled drive answers EMCY 0x9000 in QUICK STOP ACTIVE
    for n in nodes:
        n.emcy.reset()
    udp_network.send_message(*p.encode(p.ESTOP))
    code = p.EmcyCode.NETWORK_ESTOP.value
    for n in nodes:  # EmcyConsumer.wait() only sees EMCYs after the call: poll the log
        _wait(lambda n=n: any(e.code == code for e in n.emcy.log), 1.0, f"EMCY of {n.id}")
        emcy = next(e for e in n.emcy.log if e.code == code)
        statusword = int.from_bytes(emcy.data[0:2], "little")  # manufacturer bytes
        assert p.state_from_statusword(statusword) is p.State.QUICK_STOP_ACTIVE
