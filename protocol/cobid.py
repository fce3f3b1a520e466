"""COB-IDs of the CANopen predefined connection set (CiA 301 §7.3.5) as used by dockctl.

Classical CAN 2.0A (11-bit identifiers), 8 data bytes at most, 1 Mbit/s nominal. A COB-ID is
``function code << 7 | node id``; node ids are 1–127. Joints J1–J8 are nodes 1–8 by default
(:data:`DEFAULT_JOINT_NODE_IDS`, configurable). The host (NMT master, SYNC producer) produces its
own heartbeat as node :data:`HOST_NODE_ID`; every drive consumes it through object 0x1016.
"""

from __future__ import annotations

import enum

from dockctl.protocol.errors import DecodeError, EncodeError
from dockctl.protocol.joints import JOINTS

NODE_ID_MIN = 1
NODE_ID_MAX = 127

#: Node id of the host's heartbeat (COB-ID 0x77F), watched by every drive via 0x1016:01.
HOST_NODE_ID = 0x7F

#: Node ids of J1..J8 in joint order (default; a configuration may change them), from the
#: joint table (protocol.joints).
DEFAULT_JOINT_NODE_IDS: tuple[int, ...] = tuple(j.node_id for j in JOINTS)

NMT_COB_ID = 0x000
SYNC_COB_ID = 0x080
TIME_COB_ID = 0x100


class Function(enum.Enum):
    """Function codes of the predefined connection set (the COB-ID bases are in ``cob_id``)."""

    NMT = enum.auto()
    SYNC = enum.auto()
    EMCY = enum.auto()
    TIME = enum.auto()
    TPDO1 = enum.auto()
    RPDO1 = enum.auto()
    TPDO2 = enum.auto()
    RPDO2 = enum.auto()
    TPDO3 = enum.auto()
    RPDO3 = enum.auto()
    TPDO4 = enum.auto()
    RPDO4 = enum.auto()
    SDO_TX = enum.auto()  # server (drive) -> client (host)
    SDO_RX = enum.auto()  # client (host) -> server (drive)
    HEARTBEAT = enum.auto()  # also the NMT boot-up message (state byte 0x00)


_BROADCAST: dict[Function, int] = {
    Function.NMT: NMT_COB_ID,
    Function.SYNC: SYNC_COB_ID,
    Function.TIME: TIME_COB_ID,
}
_PER_NODE_BASE: dict[Function, int] = {
    Function.EMCY: 0x080,
    Function.TPDO1: 0x180,
    Function.RPDO1: 0x200,
    Function.TPDO2: 0x280,
    Function.RPDO2: 0x300,
    Function.TPDO3: 0x380,
    Function.RPDO3: 0x400,
    Function.TPDO4: 0x480,
    Function.RPDO4: 0x500,
    Function.SDO_TX: 0x580,
    Function.SDO_RX: 0x600,
    Function.HEARTBEAT: 0x700,
}
_BASE_TO_FUNCTION = {base: fn for fn, base in _PER_NODE_BASE.items()}


def check_node_id(node_id: int) -> int:
    """Return ``node_id`` if it is a valid CANopen node id (1–127).

    Raises:
        EncodeError: not an int or outside 1–127.
    """
    if isinstance(node_id, bool) or not isinstance(node_id, int):
        raise EncodeError(f"node id must be an int, got {node_id!r}")
    if not NODE_ID_MIN <= node_id <= NODE_ID_MAX:
        raise EncodeError(f"node id {node_id} outside {NODE_ID_MIN}..{NODE_ID_MAX}")
    return node_id


def cob_id(function: Function, node_id: int | None = None) -> int:
    """The 11-bit COB-ID of ``function`` for ``node_id``.

    Args:
        function: a :class:`Function`. NMT, SYNC and TIME take no node id.
        node_id: 1–127 for the per-node functions.

    Raises:
        EncodeError: a node id given to a broadcast function, missing or out of range.
    """
    if function in _BROADCAST:
        if node_id is not None:
            raise EncodeError(f"{function.name} is a broadcast object: no node id")
        return _BROADCAST[function]
    if node_id is None:
        raise EncodeError(f"{function.name} needs a node id")
    return _PER_NODE_BASE[function] + check_node_id(node_id)


def parse_cob_id(can_id: int) -> tuple[Function, int | None]:
    """Split an 11-bit CAN id into (function, node id); node id is None for NMT/SYNC/TIME.

    Raises:
        DecodeError: not an 11-bit id, or an id outside the predefined connection set.
    """
    if isinstance(can_id, bool) or not isinstance(can_id, int) or not 0 <= can_id <= 0x7FF:
        raise DecodeError(f"CAN id {can_id!r} is not an 11-bit identifier")
    if can_id == NMT_COB_ID:
        return Function.NMT, None
    if can_id == SYNC_COB_ID:
        return Function.SYNC, None
    if can_id == TIME_COB_ID:
        return Function.TIME, None
    node_id = can_id & 0x7F
    base = can_id & 0x780
    function = _BASE_TO_FUNCTION.get(base)
    if function is None or node_id == 0:
        raise DecodeError(f"CAN id 0x{can_id:03X} is not in the predefined connection set")
    return function, node_id
