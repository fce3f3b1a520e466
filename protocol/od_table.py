"""The object dictionary of the KYCT drive as data: the single source of ``kyct_drive.eds``.

Each entry gives CANopen data type, access, default, PDO mappability and unit. The EDS is
generated from this table (``python -m dockctl.protocol``); a test checks the shipped file matches.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

from dockctl.protocol import objects as od
from dockctl.protocol import pdo, timing
from dockctl.protocol.cia402 import DEFAULT_QUICK_STOP_OPTION


class DataType(enum.Enum):
    """CiA 301 data type codes used here."""

    BOOLEAN = 0x0001
    INTEGER8 = 0x0002
    INTEGER16 = 0x0003
    INTEGER32 = 0x0004
    UNSIGNED8 = 0x0005
    UNSIGNED16 = 0x0006
    UNSIGNED32 = 0x0007
    VISIBLE_STRING = 0x0009


class ObjectType(enum.Enum):
    VAR = 0x7
    ARRAY = 0x8
    RECORD = 0x9


@dataclass(frozen=True)
class Entry:
    """One variable (a VAR object or one sub-index of an ARRAY/RECORD)."""

    name: str
    data_type: DataType
    access: str  # ro, wo, rw, const
    default: int | str
    pdo_mappable: bool = False
    unit: str = ""


@dataclass(frozen=True)
class Obj:
    """One object: a VAR (one entry at sub 0) or an ARRAY/RECORD (sub 0 = highest sub-index)."""

    index: int
    name: str
    kind: ObjectType
    entries: tuple[tuple[int, Entry], ...]  # (subindex, entry); sub 0 generated for ARRAY/RECORD


U8, U16, U32 = DataType.UNSIGNED8, DataType.UNSIGNED16, DataType.UNSIGNED32
I8, I16, I32 = DataType.INTEGER8, DataType.INTEGER16, DataType.INTEGER32
STR = DataType.VISIBLE_STRING


#: One entry of an ARRAY/RECORD in the table below (Entry's fields, in their order).
e = Entry


def var(index: int, name: str, *entry: Any, **options: Any) -> Obj:
    """A VAR object: one entry at sub-index 0 named as the object (``entry``, ``options``: the
    rest of Entry's fields: data type, access, default, pdo_mappable, unit)."""
    return Obj(index, name, ObjectType.VAR, ((0, Entry(name, *entry, **options)),))


def group(index: int, name: str, kind: ObjectType, *subs: tuple[int, Entry]) -> Obj:
    return Obj(index, name, kind, subs)


def ratio(index: int, name: str, numerator: Entry, divisor_name: str) -> Obj:
    """A CiA 402 scaling ratio (0x608F, 0x6091, 0x6092): sub-index 1 over sub-index 2, the
    divisor a U32 of default 1."""
    return group(index, name, ObjectType.ARRAY, (1, numerator),
                 (2, e(divisor_name, U32, "rw", 1)))


def _pdo_objects() -> list[Obj]:
    out: list[Obj] = []
    for mapping in (*pdo.RPDOS, *pdo.TPDOS):
        kind = "RPDO" if mapping.is_rpdo else "TPDO"
        base = mapping.function.name  # RPDO1..TPDO4
        cob = (0x80000000 if not mapping.enabled else 0) | {
            "RPDO1": 0x200,
            "RPDO2": 0x300,
            "RPDO3": 0x400,
            "RPDO4": 0x500,
            "TPDO1": 0x180,
            "TPDO2": 0x280,
            "TPDO3": 0x380,
            "TPDO4": 0x480,
        }[base]
        cob_default = f"$NODEID+0x{cob:X}"
        comm = [
            (1, e("COB-ID", U32, "rw", cob_default)),
            (2, e("Transmission type", U8, "rw", mapping.transmission_type)),
            (3, e("Inhibit time", U16, "rw", 0, unit="100 us")),
            (5, e("Event timer", U16, "rw", mapping.event_timer_ms, unit="ms")),
        ]
        out.append(
            group(
                mapping.comm_index,
                f"{kind} communication parameter {mapping.number}",
                ObjectType.RECORD,
                *comm,
            )
        )
        maps = [
            (
                i + 1,
                e(
                    f"Mapped object {i + 1}",
                    U32,
                    "rw",
                    mapping.entries[i].mapping_value if i < len(mapping.entries) else 0,
                ),
            )
            for i in range(8)
        ]
        out.append(
            Obj(
                mapping.map_index,
                f"{kind} mapping parameter {mapping.number}",
                ObjectType.RECORD,
                tuple(maps),
            )
        )
    return out


def _mapping_count(index: int) -> int:
    for mapping in (*pdo.RPDOS, *pdo.TPDOS):
        if mapping.map_index == index:
            return len(mapping.entries)
    raise KeyError(index)


#: 10 ms as 10 x 10^-3 s: from this encoding a drive that checks every write reaches 2, 4 and
#: 10 ms by writing 0x60C2:01 alone (from 1 x 10^-2 s every single write is 1, 40, 100 ms ...)
PERIOD = timing.InterpolationPeriod(timing.DEFAULT_PERIOD_US // 1000, -3)

OBJECTS: tuple[Obj, ...] = (
    var(od.DEVICE_TYPE, "Device type", U32, "ro", od.DEVICE_TYPE_CIA402_STEPPER),
    var(od.ERROR_REGISTER, "Error register", U8, "ro", 0, True),
    var(od.COB_ID_SYNC, "COB-ID SYNC", U32, "rw", 0x80),
    var(
        od.COMMUNICATION_CYCLE_PERIOD,
        "Communication cycle period",
        U32,
        "rw",
        timing.DEFAULT_SYNC_CYCLE_US,
        unit="us",
    ),
    var(
        od.MANUFACTURER_DEVICE_NAME,
        "Manufacturer device name",
        STR,
        "const",
        "KYCT axis drive (dockctl virtual)",
    ),
    var(od.MANUFACTURER_HARDWARE_VERSION, "Manufacturer hardware version", STR, "const", "1.0"),
    var(od.MANUFACTURER_SOFTWARE_VERSION, "Manufacturer software version", STR, "const", "1.0"),
    var(od.COB_ID_EMCY, "COB-ID EMCY", U32, "rw", "$NODEID+0x80"),
    group(
        od.CONSUMER_HEARTBEAT_TIME,
        "Consumer heartbeat time",
        ObjectType.ARRAY,
        (
            1,
            e(
                "Consumer heartbeat time 1",
                U32,
                "rw",
                0x7F << 16 | timing.HOST_HEARTBEAT_TIMEOUT_MS,
                unit="node id * 65536 + ms",
            ),
        ),
    ),
    var(
        od.PRODUCER_HEARTBEAT_TIME,
        "Producer heartbeat time",
        U16,
        "rw",
        timing.DRIVE_HEARTBEAT_PERIOD_MS,
        unit="ms",
    ),
    group(
        od.IDENTITY,
        "Identity object",
        ObjectType.RECORD,
        (od.IDENTITY_VENDOR_ID, e("Vendor-ID", U32, "ro", od.KYCT_VENDOR_ID)),
        (od.IDENTITY_PRODUCT_CODE, e("Product code", U32, "ro", od.PRODUCT_CODE_LINEAR)),
        (od.IDENTITY_REVISION, e("Revision number", U32, "ro", od.REVISION_NUMBER)),
        (od.IDENTITY_SERIAL, e("Serial number", U32, "ro", 0)),
    ),
    var(
        od.SYNC_COUNTER_OVERFLOW,
        "Synchronous counter overflow value",
        U8,
        "rw",
        timing.SYNC_COUNTER_OVERFLOW,
    ),
    *_pdo_objects(),
    # --- manufacturer -------------------------------------------------------------------
    var(od.DRIVE_CLOCK, "Drive clock", U32, "ro", 0, True, "us"),
    group(
        od.SETPOINT_TAG,
        "Setpoint tag",
        ObjectType.RECORD,
        (od.SETPOINT_TAG_SLOT, e("Slot", U16, "rw", 0, True, "slot mod 2^16")),
        (od.SETPOINT_TAG_FLAGS, e("Flags", U8, "rw", 0, True)),
    ),
    var(od.DRIVE_PERIOD_COUNTER, "Drive period counter", U16, "ro", 0, True, "periods"),
    group(
        od.IP_DIAGNOSTICS,
        "Interpolation diagnostics",
        ObjectType.RECORD,
        (od.IP_DIAG_BUFFER_FILL, e("Buffer fill", U16, "ro", 0, unit="setpoints")),
        (od.IP_DIAG_NEXT_SLOT, e("Next expected slot", U16, "ro", 0)),
        (od.IP_DIAG_APPLIED_SLOT, e("Last applied slot", U16, "ro", 0)),
        (od.IP_DIAG_DISCARDED, e("Discarded setpoints", U32, "ro", 0)),
        (od.IP_DIAG_SYNC_ERROR_US, e("SYNC alignment error", I32, "ro", 0, unit="us")),
    ),
    group(
        od.FAULT_INJECTION,
        "Fault injection",
        ObjectType.RECORD,
        (od.FI_DROP_SETPOINTS, e("Drop setpoints", U8, "rw", 0)),
        (od.FI_DELAY_SETPOINTS_MS, e("Delay setpoints", U16, "rw", 0, unit="ms")),
        (od.FI_HEARTBEAT_PAUSED, e("Heartbeat paused", U8, "rw", 0)),
        (od.FI_STALL, e("Stall", U8, "rw", 0)),
        (od.FI_ENCODER_GLITCH_COUNTS, e("Encoder glitch", I32, "rw", 0, unit="counts")),
        (od.FI_LIMIT_SWITCH_TRIP, e("Limit switch trip", U8, "rw", 0)),
        (od.FI_MUTE, e("Mute", U8, "rw", 0)),
        (od.FI_CRASH, e("Crash the simulator", U8, "rw", 0)),
    ),
    group(
        od.AXIS_PHYSICS,
        "Axis physics",
        ObjectType.RECORD,
        (
            od.AP_NEGATIVE_LIMIT_SWITCH_COUNTS,
            e("Negative limit switch", I32, "rw", -105000, unit="counts"),
        ),
        (
            od.AP_POSITIVE_LIMIT_SWITCH_COUNTS,
            e("Positive limit switch", I32, "rw", 105000, unit="counts"),
        ),
        (od.AP_HOME_SWITCH_COUNTS, e("Home switch", I32, "rw", 0, unit="counts")),
        (od.AP_FULL_STEPS_PER_REV, e("Full steps per revolution", U16, "rw", 200)),
        (od.AP_MICROSTEPS, e("Microsteps per full step", U16, "rw", 16)),
        (od.AP_MAX_STEP_RATE, e("Maximum step rate", U32, "rw", 64000, unit="microsteps/s")),
        (od.AP_FEEDBACK_QUANTUM_COUNTS, e("Feedback quantum", U32, "rw", 10, unit="counts")),
        (od.AP_AXIS_KIND, e("Axis kind", U8, "rw", 0)),
        (od.AP_TRUE_POSITION_COUNTS, e("True position", I32, "ro", 0, unit="counts")),
    ),
    var(od.HOMING_TIMEOUT, "Homing timeout", U32, "rw", 0, unit="ms"),
    group(
        od.HOLDING_BRAKE,
        "Holding brake",
        ObjectType.RECORD,
        (od.HB_FITTED, e("Brake fitted", U8, "ro", 0)),
        (od.HB_ENGAGE_TIME_MS, e("Brake engage time", U16, "ro", 0, unit="ms")),
        (od.HB_ENGAGED, e("Brake engaged", U8, "ro", 0)),
    ),
    group(
        od.ESTOP_LATCH,
        "E-stop latch",
        ObjectType.RECORD,
        (od.ESTOP_LATCH_CAUSE, e("Cause", U16, "rw", 0)),
        (od.ESTOP_LATCH_DETAIL, e("Detail", U8, "ro", 0)),
        (od.ESTOP_LATCH_AGE_MS, e("Age", U32, "ro", 0, unit="ms")),
        (od.ESTOP_LATCH_PRIOR_ERROR, e("Error code before", U16, "ro", 0)),
    ),
    # --- CiA 402 -------------------------------------------------------------------------
    var(od.ABORT_CONNECTION_OPTION_CODE, "Abort connection option code", I16, "rw", 3),
    var(od.ERROR_CODE, "Error code", U16, "ro", 0, True),
    var(od.CONTROLWORD, "Controlword", U16, "rw", 0, True),
    var(od.STATUSWORD, "Statusword", U16, "ro", 0, True),
    var(
        od.QUICK_STOP_OPTION_CODE,
        "Quick stop option code",
        I16,
        "rw",
        DEFAULT_QUICK_STOP_OPTION.value,
    ),
    var(od.FAULT_REACTION_OPTION_CODE, "Fault reaction option code", I16, "rw", 2),
    var(od.MODES_OF_OPERATION, "Modes of operation", I8, "rw", 0, True),
    var(od.MODES_OF_OPERATION_DISPLAY, "Modes of operation display", I8, "ro", 0, True),
    var(od.POSITION_ACTUAL_VALUE, "Position actual value", I32, "ro", 0, True, "counts"),
    var(od.FOLLOWING_ERROR_WINDOW, "Following error window", U32, "rw", 1000, unit="counts"),
    var(od.FOLLOWING_ERROR_TIME_OUT, "Following error time out", U16, "rw", 10, unit="ms"),
    var(od.POSITION_WINDOW, "Position window", U32, "rw", 20, unit="counts"),
    var(od.POSITION_WINDOW_TIME, "Position window time", U16, "rw", 0, unit="ms"),
    var(od.VELOCITY_ACTUAL_VALUE, "Velocity actual value", I32, "ro", 0, True, "counts/s"),
    var(od.TARGET_POSITION, "Target position", I32, "rw", 0, True, "counts"),
    var(od.HOME_OFFSET, "Home offset", I32, "rw", 0, unit="counts"),
    group(
        od.SOFTWARE_POSITION_LIMIT,
        "Software position limit",
        ObjectType.ARRAY,
        (
            od.SOFTWARE_POSITION_LIMIT_MIN,
            e("Min position limit", I32, "rw", -(2**31), unit="counts"),
        ),
        (
            od.SOFTWARE_POSITION_LIMIT_MAX,
            e("Max position limit", I32, "rw", 2**31 - 1, unit="counts"),
        ),
    ),
    var(od.MAX_PROFILE_VELOCITY, "Max profile velocity", U32, "rw", 40000, unit="counts/s"),
    var(od.PROFILE_VELOCITY, "Profile velocity", U32, "rw", 10000, True, "counts/s"),
    var(od.PROFILE_ACCELERATION, "Profile acceleration", U32, "rw", 10000, unit="counts/s2"),
    var(od.PROFILE_DECELERATION, "Profile deceleration", U32, "rw", 10000, unit="counts/s2"),
    var(od.QUICK_STOP_DECELERATION, "Quick stop deceleration", U32, "rw", 50000, unit="counts/s2"),
    ratio(od.POSITION_ENCODER_RESOLUTION, "Position encoder resolution",
          e("Encoder increments", U32, "rw", 5000), "Motor revolutions"),
    ratio(od.GEAR_RATIO, "Gear ratio", e("Motor revolutions", U32, "rw", 1), "Shaft revolutions"),
    ratio(od.FEED_CONSTANT, "Feed constant",
          e("Feed", U32, "rw", 5000, unit="0.001 mm or 0.001 deg"), "Shaft revolutions"),
    var(od.HOMING_METHOD, "Homing method", I8, "rw", 37),
    group(
        od.HOMING_SPEEDS,
        "Homing speeds",
        ObjectType.ARRAY,
        (
            od.HOMING_SPEED_SEARCH_SWITCH,
            e("Speed during search for switch", U32, "rw", 5000, unit="counts/s"),
        ),
        (
            od.HOMING_SPEED_SEARCH_ZERO,
            e("Speed during search for zero", U32, "rw", 500, unit="counts/s"),
        ),
    ),
    var(od.HOMING_ACCELERATION, "Homing acceleration", U32, "rw", 10000, unit="counts/s2"),
    var(od.INTERPOLATION_SUB_MODE_SELECT, "Interpolation sub mode select", I16, "rw", 0),
    group(
        od.INTERPOLATION_DATA_RECORD,
        "Interpolation data record",
        ObjectType.ARRAY,
        (od.INTERPOLATION_DATA_POSITION, e("Position setpoint", I32, "rw", 0, True, "counts")),
    ),
    group(
        od.INTERPOLATION_TIME_PERIOD,
        "Interpolation time period",
        ObjectType.RECORD,
        (od.INTERPOLATION_TIME_UNITS, e("Interpolation time units", U8, "rw", PERIOD.units)),
        (od.INTERPOLATION_TIME_INDEX, e("Interpolation time index", I8, "rw", PERIOD.index)),
    ),
    group(
        od.INTERPOLATION_DATA_CONFIGURATION,
        "Interpolation data configuration",
        ObjectType.RECORD,
        (
            od.IP_BUFFER_MAX_SIZE,
            e("Maximum buffer size", U32, "ro", timing.DEFAULT_BUFFER_SIZE, unit="setpoints"),
        ),
        (
            od.IP_BUFFER_ACTUAL_SIZE,
            e("Actual buffer size", U32, "rw", timing.DEFAULT_BUFFER_SIZE, unit="setpoints"),
        ),
        (od.IP_BUFFER_ORGANIZATION, e("Buffer organization", U8, "rw", 0)),
        (od.IP_BUFFER_POSITION, e("Buffer position", U16, "ro", 0, unit="setpoints")),
        (od.IP_BUFFER_RECORD_SIZE, e("Size of data record", U8, "ro", 4, unit="bytes")),
        (od.IP_BUFFER_CLEAR, e("Buffer clear", U8, "rw", 1)),
    ),
    var(
        od.FOLLOWING_ERROR_ACTUAL_VALUE,
        "Following error actual value",
        I32,
        "ro",
        0,
        True,
        "counts",
    ),
    var(od.DIGITAL_INPUTS, "Digital inputs", U32, "ro", 0, True),
    var(
        od.SUPPORTED_DRIVE_MODES, "Supported drive modes", U32, "ro", od.KYCT_SUPPORTED_DRIVE_MODES
    ),
)

BY_INDEX: dict[int, Obj] = {obj.index: obj for obj in OBJECTS}


def highest_subindex(obj: Obj) -> int:
    """Sub-index 0 value of an ARRAY/RECORD (number of mapped objects for a mapping record)."""
    if 0x1600 <= obj.index <= 0x17FF or 0x1A00 <= obj.index <= 0x1BFF:
        return _mapping_count(obj.index)
    return max(sub for sub, _ in obj.entries)
