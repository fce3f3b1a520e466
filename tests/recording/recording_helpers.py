"""Test helpers: synthetic recordings with known numbers, and a small JSON-schema checker."""

from __future__ import annotations

import math
from pathlib import Path

import can

from dockctl.host.recording import Direction, EventKind, RecordingMetadata, open_recording

RATE_HZ = 250.0
T0_HOST_S = 1000.0  # host monotonic time of motion_time_s = 0 in the synthetic runs
START_NS = 1_797_000_000_000_000_000  # UTC log time of the first message
VELOCITY = (2.0, -1.0, 0.5, 0.25, 2.0, -1.0, 0.5, 0.25)  # mm/s or deg/s per joint
OFFSET = (0.10, -0.20, 0.0, 0.05, 0.30, 0.0, -0.40, 0.0)  # constant setpoint - feedback
SINE_JOINT = 2  # J3 additionally lags by a sine of this amplitude
SINE_AMPLITUDE_MM = 0.5


class FakeClock:
    """Log clock the test drives: log time follows motion time exactly."""

    def __init__(self) -> None:
        self.now_ns = START_NS

    def __call__(self) -> int:
        return self.now_ns

    def at(self, seconds: float) -> None:
        self.now_ns = START_NS + round(seconds * 1e9)


def setpoint_at(m_s: float) -> list[float]:
    return [v * m_s for v in VELOCITY]


def error_at(m_s: float, duration_s: float) -> list[float]:
    err = list(OFFSET)
    err[SINE_JOINT] += SINE_AMPLITUDE_MM * math.sin(2 * math.pi * m_s / duration_s)
    return err


def write_synthetic(
    path: Path,
    duration_s: float = 4.0,
    *,
    speed: float = 1.0,
    extra_event: str | None = None,
    frames: bool = True,
    **open_kwargs,
) -> None:
    """A run with linear setpoints and feedback = setpoint - known error (see OFFSET/sine).

    ``speed`` scales the feedback (run B of a compare test moves ``speed`` times as far).
    """
    clock = FakeClock()
    meta = RecordingMetadata(
        verb="dock",
        config={"rate_hz": RATE_HZ, "joints": ["J1", "J2"]},
        command_line=("dockctl", "dock", "--goal", "1,2,3,4,5,6"),
    )
    n = round(duration_s * RATE_HZ)
    with open_recording(path, meta, log_clock_ns=clock, **open_kwargs) as rec:
        rec.plan({"duration_s": duration_s, "start_pose": [478.0, 143.0, 1215.0, 0.0, 0.0, 0.0]})
        rec.event(EventKind.STATE, "enabled", state="enabled", host_time_s=T0_HOST_S - 0.5)
        rec.event(EventKind.MOTION, "motion started", host_time_s=T0_HOST_S)
        for k in range(n + 1):
            m = k / RATE_HZ
            clock.at(m)
            rec.setpoint(m, T0_HOST_S + m, setpoint_at(m))
            if frames:
                rec.can_frame(
                    can.Message(
                        arbitration_id=0x201, data=k.to_bytes(4, "little"), is_extended_id=False
                    ),
                    Direction.TX,
                    host_time_s=T0_HOST_S + m,
                )
                rec.can_frame(
                    can.Message(arbitration_id=0x181, data=bytes([k % 256]), is_extended_id=False),
                    Direction.RX,
                    host_time_s=T0_HOST_S + m,
                )
            sp = setpoint_at(m)
            err = error_at(m, duration_s)
            fb = [(s - e) * speed for s, e in zip(sp, err, strict=True)]
            rec.feedback(m, T0_HOST_S + m, fb, [0x1237] * 8)
            rec.pose(T0_HOST_S + m, [478.0 + m, 143.0, 1215.0, 0.0, 0.0, 0.0], 0.01)
            rec.stream_health(T0_HOST_S + m, m, 0.001, 0.3, k + 75, k)
            if k % 25 == 0:
                rec.scene(
                    [478.0 + m, 143.0, 1215.0, 0.0, 0.0, 0.0],
                    [(-1150.0 + m, 143.0, 1215.0), (1150.0 + m, 143.0, 1215.0)],
                    [500.0, 143.0, 1215.0, 0.0, 0.0, 0.0],
                )
        if extra_event:
            rec.event(EventKind.ESTOP, extra_event, joint="J3", latency_ms=12.5)
        rec.event(EventKind.MOTION, "motion finished")


