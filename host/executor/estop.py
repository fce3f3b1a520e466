"""``dockctl estop``: the operator's e-stop, embedded or onto a shared bus from any terminal.

Embedded, the host owns the drives: it trips the safety chain and watches the stop in feedback
(what each joint did, held or released). On a shared bus another host may own the drives, so
this one only sends ``000#8000`` and listens, on frame timestamps, for the acknowledgements:
EMCY 0x9000 (decoded by :mod:`dockctl.protocol.emcy`) and, from a drive whose power stage was
off and so sends no EMCY, a PRE-OPERATIONAL heartbeat (docs/protocol.md §11). No drive heard is
a bus error (exit 4).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from dockctl.host.errors import BusError
from dockctl.host.executor.config import load_machine_config
from dockctl.host.executor.hold import HoldVerdict, hold_summary
from dockctl.host.executor.session import Session
from dockctl.host.planning import load_mechanism
from dockctl.host.transport.bus import BusConfig, open_bus
from dockctl.host.transport.bus_clock import wall_time_s
from dockctl.host.transport.link import CanLink
from dockctl.protocol import emcy
from dockctl.protocol.errors import DecodeError
from dockctl.protocol.frames import ESTOP, Heartbeat, NmtState

#: how long ``estop`` listens for the drives' acknowledgements (EMCY, heartbeat period 0.1 s)
ESTOP_ACK_WINDOW_S = 0.3


@dataclass(frozen=True)
class EstopResult:
    """What the e-stop did.

    Attributes:
        bus: "embedded" or the shared bus described.
        latency_ms: the first acknowledgement (shared) or the stop reaction (embedded), ms.
        acknowledged_nodes: shared bus: the nodes that answered (EMCY 0x9000 or heartbeat).
        verdicts: embedded: what each joint did after the stop, from feedback.
    """

    bus: str
    latency_ms: float | None
    acknowledged_nodes: tuple[int, ...] | None = None
    verdicts: tuple[HoldVerdict, ...] = ()

    def to_json(self) -> dict:
        out: dict = {"sent": True}
        if self.acknowledged_nodes is None:
            out.update(latency_ms=self.latency_ms, bus=self.bus,
                       joints={v.joint: v.to_json() for v in self.verdicts},
                       after_stop=hold_summary(self.verdicts))
        else:
            out.update(acknowledged_nodes=list(self.acknowledged_nodes), bus=self.bus,
                       latency_ms=self.latency_ms)
        return out


def operator_estop(bus: BusConfig, alarm: Callable[[str], None]) -> EstopResult:
    """Send the e-stop; on a shared bus, which drives acknowledged it.

    Raises:
        BusError: on a shared bus, no drive acknowledged within :data:`ESTOP_ACK_WINDOW_S`.
    """
    if bus.embedded:
        with Session(bus, load_machine_config(), load_mechanism(), None) as s:
            s.alarm = alarm
            s.connect(check_latch=False)
            s.safety.trip("operator e-stop (dockctl estop)")
            latency = s.estop_reaction()
            verdicts = tuple(s.stop_verdicts)
        return EstopResult("embedded", latency * 1000, verdicts=verdicts)
    acks, stopped = estop_on_shared_bus(bus)
    nodes = tuple(sorted(set(acks) | stopped))
    if not nodes:
        raise BusError(f"E-STOP sent on {bus.describe()}, but no drive acknowledged it "
                       f"within {ESTOP_ACK_WINDOW_S:g} s (no EMCY 0x9000, no "
                       "PRE-OPERATIONAL heartbeat): check the bus and the drives")
    return EstopResult(bus.describe(), max(acks.values()) * 1000 if acks else None, nodes)


def estop_on_shared_bus(bus: BusConfig, window_s: float = ESTOP_ACK_WINDOW_S
                        ) -> tuple[dict[int, float], set[int]]:
    """Send ``000#8000`` and listen: the nodes that answered with EMCY 0x9000 (s after the
    frame, by frame timestamps) and those whose next heartbeat said PRE-OPERATIONAL (a drive
    whose power stage was off sends no EMCY, docs/protocol.md §11)."""
    link = CanLink(open_bus(bus))
    acks: dict[int, float] = {}
    stopped: set[int] = set()
    sent_s = wall_time_s()

    def on_emcy(can_id, data, frame_s):
        try:
            report = emcy.decode(can_id, bytes(data))
        except DecodeError:
            return
        if report.code is emcy.EmcyCode.NETWORK_ESTOP and frame_s >= sent_s:
            acks.setdefault(report.node_id, max(0.0, frame_s - sent_s))

    def on_heartbeat(can_id, data, frame_s):
        try:
            beat = Heartbeat.decode(can_id, bytes(data))
        except DecodeError:
            return
        if beat.state is NmtState.PRE_OPERATIONAL and frame_s >= sent_s:
            stopped.add(beat.node_id)
    try:
        for n in range(1, 128):
            link.subscribe(0x80 + n, on_emcy)
            link.subscribe(0x700 + n, on_heartbeat)
        sent_s = wall_time_s()
        link.send_message(*ESTOP.encode())
        time.sleep(window_s)
    finally:
        link.close()
    return acks, stopped
