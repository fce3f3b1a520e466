"""The drive's object dictionary values and its PDOs compiled from the mapping objects.

python-canopen's ``LocalNode`` serves SDO from its object dictionary but neither copies RPDO
data into it nor builds TPDOs from it (docs/testing.md). Here every object value lives in one
dict, ``ObjectStore.values[(index, subindex)]``; the SDO server reads and writes it
through callbacks, and each PDO is compiled from its communication and mapping parameters
(0x1400/0x1600, 0x1800/0x1A00) into a precompiled ``struct.Struct`` and the tuple of keys it
carries, so a PDO costs one ``pack``/``unpack`` per frame.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import canopen
from canopen import objectdictionary as odlib
from canopen.objectdictionary import datatypes as dt

from dockctl.protocol import objects as od
from dockctl.protocol.eds import EDS_PATH

Key = tuple[int, int]

_STRUCT_CODES = {
    dt.BOOLEAN: "?",
    dt.INTEGER8: "b",
    dt.INTEGER16: "h",
    dt.INTEGER32: "i",
    dt.UNSIGNED8: "B",
    dt.UNSIGNED16: "H",
    dt.UNSIGNED32: "I",
    dt.REAL32: "f",
    dt.INTEGER64: "q",
    dt.UNSIGNED64: "Q",
    dt.REAL64: "d",
}

#: SDO abort codes (CiA 301 table 22) used by the drive
ABORT_CANNOT_MAP = 0x06040041
ABORT_PDO_TOO_LONG = 0x06040042
ABORT_VALUE_TOO_HIGH = 0x06090031
ABORT_VALUE_TOO_LOW = 0x06090032
ABORT_INVALID_VALUE = 0x06090030
ABORT_WRONG_STATE = 0x08000022


def int_value(values: dict[Key, object], key: Key, default: int = 0) -> int:
    """The integer an object holds in ``ObjectStore.values`` (``default`` when unset)."""
    value = values.get(key, default)
    return int(value) if value is not None else default


def load_object_dictionary(node_id: int, path: Path = EDS_PATH) -> odlib.ObjectDictionary:
    """Parse the drive's EDS for one node (``$NODEID`` resolved)."""
    return canopen.import_od(str(path), node_id)


def variables(object_dictionary: odlib.ObjectDictionary):
    """Every ``ODVariable`` of the dictionary with its (index, subindex)."""
    for obj in object_dictionary.values():
        if isinstance(obj, odlib.ODVariable):
            yield (obj.index, 0), obj
        else:
            for sub in obj.subindices.values():
                yield (obj.index, sub.subindex), sub


def default_value(var: odlib.ODVariable) -> int | float | str | bytes:
    """The power-on value of a variable (EDS ParameterValue, else DefaultValue, else 0)."""
    value = var.value if var.value is not None else var.default
    if value is None:
        if var.data_type in dt.NUMBER_TYPES:
            return 0
        return b"" if var.data_type in (dt.OCTET_STRING, dt.DOMAIN) else ""
    return value


class ObjectStore:
    """All object values of one drive, keyed ``(index, subindex)``.

    Args:
        object_dictionary: the parsed EDS.
        node_id: the drive's node ID (for ``$NODEID`` defaults).
    """

    def __init__(self, object_dictionary: odlib.ObjectDictionary, node_id: int) -> None:
        self.object_dictionary = object_dictionary
        self.node_id = node_id
        self.vars: dict[Key, odlib.ODVariable] = dict(variables(object_dictionary))
        self.values: dict[Key, object] = {}
        self.reset(0x0000, 0xFFFF)

    def reset(self, low: int, high: int) -> None:
        """Load the EDS defaults of every object with ``low <= index <= high``."""
        for key, var in self.vars.items():
            if low <= key[0] <= high:
                self.values[key] = default_value(var)

    def get(self, index: int, subindex: int = 0):
        return self.values[(index, subindex)]


