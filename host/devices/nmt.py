"""Network management of the eight drives: the host heartbeat, the drives' heartbeats, NMT.

The host listens before it sends (another master's heartbeat, NMT or SYNC heard means the bus
belongs to that host), then produces its own heartbeat (node 0x7F, watched by every drive in
0x1016) and broadcasts NMT commands. Mixed into :class:`dockctl.host.devices.axes.Axes`.
"""

from __future__ import annotations

import logging
import threading
import time

import canopen
from dockctl.host.devices.drive import RemoteDrive
from dockctl.host.devices.settings import AxesSettings
from dockctl.host.errors import BusError
from dockctl.host.transport.bus_clock import wall_time_s
from dockctl.protocol.cobid import HOST_NODE_ID
from dockctl.protocol.frames import Heartbeat, NmtCommand, NmtCommandSpecifier, NmtState

logger = logging.getLogger(__name__)

#: Host heartbeat periods listened to for another master before the first frame is sent.
MASTER_LISTEN_PERIODS = 3


class NetworkManagement:
    """Heartbeats (host produced, drives consumed) and NMT of the drive set (CiA 301)."""

    link: canopen.Network
    settings: AxesSettings
    drives: list[RemoteDrive]
    nodes: list[canopen.RemoteNode]
    _hb_stop: threading.Event
    _hb_thread: threading.Thread | None
    host_heartbeat_started_s: float | None
    host_heartbeat_paused: threading.Event

    def start_host_heartbeat(self) -> None:
        """Produce the host heartbeat (node 0x7F) that every drive watches (0x1016)."""
        if self._hb_thread is not None:
            return
        frame = Heartbeat(HOST_NODE_ID, NmtState.OPERATIONAL).encode()
        period = self.settings.host_heartbeat_period_s

        def run() -> None:
            while not self._hb_stop.wait(period):
                if not self.host_heartbeat_paused.is_set():
                    try:
                        self.link.send_message(*frame)
                    except BusError as err:
                        logger.error("host heartbeat: %s", err)
        self.host_heartbeat_started_s = wall_time_s()
        self.link.send_message(*frame)
        self._hb_thread = threading.Thread(target=run, name="host-heartbeat", daemon=True)
        self._hb_thread.start()

    def stop_host_heartbeat(self) -> None:
        self._hb_stop.set()
        if self._hb_thread is not None:
            self._hb_thread.join(timeout=1.0)
            self._hb_thread = None

    def wait_heartbeats(self, timeout_s: float | None = None) -> None:
        """Wait until every drive's heartbeat has been seen.

        Raises:
            BusError: naming the drives not heard.
        """
        timeout_s = self.settings.connect_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            missing = [d for d in self.drives if d.heartbeat_frame_s is None]
            if not missing:
                return
            time.sleep(0.01)
        names = ", ".join(f"{d.joint} (node {d.node_id})" for d in missing)
        raise BusError(f"no heartbeat from {names} within {timeout_s:g} s")

    def connect(self) -> None:
        """Heartbeats of all eight, no other master, identity check (before configuration).

        The host listens before it sends anything: a bus on which another host's heartbeat,
        NMT or SYNC is heard belongs to that host (a running dock), and this one refuses to
        touch the drives (only ``status`` and ``estop`` may run beside it).

        Raises:
            BusError: a drive not heard, another master on the bus, a drive not a KYCT drive.
        """
        started = time.monotonic()
        self.wait_heartbeats()
        time.sleep(max(0.0, MASTER_LISTEN_PERIODS * self.settings.host_heartbeat_period_s
                       - (time.monotonic() - started)))
        foreign = self.link.foreign_master
        if foreign is not None:
            raise BusError(f"another host is driving this bus ({foreign.what} heard): "
                           "refusing to command the drives; only status and estop may run "
                           "beside it")
        self.start_host_heartbeat()
        self.attach_nodes()
        self.check_identity()

    def nmt(self, command: NmtCommandSpecifier) -> None:
        """Broadcast an NMT command to all nodes."""
        self.link.send_message(*NmtCommand(command, 0).encode())

    def start(self) -> None:
        """NMT start all; wait until every heartbeat says OPERATIONAL."""
        self.nmt(NmtCommandSpecifier.START)
        for d in self.drives:
            d.wait_for(lambda x: x.nmt_state is NmtState.OPERATIONAL, self.settings.state_timeout_s,
                       "OPERATIONAL heartbeat")

    def alive(self, d: RemoteDrive) -> bool:
        """Whether the drive's heartbeat is fresh in bus time (a lost drive gets no SDO)."""
        return self.link.clock.age_s(d.heartbeat_frame_s) <= self.settings.heartbeat_timeout_s
