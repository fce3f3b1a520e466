"""What the drives report: positions from feedback (TPDO1), buffer fill and status by SDO.

Mixed into :class:`dockctl.host.devices.axes.Axes`.
"""

from __future__ import annotations

import canopen
from dockctl.host.devices.configure import sdo_error
from dockctl.host.devices.drive import RemoteDrive
from dockctl.host.devices.settings import AxesSettings
from dockctl.host.errors import BusError
from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import SW_HOMED, state_from_statusword
from dockctl.protocol.emcy import EmcyCode
from dockctl.protocol.errors import DecodeError


class ProcessData:
    """Reads of the drives' state: feedback positions, ip buffer fill, a passive status."""

    link: canopen.Network
    settings: AxesSettings
    drives: list[RemoteDrive]
    nodes: list[canopen.RemoteNode]

    def positions(self) -> list[float]:
        """The last feedback position of every joint, mm/deg.

        Raises:
            BusError: a drive has sent no feedback yet.
        """
        out = []
        for d in self.drives:
            if d.position is None:
                raise BusError(f"{d.joint}: no position feedback yet")
            out.append(d.position)
        return out

    @property
    def buffer_slots(self) -> int:
        """The interpolation buffer size written to every drive (0x60C4:02)."""
        return self.settings.buffer_slots

    def buffered_setpoints(self) -> list[int]:
        """Setpoints each drive holds in its ip buffer (0x60C4:04, by SDO), J1..J8."""
        out = []
        for d, node in zip(self.drives, self.nodes, strict=True):
            try:
                out.append(int(node.sdo[od.INTERPOLATION_DATA_CONFIGURATION]
                               [od.IP_BUFFER_POSITION].raw))
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
                raise sdo_error(d, "ip buffer read (0x60C4:04)", err) from err
        return out

    def read_status(self) -> list[dict]:
        """Passive status of every drive by SDO (works in PRE-OPERATIONAL, where no PDO flows).

        Returns:
            One dict per joint: statusword, CiA 402 state, homed, position (mm/deg), error code.
        """
        self.attach_nodes()
        rows = []
        for d, node in zip(self.drives, self.nodes, strict=True):
            try:
                sw = int(node.sdo[od.STATUSWORD].raw)
                counts = int(node.sdo[od.POSITION_ACTUAL_VALUE].raw)
                code = int(node.sdo[od.ERROR_CODE].raw)
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
                raise sdo_error(d, "status read", err) from err
            try:
                state = state_from_statusword(sw).value
            except DecodeError:
                state = f"statusword 0x{sw:04X}"
            try:
                fault = EmcyCode(code).name
            except ValueError:
                fault = f"0x{code:04X}"
            rows.append({"joint": d.joint, "node_id": d.node_id,
                         "nmt": d.nmt_state.name if d.nmt_state else None,
                         "cia402": state, "homed": bool(sw & SW_HOMED),
                         f"position_{d.unit}": d.scaling.from_counts(counts),
                         "last_fault": fault})
        return rows