_TYPES = {
    "object": dict,
    "array": list,
    "string": str,
    "boolean": bool,
    "null": type(None),
}


def _is_type(value, name: str) -> bool:
    if name == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if name == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    return isinstance(value, _TYPES[name])


def check_schema(value, schema: dict, where: str = "$", strict: bool = True) -> list[str]:
    """Errors of ``value`` against the JSON-schema subset our schemas use.

    ``strict``: a key the schema does not declare is an error unless ``additionalProperties``
    is true (stricter than JSON Schema, to catch misspelt Foxglove field names).
    """
    errors: list[str] = []
    kind = schema.get("type")
    if kind is not None:
        names = kind if isinstance(kind, list) else [kind]
        if not any(_is_type(value, n) for n in names):
            return [f"{where}: {value!r} is not {kind}"]
    if "const" in schema and value != schema["const"]:
        errors.append(f"{where}: {value!r} != const {schema['const']!r}")
    if "enum" in schema and value not in schema["enum"]:
        errors.append(f"{where}: {value!r} not in {schema['enum']}")
    if "oneOf" in schema:
        matches = sum(not check_schema(value, s, where, strict) for s in schema["oneOf"])
        if matches != 1:
            errors.append(f"{where}: {value!r} matches {matches} of oneOf")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if "minimum" in schema and value < schema["minimum"]:
            errors.append(f"{where}: {value} < minimum {schema['minimum']}")
        if "maximum" in schema and value > schema["maximum"]:
            errors.append(f"{where}: {value} > maximum {schema['maximum']}")
    if isinstance(value, dict):
        props = schema.get("properties", {})
        for key in schema.get("required", []):
            if key not in value:
                errors.append(f"{where}: missing required {key!r}")
        for key, item in value.items():
            if key in props:
                errors += check_schema(item, props[key], f"{where}.{key}", strict)
            elif strict and schema.get("additionalProperties") is not True:
                errors.append(f"{where}: unknown key {key!r}")
    if isinstance(value, list) and "items" in schema:
        for i, item in enumerate(value):
            errors += check_schema(item, schema["items"], f"{where}[{i}]", strict)
    return errors


_SCALARS = {"boolean", "string", "number", "integer"}


def foxglove_schema_problems(schema: dict, where: str = "$") -> list[str]:
    """What Foxglove's JSON-schema reader (``parseJsonSchema`` in @mcap/support) would refuse.

    Its rules: every object has ``"type": "object"`` and a ``properties`` map; a property is
    a ``oneOf`` of numeric ``const`` alternatives, or has one type among boolean, string (no
    contentEncoding but base64), number, integer, object, array; array items are a scalar
    (strings without contentEncoding) or an object. No ``null`` type, no list of types.
    """
    if schema.get("type") != "object":
        return [f"{where}: type must be 'object', got {schema.get('type')!r}"]
    props = schema.get("properties")
    if not isinstance(props, dict):
        return [f"{where}: an object needs a 'properties' map"]
    problems: list[str] = []
    for name, field in props.items():
        at = f"{where}.{name}"
        if "oneOf" in field:
            if not all(isinstance(alt.get("const"), (int, float)) for alt in field["oneOf"]):
                problems.append(f"{at}: oneOf alternatives must be numeric consts")
            continue
        kind = field.get("type")
        if not isinstance(kind, str):
            problems.append(f"{at}: type must be one string, got {kind!r}")
        elif kind in _SCALARS:
            if kind == "string" and field.get("contentEncoding") not in (None, "base64"):
                problems.append(f"{at}: unsupported contentEncoding")
        elif kind == "object":
            problems += foxglove_schema_problems(field, at)
        elif kind == "array":
            items = field.get("items", {})
            if items.get("type") == "object":
                problems += foxglove_schema_problems(items, f"{at}[]")
            elif items.get("type") not in _SCALARS or "contentEncoding" in items:
                problems.append(f"{at}[]: unsupported item type {items.get('type')!r}")
        else:
            problems.append(f"{at}: unsupported type {kind!r}")
    return problems
