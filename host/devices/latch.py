"""The e-stop latch the drives keep (0x2060) and the orderly end of a command (0x1016:01).

docs/protocol.md §11 and §3. SDO on the calling thread, like every SDO access of ``Axes``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import canopen
from dockctl.host.devices.axes import Axes
from dockctl.host.errors import BusError
from dockctl.protocol import objects as od
from dockctl.protocol.emcy import describe_emcy

logger = logging.getLogger(__name__)


def _error(drive, what: str, err: Exception) -> BusError:
    return BusError(f"{drive.joint} (node {drive.node_id}): SDO {what} failed: {err}")


@dataclass(frozen=True)
class EstopLatch:
    """What one drive keeps of the last e-stop in 0x2060 (docs/protocol.md §11).

    Attributes:
        joint: J1..J8.
        cause: EMCY code of the abort-connection event (0x9000 e-stop frame, 0x8130 host
            heartbeat lost); 0 = nothing latched.
        detail: the NMT command specifier of an e-stop frame.
        age_s: how long ago, by the drive's clock.
        prior_error: 0x603F when it came (a fault the drive had already latched), 0 = none.
    """

    joint: str
    cause: int
    detail: int
    age_s: float
    prior_error: int

    @property
    def latched(self) -> bool:
        return self.cause != 0

    def why(self) -> str:
        """The cause in words: which event, and the drive's own fault if it had one."""
        if self.cause == 0x9000:
            text = f"e-stop frame on the bus (NMT command 0x{self.detail:02X})"
        elif self.cause == 0x8130:
            text = "host heartbeat lost (a host ended without releasing the drives)"
        else:
            text = describe_emcy(self.cause)
        if self.prior_error:
            text += f"; {self.joint} had {describe_emcy(self.prior_error)}"
        return text


def estop_latches(axes: Axes) -> list[EstopLatch]:
    """0x2060 of every drive by SDO: the abort-connection event each one keeps.

    Raises:
        BusError: a drive did not answer (named).
    """
    axes.attach_nodes()
    out = []
    for d, node in zip(axes.drives, axes.nodes, strict=True):
        try:
            rec = node.sdo[od.ESTOP_LATCH]
            out.append(EstopLatch(
                d.joint, int(rec[od.ESTOP_LATCH_CAUSE].raw),
                int(rec[od.ESTOP_LATCH_DETAIL].raw),
                int(rec[od.ESTOP_LATCH_AGE_MS].raw) / 1000.0,
                int(rec[od.ESTOP_LATCH_PRIOR_ERROR].raw)))
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            raise _error(d, "e-stop latch read (0x2060)", err) from err
    return out

def latch_line(latches: list[EstopLatch]) -> str | None:
    """``E-STOP latched since 2026-12-22 12:17:40 UTC (10 s ago): <why> (on J1, …)``: when
    (UTC, by the drives' clocks: the oldest latch) and why; None when nothing is latched."""
    latched = [x for x in latches if x.latched]
    if not latched:
        return None
    first = max(latched, key=lambda x: x.age_s)
    when = datetime.now(UTC) - timedelta(seconds=first.age_s)
    joints = ", ".join(x.joint for x in latched)
    others = sorted({x.why() for x in latched} - {first.why()})
    return (f"E-STOP latched since {when:%Y-%m-%d %H:%M:%S} UTC ({first.age_s:.0f} s ago): "
            f"{first.why()}" + (f"; also {'; '.join(others)}" if others else "")
            + f" (on {joints})")


def clear_estop_latches(axes: Axes) -> None:
    """0x2060:01 = 0 on every drive (only ``dockctl reset`` calls this)."""
    for d, node in zip(axes.drives, axes.nodes, strict=True):
        try:
            node.sdo[od.ESTOP_LATCH][od.ESTOP_LATCH_CAUSE].raw = 0
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            raise _error(d, "e-stop latch clear (0x2060:01)", err) from err

def stop_watching_host(axes: Axes) -> list[str]:
    """0x1016:01 = 0 on every live drive: a command that ends in order tells the drives it
    is leaving, so they latch no HOST_HEARTBEAT_LOST when its heartbeat stops (the next
    command writes 0x1016:01 again at connect). Returns the joints that did not take it."""
    failed = []
    for d, node in zip(axes.drives, axes.nodes, strict=True):
        if not axes.alive(d):
            failed.append(d.joint)
            continue
        try:
            node.sdo[od.CONSUMER_HEARTBEAT_TIME][1].raw = 0
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            logger.warning("%s: 0x1016:01 = 0 at the end: %s", d.joint, err)
            failed.append(d.joint)
    return failed
