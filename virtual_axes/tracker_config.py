"""The virtual tracker's YAML configuration: the keys of :class:`TrackerConfig`, all optional.

Every key overrides the built-in demo cell; unknown keys, wrong shapes and values that are not
finite numbers are refused naming the key (virtual_axes' own ConfigError). A pose
(``instrument_pose``, ``mating_pose``, ``contact_pose``) is six numbers in the order of
``protocol.joints.POSE_FIELDS``: x, y, z mm, yaw, pitch, roll deg.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from dockctl.virtual_axes.config_files import load_yaml_file
from dockctl.virtual_axes.errors import ConfigError
from dockctl.virtual_axes.tracker_cell import TrackerConfig

_NUMBERS = {"noise_um", "noise_per_m_um", "stated_fixed_um", "stated_per_m_um",
            "stated_coverage_factor", "standoff_mm"}
_VECTORS = {"instrument_pose": 6, "mating_pose": 6, "contact_pose": 6, "scale_error_ppm": 3,
            "zero_pose": 6, "support_x_mm": 2}
_POINT_SETS = {"reference_points", "mating_points", "moving_points"}


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"tracker config {key}: expected a number, got {value!r:.40}")
    if isinstance(value, int) and abs(value) > 1e9:
        raise ConfigError(f"tracker config {key}: out of range")
    if not math.isfinite(value) or abs(value) > 1e9:
        raise ConfigError(f"tracker config {key}: must be a finite number, got {value}")
    return float(value)


def _vector(key: str, value: Any, n: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise ConfigError(f"tracker config {key}: expected a list of {n} numbers")
    return tuple(_number(f"{key}[{i}]", v) for i, v in enumerate(value))


def _value(key: str, value: Any) -> Any:
    if key in _NUMBERS:
        return _number(key, value)
    if key in _VECTORS:
        return _vector(key, value, _VECTORS[key])
    if key in _POINT_SETS:
        if not isinstance(value, dict) or not value:
            raise ConfigError(f"tracker config {key}: expected a mapping name: [x, y, z]")
        return {str(n): _vector(f"{key}.{n}", v, 3) for n, v in value.items()}
    if key == "write_reference_points":
        if not isinstance(value, bool):
            raise ConfigError(f"tracker config {key}: expected true or false")
        return value
    if key in ("instrument_name", "insertion"):
        if not isinstance(value, str) or (key == "insertion" and value not in ("+x", "-x")):
            raise ConfigError(f"tracker config {key}: expected a string"
                              + (" '+x' or '-x'" if key == "insertion" else ""))
        return value
    if key == "missing":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"tracker config {key}: expected a list of point names")
        return tuple(value)
    if value is None:  # bumped: null
        return None
    if not isinstance(value, dict) or set(value) != {"name", "offset_mm"}:
        raise ConfigError(f"tracker config {key}: expected {{name: P, offset_mm: [x, y, z]}}")
    return (str(value["name"]), _vector(f"{key}.offset_mm", value["offset_mm"], 3))


def config_from_dict(raw: dict[str, Any] | None, base: TrackerConfig | None = None
                     ) -> TrackerConfig:
    """A TrackerConfig from parsed YAML (None: the built-in demo cell).

    Raises:
        ConfigError: an unknown key or a bad value, naming the key.
    """
    config = base or TrackerConfig()
    if not raw:
        return config
    known = {f.name for f in fields(TrackerConfig)}
    for key in raw:
        if key not in known:
            raise ConfigError(f"tracker config: unknown key {key!r}")
    config = replace(config, **{k: _value(k, v) for k, v in raw.items()})
    names = {*config.reference_points, *config.mating_points, *config.moving_points}
    for name in (*config.missing, *([config.bumped[0]] if config.bumped else [])):
        if name not in names:
            raise ConfigError(f"tracker config: no point named {name!r}")
    return config


def load_tracker_config(path: str | Path | None) -> TrackerConfig:
    """Read a tracker configuration file (None: the built-in demo cell).

    Raises:
        ConfigError: unreadable or malformed file, unknown key, bad value.
    """
    if path is None:
        return TrackerConfig()
    raw = load_yaml_file(path)  # strict: config_files.py
    return config_from_dict(raw)
