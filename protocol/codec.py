"""Dispatch: ``decode(can_id, data) -> Message`` and ``encode(message) -> (can_id, bytes)``.

Covers every frame dockctl puts on or reads from the bus: NMT, SYNC, EMCY, heartbeat, the
PDOs of :mod:`dockctl.protocol.pdo` and expedited SDO (:mod:`dockctl.protocol.sdo`). TIME (0x100) is not used;
RPDO4/TPDO4 are disabled, so frames on their COB-IDs are a :class:`DecodeError`.
"""

from __future__ import annotations

from dockctl.protocol.cobid import Function, parse_cob_id
from dockctl.protocol.errors import DecodeError, EncodeError
from dockctl.protocol.frames import Emcy, Heartbeat, NmtCommand, Sync
from dockctl.protocol.pdo import (
    ControlPdo,
    DiagnosticsPdo,
    FeedbackPdo,
    SetpointPdo,
    StatusPdo,
    TargetPdo,
)
from dockctl.protocol.sdo import SdoRequest, SdoResponse

Message = (
    NmtCommand
    | Sync
    | Heartbeat
    | Emcy
    | ControlPdo
    | SetpointPdo
    | TargetPdo
    | FeedbackPdo
    | StatusPdo
    | DiagnosticsPdo
    | SdoRequest
    | SdoResponse
)

MESSAGE_TYPES: tuple[type, ...] = Message.__args__  # type: ignore[attr-defined]

_DECODERS = {
    Function.NMT: NmtCommand.decode,
    Function.SYNC: Sync.decode,
    Function.HEARTBEAT: Heartbeat.decode,
    Function.EMCY: Emcy.decode,
    Function.RPDO1: ControlPdo.decode,
    Function.RPDO2: SetpointPdo.decode,
    Function.RPDO3: TargetPdo.decode,
    Function.TPDO1: FeedbackPdo.decode,
    Function.TPDO2: StatusPdo.decode,
    Function.TPDO3: DiagnosticsPdo.decode,
    Function.SDO_RX: SdoRequest.decode,
    Function.SDO_TX: SdoResponse.decode,
}


def decode(can_id: int, data: bytes | bytearray) -> Message:
    """Decode one classical CAN frame (11-bit id, 0-8 bytes) of this protocol.

    Raises:
        DecodeError: unknown or unused CAN id, wrong length, reserved or out-of-range field.
    """
    if not isinstance(data, bytes | bytearray):
        raise DecodeError(f"frame data must be bytes, got {type(data).__name__}")
    if len(data) > 8:
        raise DecodeError(f"{len(data)} data bytes: classical CAN carries at most 8")
    function, _node = parse_cob_id(can_id)
    decoder = _DECODERS.get(function)
    if decoder is None:
        raise DecodeError(f"CAN id 0x{can_id:03X} ({function.name}) is not used by this protocol")
    return decoder(can_id, bytes(data))


def encode(message: Message) -> tuple[int, bytes]:
    """The (CAN id, data) of ``message``.

    Raises:
        EncodeError: not a message of this protocol.
    """
    if not isinstance(message, MESSAGE_TYPES):
        raise EncodeError(f"not a protocol message: {message!r}")
    return message.encode()
