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
from typing import ClassVar, Self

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
class _Direction:
    """What tells an SDO request from a response: the CAN function, the kinds and their commands
    (CiA 301 §7.2.4.3: ccs 1 / scs 2 carry expedited data, 0x40 / 0x60 carry none, 0x80 aborts)."""

    name: str  # "request" / "response"
    function: Function
    kinds: type[enum.Enum]
    data_kind: enum.Enum  # the kind that carries 1..4 data bytes
    data_command: int  # its command with n = 0 (0x23 / 0x43)
    bare_kind: enum.Enum  # the kind without data
    bare_command: int
    bare_name: str  # how a decode error names the bare kind
    abort_kind: enum.Enum

    def check(self, msg: _Sdo) -> None:
        check_node_id(msg.node_id)
        check_enum("kind", msg.kind, self.kinds)
        check_int("index", msg.index, U16)
        check_int("subindex", msg.subindex, U8)
        check_int("abort_code", msg.abort_code, U32)
        if msg.kind is self.data_kind:
            _check_expedited_data(msg.data)
        elif msg.data != b"":
            raise EncodeError(f"SDO {msg.kind.value} {self.name} carries no data")
        if msg.kind is not self.abort_kind and msg.abort_code:
            raise EncodeError("abort_code only in an abort")

    def encode(self, msg: _Sdo) -> tuple[int, bytes]:
        can_id = cob_id(self.function, msg.node_id)
        if msg.kind is self.data_kind:
            return can_id, _pack_expedited(self.data_command, msg.index, msg.subindex, msg.data)
        if msg.kind is self.bare_kind:
            return can_id, _HEADER.pack(self.bare_command, msg.index, msg.subindex) + bytes(4)
        return can_id, _ABORT.pack(0x80, msg.index, msg.subindex, msg.abort_code)

    def decode(self, can_id: int, data: bytes) -> tuple:
        """The constructor arguments after ``node_id`` of the message in ``data``."""
        function, node_id = parse_cob_id(can_id)
        if function is not self.function or node_id is None:
            raise DecodeError(f"CAN id 0x{can_id:03X} is not an SDO {self.name}")
        check_length(f"SDO {self.name}", data, 8)
        command = data[0]
        if command >> 5 == self.data_command >> 5 and command & 0x10 == 0:
            index, subindex, payload = _unpack_expedited(f"SDO {self.data_kind.value}", data)
            return node_id, self.data_kind, index, subindex, payload
        if command == self.bare_command:
            _, index, subindex = _HEADER.unpack_from(data)
            if any(data[4:]):
                raise DecodeError(f"SDO {self.bare_name}: reserved bytes not zero")
            return node_id, self.bare_kind, index, subindex
        if command == 0x80:
            _, index, subindex, code = _ABORT.unpack(data)
            return node_id, self.abort_kind, index, subindex, b"", code
        raise DecodeError(
            f"SDO {self.name} command 0x{command:02X} not supported by this codec")


_REQUEST = _Direction("request", Function.SDO_RX, SdoRequestKind, SdoRequestKind.DOWNLOAD, 0x23,
                      SdoRequestKind.UPLOAD, 0x40, "upload request", SdoRequestKind.ABORT)
_RESPONSE = _Direction("response", Function.SDO_TX, SdoResponseKind, SdoResponseKind.UPLOAD,
                       0x43, SdoResponseKind.DOWNLOAD_ACK, 0x60, "download response",
                       SdoResponseKind.ABORT)


@dataclass(frozen=True)
class _Sdo:
    """The fields, checks, encoding and decoding of both directions (``_direction`` says
    which; each direction narrows ``kind`` to its own enum)."""

    _direction: ClassVar[_Direction]

    node_id: int
    kind: enum.Enum
    index: int
    subindex: int
    data: bytes = b""  # the data kind only (DOWNLOAD / UPLOAD): 1..4 bytes, little endian
    abort_code: int = 0  # ABORT only

    def __post_init__(self) -> None:
        self._direction.check(self)

    def encode(self) -> tuple[int, bytes]:
        return self._direction.encode(self)

    @classmethod
    def decode(cls, can_id: int, data: bytes) -> Self:
        return cls(*cls._direction.decode(can_id, data))


@dataclass(frozen=True)
class SdoRequest(_Sdo):
    """An expedited SDO request from the host to drive ``node_id`` (data: DOWNLOAD only)."""

    _direction = _REQUEST
    kind: SdoRequestKind


@dataclass(frozen=True)
class SdoResponse(_Sdo):
    """An expedited SDO response from drive ``node_id`` to the host (data: UPLOAD only)."""

    _direction = _RESPONSE
    kind: SdoResponseKind
