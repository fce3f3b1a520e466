"""The embedded backend on the real-time drive thread, driven by a stock CANopen master
(python-canopen's RemoteNode / BaseNode402 from protocol's EDS)."""

from __future__ import annotations

import time

import canopen
import pytest

from dockctl.protocol import objects as od
from dockctl.protocol.eds import EDS_PATH
from dockctl.virtual_axes import EmbeddedBackend
from dockctl.virtual_axes.embedded import EmbeddedBackend as FromEntryPointPath


def test_entry_point_names_the_backend() -> None:
    from importlib.metadata import entry_points

    (ep,) = [e for e in entry_points(group="dockctl.backends") if e.name == "embedded"]
    assert ep.load() is FromEntryPointPath
    (cmd,) = [e for e in entry_points(group="dockctl.commands") if e.name == "virtual-axes"]
    assert callable(cmd.load())


def test_backend_start_stop_and_ground_truth() -> None:
    backend = EmbeddedBackend()
    kwargs = backend.start()
    try:
        assert kwargs["interface"] == "virtual"
        truth = backend.true_positions()
        assert set(truth) == {f"J{i}" for i in range(1, 9)}
        assert -100 < truth["J1"] < 100 and -10 < truth["J4"] < 10
        time.sleep(0.05)
        stats = backend.drive_set.stats()
        assert stats.drive_ticks >= 30
    finally:
        backend.stop()
    backend.stop()  # idempotent


@pytest.fixture
def master():
    with EmbeddedBackend() as bus_kwargs:
        network = canopen.Network()
        network.connect(**bus_kwargs)
        try:
            yield network
        finally:
            network.disconnect()


def test_stock_master_enables_homes_and_jogs(master) -> None:
    node = canopen.BaseNode402(5, str(EDS_PATH))
    master.add_node(node)
    assert node.sdo[od.DEVICE_TYPE].raw == od.DEVICE_TYPE_CIA402_STEPPER
    assert node.sdo[od.SUPPORTED_DRIVE_MODES].raw == od.KYCT_SUPPORTED_DRIVE_MODES
    node.nmt.state = "OPERATIONAL"
    node.nmt.wait_for_heartbeat(timeout=1.0)
    node.setup_402_state_machine(read_pdos=True)
    node.state = "SWITCHED ON"
    node.state = "OPERATION ENABLED"
    assert node.state == "OPERATION ENABLED"
    node.sdo[od.HOMING_METHOD].raw = 37
    node.op_mode = "HOMING"
    assert node.homing(timeout=5, restore_op_mode=False)
    node.controlword = 0x0F  # homing() leaves bit 4 set: clear it for the next rising edge
    assert node.sdo[od.POSITION_ACTUAL_VALUE].raw == 0
    node.op_mode = "PROFILED POSITION"
    node.sdo[od.PROFILE_VELOCITY].raw = 20000
    node.sdo[od.PROFILE_ACCELERATION].raw = 100000
    node.sdo[od.PROFILE_DECELERATION].raw = 100000
    node.sdo[od.TARGET_POSITION].raw = 3000
    node.controlword = 0x1F
    node.controlword = 0x0F
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and node.sdo[od.POSITION_ACTUAL_VALUE].raw != 3000:
        time.sleep(0.05)
    assert node.sdo[od.POSITION_ACTUAL_VALUE].raw == 3000
