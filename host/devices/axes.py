"""The eight drives together (J1..J8): a thin façade over one module per CiA service.

==========================  ===========================================================
:mod:`.nmt`                 host heartbeat, drives' heartbeats, another master, NMT
:mod:`.configure`           SDO clients, identity, connect-time settings read back, brakes
:mod:`.p402`                the CiA 402 state machine: enable, mode changes, release
:mod:`.homing`              homing of one group (mode 6)
:mod:`.profile`             profile-position moves (mode 1)
:mod:`.process_data`        feedback positions, ip buffer fill, passive status by SDO
:mod:`.drive`               one remote drive's PDOs, EMCY and heartbeat (receive thread)
:mod:`.latch`               the e-stop latch every drive keeps (0x2060)
==========================  ===========================================================

SDO traffic stays on the calling thread (python-canopen's SDO client has no lock); PDOs go
through :class:`dockctl.host.devices.drive.RemoteDrive`. Object indices come from protocol/.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import canopen
from dockctl.host.devices.configure import SDO_TIMEOUT_S, SdoConfiguration
from dockctl.host.devices.drive import Feedback, RemoteDrive
from dockctl.host.devices.homing import Homing
from dockctl.host.devices.nmt import NetworkManagement
from dockctl.host.devices.p402 import StateMachine402
from dockctl.host.devices.process_data import ProcessData
from dockctl.host.devices.profile import ProfileMoves
from dockctl.host.devices.settings import AxesSettings
from dockctl.protocol.emcy import EmcyReport
from dockctl.protocol.joints import JOINTS

__all__ = ["SDO_TIMEOUT_S", "Axes"]


class Axes(NetworkManagement, SdoConfiguration, StateMachine402, Homing, ProfileMoves,
           ProcessData):
    """The eight remote drives of J1..J8.

    Args:
        link: the CAN link (a canopen Network).
        settings: the drives' settings (node ids, strokes, homing, heartbeats, timeouts).
        on_emcy: receive-thread callback for every EMCY.
        on_feedback: receive-thread callback for every feedback frame.
    """

    def __init__(
        self,
        link: canopen.Network,
        settings: AxesSettings,
        on_emcy: Callable[[RemoteDrive, EmcyReport], None] | None = None,
        on_feedback: Callable[[RemoteDrive, Feedback], None] | None = None,
    ) -> None:
        self.link = link
        self.settings = settings
        if len(settings.strokes_mm_deg) != len(JOINTS):
            raise ValueError("Axes needs the half-stroke of every joint (0x607D)")
        self.drives: list[RemoteDrive] = []
        self.nodes: list[canopen.RemoteNode] = []
        for j, node_id in enumerate(settings.node_ids):
            self.drives.append(RemoteDrive(link, JOINTS[j].name, node_id, JOINTS[j].scaling,
                                           on_emcy=on_emcy, on_feedback=on_feedback))
        self._hb_stop = threading.Event()
        self.host_heartbeat_started_s: float | None = None  # wall s of the first one sent
        self._hb_thread: threading.Thread | None = None
        self.host_heartbeat_paused = threading.Event()  # test hook: a host stall of heartbeats

    def close(self) -> None:
        self.stop_host_heartbeat()
        for d in self.drives:
            d.close()
