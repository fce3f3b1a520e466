"""Expedited SDO frames (CiA 301 §7.2.4.3), byte-exact, for objects of up to 4 bytes.

Client (host) -> server (drive) on 0x600 + node, server -> client on 0x580 + node, always
8 bytes: ``command byte, u16 index, u8 subindex, 4 data bytes``. Unused data bytes are 0 (both
python-canopen and this codec send zeros; the decoder rejects anything else). Segmented and
block transfers are outside this codec (DecodeError); python-canopen's ``SdoClient`` /
``SdoServer`` handle those where needed (strings in 0x1008..0x100A).
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

from dockctl.protocol._fields import U8, U16, U32, check_enum, check_int, check_length
from dockctl.protocol.cobid import Function, check_node_id, cob_id, parse_cob_id
from dockctl.protocol.errors import DecodeError, EncodeError

_HEADER = struct.Struct("<BHB")
_ABORT = struct.Struct("<BHBI")


class SdoRequestKind(enum.Enum):
    """What the client asks."""

    DOWNLOAD = "download"  # write, expedited: command 0x23/0x27/0x2B/0x2F
    UPLOAD = "upload"  # read: command 0x40
    ABORT = "abort"  # command 0x80


class SdoResponseKind(enum.Enum):
    """What the server answers."""

    DOWNLOAD_ACK = "download ack"  # command 0x60
    UPLOAD = "upload"  # expedited data: command 0x43/0x47/0x4B/0x4F
    ABORT = "abort"  # command 0x80


class SdoAbortCode(enum.Enum):
    """Abort codes this drive sends (CiA 301 table 22)."""

    TOGGLE_BIT = 0x0503_0000
    TIMEOUT = 0x0504_0000
    UNKNOWN_COMMAND = 0x0504_0001
    UNSUPPORTED_ACCESS = 0x0601_0000
    WRITE_ONLY = 0x0601_0001
    READ_ONLY = 0x0601_0002
    NO_OBJECT = 0x0602_0000
    LENGTH_MISMATCH = 0x0607_0010
    NO_SUBINDEX = 0x0609_0011
    VALUE_RANGE = 0x0609_0030
    GENERAL = 0x0800_0000
    DEVICE_STATE = 0x0800_0022  # e.g. writing a PDO mapping while the PDO is valid


def _check_expedited_data(data: object) -> bytes:
    if not isinstance(data, bytes) or not 1 <= len(data) <= 4:
        raise EncodeError(f"expedited SDO data must be 1..4 bytes, got {data!r}")
    return data


def _pack_expedited(command: int, index: int, subindex: int, data: bytes) -> bytes:
    command |= (4 - len(data)) << 2
    return _HEADER.pack(command, index, subindex) + data + bytes(4 - len(data))


def _unpack_expedited(what: str, data: bytes) -> tuple[int, int, bytes]:
    command, index, subindex = _HEADER.unpack_from(data)
    if command & 0x03 != 0x03:
        raise DecodeError(f"{what}: command 0x{command:02X} is not expedited with size")
    size = 4 - ((command >> 2) & 0x03)
    payload, padding = data[4 : 4 + size], data[4 + size :]
    if any(padding):
        raise DecodeError(f"{what}: unused data bytes not zero")
    return index, subindex, payload


@dataclass(frozen=True)
class SdoRequest:
    """An expedited SDO request from the host to drive ``node_id``."""

    node_id: int
    kind: SdoRequestKind
    index: int
    subindex: int
    data: bytes = b""  # DOWNLOAD only: 1..4 bytes, little endian value
    abort_code: int = 0  # ABORT only

    def __post_init__(self) -> None:
        check_node_id(self.node_id)
        check_enum("kind", self.kind, SdoRequestKind)
        check_int("index", self.index, U16)
        check_int("subindex", self.subindex, U8)
        check_int("abort_code", self.abort_code, U32)
        if self.kind is SdoRequestKind.DOWNLOAD:
            _check_expedited_data(self.data)
        elif self.data != b"":
            raise EncodeError(f"SDO {self.kind.value} request carries no data")
        if self.kind is not SdoRequestKind.ABORT and self.abort_code:
            raise EncodeError("abort_code only in an abort")

    def encode(self) -> tuple[int, bytes]:
        can_id = cob_id(Function.SDO_RX, self.node_id)
        if self.kind is SdoRequestKind.DOWNLOAD:
            return can_id, _pack_expedited(0x23, self.index, self.subindex, self.data)
        if self.kind is SdoRequestKind.UPLOAD:
            return can_id, _HEADER.pack(0x40, self.index, self.subindex) + bytes(4)
        return can_id, _ABORT.pack(0x80, self.index, self.subindex, self.abort_code)

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> SdoRequest:
        function, node_id = parse_cob_id(can_id)
        if function is not Function.SDO_RX or node_id is None:
            raise DecodeError(f"CAN id 0x{can_id:03X} is not an SDO request")
        check_length("SDO request", data, 8)
        command = data[0]
        ccs = command >> 5
        if ccs == 1 and command & 0x10 == 0:
            index, subindex, payload = _unpack_expedited("SDO download", data)
            return cls(node_id, SdoRequestKind.DOWNLOAD, index, subindex, payload)
        if command == 0x40:
            _, index, subindex = _HEADER.unpack_from(data)
            if any(data[4:]):
                raise DecodeError("SDO upload request: reserved bytes not zero")
            return cls(node_id, SdoRequestKind.UPLOAD, index, subindex)
        if command == 0x80:
            _, index, subindex, code = _ABORT.unpack(data)
            return cls(node_id, SdoRequestKind.ABORT, index, subindex, b"", code)
        raise DecodeError(f"SDO request command 0x{command:02X} not supported by this codec")


@dataclass(frozen=True)
class SdoResponse:
    """An expedited SDO response from drive ``node_id`` to the host."""

    node_id: int
    kind: SdoResponseKind
    index: int
    subindex: int
    data: bytes = b""  # UPLOAD only: 1..4 bytes
    abort_code: int = 0  # ABORT only

    def __post_init__(self) -> None:
        check_node_id(self.node_id)
        check_enum("kind", self.kind, SdoResponseKind)
        check_int("index", self.index, U16)
        check_int("subindex", self.subindex, U8)
        check_int("abort_code", self.abort_code, U32)
        if self.kind is SdoResponseKind.UPLOAD:
            _check_expedited_data(self.data)
        elif self.data != b"":
            raise EncodeError(f"SDO {self.kind.value} response carries no data")
        if self.kind is not SdoResponseKind.ABORT and self.abort_code:
            raise EncodeError("abort_code only in an abort")

    def encode(self) -> tuple[int, bytes]:
        can_id = cob_id(Function.SDO_TX, self.node_id)
        if self.kind is SdoResponseKind.UPLOAD:
            return can_id, _pack_expedited(0x43, self.index, self.subindex, self.data)
        if self.kind is SdoResponseKind.DOWNLOAD_ACK:
            return can_id, _HEADER.pack(0x60, self.index, self.subindex) + bytes(4)
        return can_id, _ABORT.pack(0x80, self.index, self.subindex, self.abort_code)

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> SdoResponse:
        function, node_id = parse_cob_id(can_id)
        if function is not Function.SDO_TX or node_id is None:
            raise DecodeError(f"CAN id 0x{can_id:03X} is not an SDO response")
        check_length("SDO response", data, 8)
        command = data[0]
        scs = command >> 5
        if scs == 2 and command & 0x10 == 0:
            index, subindex, payload = _unpack_expedited("SDO upload", data)
            return cls(node_id, SdoResponseKind.UPLOAD, index, subindex, payload)
        if command == 0x60:
            _, index, subindex = _HEADER.unpack_from(data)
            if any(data[4:]):
                raise DecodeError("SDO download response: reserved bytes not zero")
            return cls(node_id, SdoResponseKind.DOWNLOAD_ACK, index, subindex)
        if command == 0x80:
            _, index, subindex, code = _ABORT.unpack(data)
            return cls(node_id, SdoResponseKind.ABORT, index, subindex, b"", code)
        raise DecodeError(f"SDO response command 0x{command:02X} not supported by this codec")
