"""Conformance harness: the host's end of the bus for the rule tests (test_spec_*.py), and
``make_node`` for the stock-master tests.

Byte-level: the tests speak raw frames through ``protocol``'s codecs on a python-can
``virtual`` bus and advance the drives' manual clock tick by tick, so every timing rule (slots,
due times, TPDO1 cadence, heartbeat timeout) is checked exactly. Every frame a drive sends must
decode with the strict codec. The ``wire`` fixture is in conftest.py.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import can
import canopen
from canopen.profiles.p402 import BaseNode402

from dockctl import protocol as p
from dockctl.protocol import EDS_PATH, cia402
from dockctl.protocol import objects as od
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind, SdoResponse, SdoResponseKind
from dockctl.virtual_axes.drive_set import DriveSet

NODE = 1
IP = p.OpMode.INTERPOLATED_POSITION
TICKS_PER_SLOT = 10  # 1 kHz drive tick, 10 ms period (defaults)


@dataclass
class Wire:
    """The host's end: send messages, advance the drive clock, collect decoded frames."""

    bus: can.BusABC
    drives: DriveSet
    received: list[tuple[int, p.Message]] = field(default_factory=list)
    ticks: int = 0

    def send(self, message: p.Message) -> None:
        can_id, data = p.encode(message)
        self.bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))

    def step(self, ticks: int = 1) -> list[p.Message]:
        """Advance ``ticks`` drive ticks; the frames the drives sent meanwhile, decoded."""
        out = []
        for _ in range(ticks):
            self.drives.step(1)
            self.ticks += 1
            while (msg := self.bus.recv(0.0)) is not None:
                decoded = p.decode(msg.arbitration_id, bytes(msg.data))  # strict
                self.received.append((self.ticks, decoded))
                out.append(decoded)
        return out

    def sdo(self, request: SdoRequest) -> SdoResponse:
        self.send(request)
        for _ in range(20):
            for message in self.step():
                if isinstance(message, SdoResponse) and message.node_id == request.node_id:
                    return message
        raise AssertionError(f"no SDO response to {request}")

    def write(self, index: int, sub: int, value: int, size: int, node: int = NODE) -> None:
        data = value.to_bytes(size, "little", signed=value < 0)
        answer = self.sdo(SdoRequest(node, SdoRequestKind.DOWNLOAD, index, sub, data))
        assert answer.kind is SdoResponseKind.DOWNLOAD_ACK, answer

    def read(self, index: int, sub: int = 0, signed: bool = False, node: int = NODE) -> int:
        answer = self.sdo(SdoRequest(node, SdoRequestKind.UPLOAD, index, sub))
        assert answer.kind is SdoResponseKind.UPLOAD, answer
        return int.from_bytes(answer.data, "little", signed=signed)

    def of(self, kind: type, node: int = NODE, since: int = 0) -> list:
        return [
            m
            for t, m in self.received
            if t > since and isinstance(m, kind) and getattr(m, "node_id", node) == node
        ]

    def last_statusword(self, node: int = NODE) -> int:
        frames = [
            m
            for _, m in self.received
            if isinstance(m, p.FeedbackPdo | p.StatusPdo) and m.node_id == node
        ]
        return frames[-1].statusword


def control(wire: Wire, controlword: int, mode: p.OpMode = IP) -> None:
    wire.send(p.ControlPdo(NODE, controlword, mode))
    wire.step()


def enable(wire: Wire, mode: p.OpMode = IP) -> None:
    wire.send(p.NmtCommand(p.NmtCommandSpecifier.START, 0))
    wire.step()
    for command in (p.Command.SHUTDOWN, p.Command.SWITCH_ON, p.Command.ENABLE_OPERATION):
        control(wire, command.value, mode)
    assert p.state_from_statusword(wire.last_statusword()) is p.State.OPERATION_ENABLED
    wire.step(TICKS_PER_SLOT)  # one TPDO1 period: the feedback of the enabled drive