@dataclass
class CompiledPdo:
    """One PDO ready for the tick.

    Attributes:
        number: 1–4.
        cob_id: the 11-bit COB-ID (without flag bits).
        valid: bit 31 of the COB-ID clear and at least one object mapped.
        transmission_type: 0x14xx/0x18xx sub 2.
        event_timer_ms: 0x18xx sub 5 (TPDO only).
        inhibit_100us: 0x18xx sub 3 (TPDO only).
        keys: the mapped (index, subindex) in order.
        codec: ``struct.Struct`` of the frame.
        getter: ``itemgetter`` of ``keys`` on the value dict (TPDO packing).
        process_values: carries a continuously changing value (timer-driven only).
        live_keys: the mapped keys that are live objects (read from the drive's state).
        live_items: ``(key, getter)`` of each live key, for the tick.
        read_live, read_other: read what the PDO's bytes depend on (its live values from the
            drive, its other values from the object values), for send-on-change.
        checked, checked_sent: what ``read_*`` gave at the last send-on-change check, and the
            bytes last sent then (the check is skipped while both are unchanged).
    """

    number: int
    cob_id: int
    valid: bool
    transmission_type: int
    event_timer_ms: int
    inhibit_100us: int
    keys: tuple[Key, ...]
    codec: struct.Struct
    getter: Callable
    process_values: bool = False
    live_keys: tuple[Key, ...] = ()
    live_items: tuple[tuple[Key, Callable], ...] = ()
    read_live: Callable | None = None
    read_other: Callable | None = None
    checked: object = None
    checked_sent: bytes | None = None

    def pack(self, values: dict) -> bytes:
        got = self.getter(values)
        if len(self.keys) == 1:
            return self.codec.pack(got)
        return self.codec.pack(*got)


def compile_pdo(store: ObjectStore, comm_index: int, map_index: int, number: int) -> CompiledPdo:
    """Build a ``CompiledPdo`` from the current communication and mapping values.

    Raises:
        ValueError: a mapping entry names an object that is not byte-aligned or not numeric
            (the SDO write callback refuses such entries first).
    """
    values = store.values
    cob_value = int(values.get((comm_index, od.PDO_COMM_COB_ID), od.PDO_COB_ID_INVALID))
    ttype = int(values.get((comm_index, od.PDO_COMM_TRANSMISSION_TYPE), 0xFF))
    event_ms = int(values.get((comm_index, od.PDO_COMM_EVENT_TIMER), 0) or 0)
    inhibit = int(values.get((comm_index, od.PDO_COMM_INHIBIT_TIME), 0) or 0)
    count = int(values.get((map_index, 0), 0))
    keys: list[Key] = []
    fmt = "<"
    for sub in range(1, count + 1):
        entry = int(values.get((map_index, sub), 0))
        key = (entry >> 16, (entry >> 8) & 0xFF)
        var = store.vars.get(key)
        code = _STRUCT_CODES.get(var.data_type) if var is not None else None
        if code is None or struct.calcsize("<" + code) * 8 != entry & 0xFF:
            raise ValueError(
                f"PDO mapping 0x{map_index:04X}:{sub} = 0x{entry:08X} is not a mappable object"
            )
        keys.append(key)
        fmt += code
    codec = struct.Struct(fmt)
    getter = operator.itemgetter(*keys) if keys else (lambda values: ())
    valid = not cob_value & od.PDO_COB_ID_INVALID and bool(keys) and codec.size <= 8
    return CompiledPdo(
        number=number,
        cob_id=cob_value & 0x7FF,
        valid=valid,
        transmission_type=ttype,
        event_timer_ms=event_ms,
        inhibit_100us=inhibit,
        keys=tuple(keys),
        codec=codec,
        getter=getter,
    )


def mappable(store: ObjectStore, entry: int) -> bool:
    """Whether a mapping entry (``index << 16 | sub << 8 | bits``) names a mappable object."""
    if entry == 0:
        return True
    key = (entry >> 16, (entry >> 8) & 0xFF)
    var = store.vars.get(key)
    if var is None:
        return False
    code = _STRUCT_CODES.get(var.data_type)
    return code is not None and struct.calcsize("<" + code) * 8 == entry & 0xFF
