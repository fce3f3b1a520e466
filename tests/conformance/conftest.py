"""A stock CANopen master (python-canopen ``BaseNode402`` / ``RemoteNode`` built from the EDS)
against the virtual KYCT drives on a python-can ``virtual`` bus."""

from __future__ import annotations

import can
import canopen
import pytest
from canopen.profiles.p402 import BaseNode402
from spec_wire import Wire, make_node

from dockctl.virtual_axes.drive_config import config_from_dict
from dockctl.virtual_axes.drive_set import DriveSet

#: J1 starts 3 mm above its home switch edge (0 mm, positive switch): homing stays short.
CONFIG = {"axes": {"J1": {"initial_position_mm": 3.0}, "J4": {"initial_position_deg": 1.0}}}


@pytest.fixture
def drives(virtual_channel: str):
    drive_set = DriveSet(
        {"interface": "virtual", "channel": virtual_channel}, config=config_from_dict(CONFIG)
    )
    drive_set.start()
    try:
        yield drive_set
    finally:
        drive_set.stop()


@pytest.fixture
def network(drives: DriveSet, virtual_channel: str):
    net = canopen.Network()
    net.connect(interface="virtual", channel=virtual_channel, receive_own_messages=False)
    try:
        yield net
    finally:
        net.sync.stop()
        net.disconnect()


@pytest.fixture
def node(network: canopen.Network) -> BaseNode402:
    return make_node(network, 1)


@pytest.fixture
def wire(virtual_bus: can.BusABC, virtual_channel: str):
    """Eight drives on the manual clock (J1 3 mm above its home edge) and the host's end."""
    config = config_from_dict({"axes": {"J1": {"initial_position_mm": 3.0}}})
    drives = DriveSet(
        {"interface": "virtual", "channel": virtual_channel}, config=config, clock="manual"
    )
    drives.start()
    try:
        yield Wire(virtual_bus, drives)
    finally:
        drives.stop()
