"""JSON encoding of recorded messages: precompiled templates for the hot calls.

A ``%`` template is about 2× cheaper than ``json.dumps`` of a dict (measured in
``benchmarks/bench_recording.py``). JSON has no NaN or infinity (Foxglove would reject the
message), so a message with a non-finite value falls back to ``dumps``, which leaves that field
out (the schemas require only the time fields).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dockctl.host.recording import channels as ch

BOOL = ("false", "true")  # JSON spelling of False, True


def json_default(value: Any) -> Any:
    """JSON for the things a config or plan holds: enums, paths, numpy, dataclasses, tuples."""
    if isinstance(value, enum.Enum):
        return value.value if isinstance(value.value, str) else value.name
    if isinstance(value, Path):
        return str(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return value.tolist()
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    raise TypeError(f"cannot record a {type(value).__name__} as JSON")


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and not math.isfinite(value))


def dumps(obj: Any, *, omit_missing: bool = False) -> bytes:
    """Compact JSON; NaN and ±inf become null (JSON has none; Foxglove would reject them).

    Args:
        obj: the value.
        omit_missing: drop object keys whose value is None or non-finite instead of writing
            null: a message then never has a null where its schema promises a number (Foxglove
            knows no null type); an absent field is a gap in a plot.
    """
    text = json.dumps(obj, separators=(",", ":"), default=json_default, allow_nan=True)
    if omit_missing and "null" in text:
        obj = json.loads(text)
        text = json.dumps(_scrub(obj, True), separators=(",", ":"), allow_nan=True)
    if "NaN" in text or "Infinity" in text:
        obj = json.loads(text)
        text = json.dumps(_scrub(obj, omit_missing), separators=(",", ":"))
    return text.encode()


def _scrub(obj: Any, omit: bool) -> Any:
    if isinstance(obj, dict):
        return {k: _scrub(v, omit) for k, v in obj.items() if not (omit and _missing(v))}
    if isinstance(obj, list):
        return [_scrub(v, omit) for v in obj]
    return _finite_or_none(obj)


def _template(fields: Sequence[tuple[str, str]]) -> str:
    return "{" + ",".join(f'"{name}":%{conv}' for name, conv in fields) + "}"


_SETPOINT_FIELDS = [("motion_time_s", "r"), ("host_time_s", "r"), ("sent_host_time_s", "r")]
SETPOINT_FMT = _template(_SETPOINT_FIELDS + [(f, "r") for f in ch.JOINT_FIELDS])
FEEDBACK_FMT = _template(
    [("drive_time_s", "r"), ("host_time_s", "r")]
    + [(f, "r") for f in ch.JOINT_FIELDS]
    + [(f, "d") for f in ch.STATUSWORD_FIELDS]
)
POSE_FMT = _template(
    [("host_time_s", "r")] + [(f, "r") for f in ch.POSE_FIELDS] + [("residual_mm", "r")]
)
CAN_FMT = (
    '{"host_time_s":%r,"bus_time_s":%r,"direction":"%s","arbitration_id":%d,'
    '"is_extended_id":%s,"is_remote_frame":%s,"is_error_frame":%s,"is_fd":%s,'
    '"bitrate_switch":%s,"dlc":%d,"data_hex":"%s"}'
)


def nonfinite(text: str) -> bool:
    # No field name contains "nan" or "inf", so a substring test finds non-finite %r floats.
    return "nan" in text or "inf" in text
