"""A manual-clock rig: eight virtual drives and the test's own raw python-can end of the bus."""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import can

from dockctl.protocol import decode
from dockctl.protocol.cia402 import OpMode
from dockctl.protocol.frames import NmtCommand, NmtCommandSpecifier
from dockctl.protocol.pdo import ControlPdo
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind, SdoResponse, SdoResponseKind
from dockctl.virtual_axes.drive_config import config_from_dict
from dockctl.virtual_axes.drive_set import DriveSet

FORMATS = {1: "<B", 2: "<H", 4: "<I"}


@dataclass
class Rig:
    """Eight drives on a manual clock and the test's own end of the same virtual bus."""

    drives: DriveSet
    bus: can.BusABC
    received: list[tuple[int, bytes]] = field(default_factory=list)

    def send(self, can_id: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))

    def send_message(self, message) -> None:
        self.send(*message.encode())

    def step(self, ticks: int = 1) -> None:
        self.drives.step(ticks)
        self.collect()

    def collect(self) -> list[tuple[int, bytes]]:
        new = []
        while (msg := self.bus.recv(0.0)) is not None:
            new.append((msg.arbitration_id, bytes(msg.data)))
        self.received.extend(new)
        return new

    def take(self, can_id: int | None = None) -> list[tuple[int, bytes]]:
        """Received frames (optionally of one CAN id) since the last take; clears them."""
        self.collect()
        got = [f for f in self.received if can_id is None or f[0] == can_id]
        self.received = [f for f in self.received if not (can_id is None or f[0] == can_id)]
        return got

    def nmt(self, command: NmtCommandSpecifier, node_id: int = 0) -> None:
        self.send_message(NmtCommand(command, node_id))
        self.step(1)

    def sdo_write(
        self,
        node_id: int,
        index: int,
        subindex: int,
        value: int,
        size: int = 4,
        signed: bool = False,
    ) -> SdoResponse:
        fmt = FORMATS[size].lower() if signed else FORMATS[size]
        request = SdoRequest(
            node_id, SdoRequestKind.DOWNLOAD, index, subindex, struct.pack(fmt, value)
        )
        return self._sdo(request)

    def sdo_read(self, node_id: int, index: int, subindex: int = 0, signed: bool = False) -> int:
        response = self._sdo(SdoRequest(node_id, SdoRequestKind.UPLOAD, index, subindex))
        assert response.kind is SdoResponseKind.UPLOAD, response
        fmt = FORMATS[len(response.data)]
        return struct.unpack(fmt.lower() if signed else fmt, response.data)[0]

    def _sdo(self, request: SdoRequest) -> SdoResponse:
        self.take(0x580 + request.node_id)
        self.send_message(request)
        self.step(1)
        frames = self.take(0x580 + request.node_id)
        assert len(frames) == 1, frames
        return SdoResponse.decode(*frames[0])

    def control(self, node_id: int, controlword: int, mode: OpMode) -> None:
        self.send_message(ControlPdo(node_id, controlword, mode))
        self.step(1)

    def enable(self, node_id: int, mode: OpMode) -> None:
        """NMT start, then shutdown / switch on / enable operation through RPDO1."""
        self.nmt(NmtCommandSpecifier.START, node_id)
        for word in (0x06, 0x07, 0x0F):
            self.control(node_id, word, mode)

    def decoded(self, can_id: int):
        return [decode(i, d) for i, d in self.take(can_id)]


def make_rig(channel: str, config: dict | None = None) -> Rig:
    drives = DriveSet(
        {"interface": "virtual", "channel": channel},
        clock="manual",
        config=config_from_dict(config),
    )
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    drives.start()
    return Rig(drives, bus)