def hold_after_stop(wire: Wire, node: int = NODE) -> None:
    """0x605A = 6: quick stop (and e-stop) end in QUICK STOP ACTIVE, holding (the host writes
    this for the lifts; the power-up default 2 ends in SWITCH ON DISABLED)."""
    wire.write(od.QUICK_STOP_OPTION_CODE, 0, 6, 2, node=node)


def position(wire: Wire) -> int:
    return wire.of(p.FeedbackPdo)[-1].position_counts


def start_stream(wire: Wire, slots: list[int]) -> None:
    for slot, counts in enumerate(slots):
        wire.send(p.SetpointPdo(NODE, counts, slot))
    control(wire, 0x001F)
    wire.send(p.Sync(1))


def emcys(wire: Wire, code: p.EmcyCode) -> list[p.Emcy]:
    return [m for m in wire.of(p.Emcy) if m.code is code]


def make_node(network: canopen.Network, node_id: int) -> BaseNode402:
    """A BaseNode402 from the shipped EDS, NMT state learnt from its heartbeat."""
    node = BaseNode402(node_id, str(EDS_PATH))
    network.add_node(node)
    node.nmt.wait_for_heartbeat(timeout=1.0)  # setup_402_state_machine asserts on NMT state
    return node


def wait_for(
    predicate: Callable[[], object], timeout_s: float, what: str, node: BaseNode402 | None = None
) -> None:
    """Poll ``predicate`` every 2 ms; AssertionError naming ``what`` (and the node's statusword
    and EMCY log) after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            state = ""
            if node is not None:
                codes = [hex(e.code) for e in node.emcy.log]
                state = f"; statusword 0x{node.statusword:04X}, EMCY {codes}"
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}{state}")
        time.sleep(0.002)


def stream(
    node: BaseNode402,
    network: canopen.Network,
    plan: list[int],
    period_s: float = 0.010,
    lookahead: int = 100,
) -> dict[int, int]:
    """Stream ``plan`` (counts, one per slot, END on the last) through the stock RPDO2 map of a
    node enabled in mode 7: pre-fill, arm, start SYNC, keep ``lookahead`` slots ahead, wait for
    END. Returns the fed-back position per slot (TPDO1 counter -> position, while ip active)."""
    fed_back: dict[int, int] = {}

    def on_feedback(pdo_map) -> None:
        if pdo_map[od.STATUSWORD].raw & cia402.SW_IP_MODE_ACTIVE:
            fed_back[pdo_map[od.DRIVE_PERIOD_COUNTER].raw] = pdo_map[od.POSITION_ACTUAL_VALUE].raw

    node.tpdo[1].add_callback(on_feedback)
    rpdo2 = node.rpdo[2]

    def send(slot: int) -> None:
        rpdo2[0].raw = plan[slot]
        rpdo2[1].raw = slot & 0xFFFF
        rpdo2[2].raw = int(p.SetpointFlags.END) if slot == len(plan) - 1 else 0
        rpdo2.transmit()

    for slot in range(min(lookahead, len(plan))):
        send(slot)
    node.controlword = 0x000F | cia402.CW_IP_ENABLE  # arm
    wait_for(lambda: node.statusword & cia402.SW_IP_MODE_ACTIVE, 0.5, "ip mode active", node)
    network.sync.transmit(1)  # the start SYNC
    t0 = time.monotonic()
    for slot in range(lookahead, len(plan)):
        delay = t0 + (slot - lookahead) * period_s - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        send(slot)
    wait_for(
        lambda: (
            node.statusword & cia402.SW_TARGET_REACHED
            and not node.statusword & cia402.SW_IP_MODE_ACTIVE
        ),
        2.0 + len(plan) * period_s,
        "END applied",
        node,
    )
    node.tpdo[1].callbacks.remove(on_feedback)
    return {c: pos for c, pos in fed_back.items() if c < len(plan)}
