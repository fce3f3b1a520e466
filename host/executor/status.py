"""``dockctl status``: what the drives report, learned without disturbing them.

By default the host only listens (docs/protocol.md §1): NMT state from the heartbeats, CiA 402
state, homed bit and position from TPDO1, mode and latched error from TPDO2, faults from EMCY.
It sends nothing at all — no host heartbeat (so no drive starts watching it), no SDO, no NMT —
so it can run beside a dock in another process. Drives in PRE-OPERATIONAL send no PDOs; for
them ``--query`` reads the same objects by SDO (still without a host heartbeat), and the
e-stop latch each drive keeps (0x2060): when and why the machine was e-stopped.

Both report the strain of the segment: the change of the support-point distance from the
forward kinematics of the eight positions.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
from dockctl.host.devices.axes import Axes
from dockctl.host.devices.drive import RemoteDrive
from dockctl.host.devices.latch import estop_latches, latch_line
from dockctl.host.planning.kinematics import forward
from dockctl.host.planning.mechanism import Mechanism
from dockctl.protocol.cia402 import SW_HOMED
from dockctl.protocol.emcy import EmcyCode, describe_emcy

#: How long a passive status listens: more than one TPDO2 keep-alive (100 ms) and three
#: heartbeat periods of the drives (100 ms).
LISTEN_S = 0.35


@dataclass(frozen=True)
class DriveStatus:
    """One drive as reported (None where the drive said nothing in the window)."""

    joint: str
    node_id: int
    nmt: str | None
    cia402: str | None
    homed: bool | None
    position: float | None
    unit: str
    last_fault: str | None
    source: str  # "pdo" (listened), "sdo" (--query) or "none"

    def to_json(self) -> dict:
        row = asdict(self)
        row[f"position_{self.unit}"] = row.pop("position")
        row.pop("unit")
        return row


@dataclass(frozen=True)
class StatusReport:
    """Every drive, the segment's strain and whether another master is on the bus."""

    drives: tuple[DriveStatus, ...]
    support_span_error_mm: float | None
    other_master: str | None
    #: the e-stop latch line (``--query`` reads 0x2060; None: nothing latched or not read)
    estop_latched: str | None = None

    def to_json(self) -> dict:
        return {"drives": [d.to_json() for d in self.drives],
                "support_span_error_mm": self.support_span_error_mm,
                "other_master": self.other_master, "estop_latched": self.estop_latched}


def _fault_name(code) -> str:
    return code.name if isinstance(code, EmcyCode) else describe_emcy(code)


def _listened(d: RemoteDrive) -> DriveStatus:
    fb = d.feedback
    sw = d.statusword
    return DriveStatus(
        joint=d.joint, node_id=d.node_id,
        nmt=d.nmt_state.name if d.nmt_state else None,
        cia402=d.state.value if d.state else None,
        homed=None if sw is None else bool(sw & SW_HOMED),
        position=None if fb is None else fb.position, unit=d.unit,
        last_fault=_fault_name(d.error_code) if sw is not None else None,
        source="pdo" if sw is not None else "none")


def _queried(d: RemoteDrive, row: dict) -> DriveStatus:
    return DriveStatus(
        joint=d.joint, node_id=d.node_id, nmt=row["nmt"], cia402=row["cia402"],
        homed=row["homed"], position=row[f"position_{d.unit}"], unit=d.unit,
        last_fault=row["last_fault"], source="sdo")


def status_report(axes: Axes, mech: Mechanism, query: bool = False,
                  listen_s: float = LISTEN_S) -> StatusReport:
    """Listen (and with ``query``, read by SDO), then report.

    Raises:
        BusError: no heartbeat from some drive (named) within the connect timeout.
    """
    started = time.monotonic()
    axes.wait_heartbeats()
    time.sleep(max(0.0, listen_s - (time.monotonic() - started)))
    latched = None
    if query:
        rows = axes.read_status()
        drives = tuple(_queried(d, r) for d, r in zip(axes.drives, rows, strict=True))
        latched = latch_line(estop_latches(axes))
    else:
        drives = tuple(_listened(d) for d in axes.drives)
    positions = [d.position for d in drives]
    span = None
    if all(p is not None and math.isfinite(p) for p in positions):
        span = float(forward(mech, np.asarray(positions, dtype=float)).span_error_mm)
    foreign = axes.link.foreign_master
    return StatusReport(drives, span, None if foreign is None else foreign.what, latched)
