"""Configuration of the eight virtual KYCT drives: defaults from the paper, YAML overrides.

Units: lengths in mm and angles in degrees at this boundary; a key says its unit (``lead_mm``,
``stroke_deg``). Inside the physics an axis works in *axis units* (``_au``): mm for a linear
joint, degrees for a rotary joint.

Defaults (paper section 3.3, Table 4; where the paper is silent the choice is documented in
docs/virtual_axes.md):

- J1–J3, J5–J7: KYCT125DPY57 linear stages, 57-size 1.8° stepper, ball screw lead 5 mm, 16
  microsteps (1.5625 µm per microstep), 10 µm grating scale on the carriage; strokes ±100, ±50,
  ±50 mm.
- J4, J8: KYCT140DJW15 rotary tables, 57-size stepper driving a 90:1 worm gear, 16 microsteps,
  2500-line encoder (×4 quadrature = 10 000 counts per encoder revolution) on the motor's rear
  shaft, so 2500 counts per table degree; stroke ±10°.

A YAML file may override any key, globally (``defaults:``) or per joint (``axes: {J3: {...}}``);
unknown keys are rejected with their name.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import random
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from dockctl.protocol.joints import JOINT_NAMES, JointKind, joint
from dockctl.virtual_axes.config_files import load_yaml_file
from dockctl.virtual_axes.errors import ConfigError

#: The joint kind (protocol.joints); the YAML spells it ``linear`` / ``rotary``.
AxisKind = JointKind
_KIND_BY_TEXT = {k.name.lower(): k for k in JointKind}


class EncoderLocation(enum.Enum):
    """Where a rotary joint's 2500-line encoder sits."""

    MOTOR = "motor"  # rear shaft of the stepper, before the worm gear
    OUTPUT = "output"  # on the table itself


@dataclass(frozen=True)
class AxisConfig:
    """Mechanics, sensors and switches of one joint (axis units: mm linear, degrees rotary).

    Attributes:
        name: joint name, ``J1`` … ``J8``.
        node_id: CANopen node ID 1–127.
        kind: linear (ball screw) or rotary (worm gear).
        lead_mm: ball-screw lead, mm per motor revolution (linear only).
        gear_ratio: worm-gear ratio, motor revolutions per table revolution (rotary only).
        full_steps_per_rev: stepper full steps per revolution (200 for 1.8°).
        microsteps: microsteps per full step.
        max_step_rate_hz: fastest microstep rate the step generator makes.
        follow_time_constant_s: first-order lag of the motor behind the demand.
        feedback_resolution_au: one feedback count in axis units (10 µm scale; for a
            rotary joint derived from the encoder lines and location).
        stroke_min_au, stroke_max_au: the effective travel (Table 4).
        limit_overtravel_au: the limit switches sit this far beyond each end of the stroke.
        hard_stop_overtravel_au: the mechanical end stops sit this far beyond the switches.
        home_switch_au: the home switch edge.
        home_switch_positive: the home switch is active above its edge (``home_switch_side:
            positive``, CiA 402 methods 19/20) or below it (``negative``, methods 21/22).
        initial_position_au: true physical position at power-up.
        power_up_counts: feedback counter value at power-up (arbitrary: steppers forget).
        backdrive_speed_au_s: how fast the load drives the axis in the negative direction
            while its motor is de-energised (a ball-screw lift carrying the segment; 0: the
            axis stays where it is). Energised, the motor holds it exactly.
        brake_fitted: a spring-applied holding brake on the motor shaft: it engages whenever
            the power stage is off and is released while the motor is energised.
        brake_engage_time_s: from the power stage switching off to the brake holding; the
            load back-drives the axis freely meanwhile.
    """

    name: str
    node_id: int
    kind: AxisKind
    lead_mm: float
    gear_ratio: float
    full_steps_per_rev: int
    microsteps: int
    max_step_rate_hz: float
    follow_time_constant_s: float
    feedback_resolution_au: float
    stroke_min_au: float
    stroke_max_au: float
    limit_overtravel_au: float
    hard_stop_overtravel_au: float
    home_switch_au: float
    initial_position_au: float
    power_up_counts: int
    encoder_location: EncoderLocation = EncoderLocation.MOTOR
    home_switch_positive: bool = True
    encoder_lines: int = 2500
    backdrive_speed_au_s: float = 0.0
    brake_fitted: bool = False
    brake_engage_time_s: float = 0.03

    @property
    def unit(self) -> str:
        """``mm`` for a linear joint, ``deg`` for a rotary one."""
        return "mm" if self.kind is AxisKind.LINEAR else "deg"

    @property
    def microsteps_per_motor_rev(self) -> int:
        return self.full_steps_per_rev * self.microsteps

    @property
    def au_per_motor_rev(self) -> float:
        """Axis units moved by one motor revolution."""
        if self.kind is AxisKind.LINEAR:
            return self.lead_mm
        return 360.0 / self.gear_ratio

    @property
    def au_per_microstep(self) -> float:
        return self.au_per_motor_rev / self.microsteps_per_motor_rev


@dataclass(frozen=True)
class DriveSetConfig:
    """All drives of one process plus the drive clock.

    Attributes:
        axes: one ``AxisConfig`` per joint, in node order.
        tick_hz: drive tick rate (the physics advances in whole ticks of ``1/tick_hz``).
        wake_period_s: how often the one drive thread wakes to run the ticks that are due.
        host_node_id: node ID whose heartbeat the drives watch by default (0x1016).
    """

    axes: tuple[AxisConfig, ...]
    tick_hz: int = 1000
    wake_period_s: float = 0.001
    host_node_id: int = 0x7F
    seed: int = 0


_LINEAR_DEFAULTS: dict[str, Any] = {
    "kind": "linear",
    "lead_mm": 5.0,
    "full_steps_per_rev": 200,
    "microsteps": 16,
    "max_step_rate_hz": 64000.0,  # 20 motor rev/s: 100 mm/s with a 5 mm lead
    "follow_time_constant_s": 0.002,
    "scale_resolution_mm": 0.010,
    "limit_overtravel_mm": 2.0,
    "hard_stop_overtravel_mm": 3.0,
    "home_switch_mm": 0.0,
    "initial_position_mm": None,  # None: a seeded random point inside the stroke
    "backdrive_speed_mm_s": 0.0,  # 0: no load; configs/virtual-drives.yaml loads J3/J7
}
_ROTARY_DEFAULTS: dict[str, Any] = {
    "kind": "rotary",
    "gear_ratio": 90.0,
    "full_steps_per_rev": 200,
    "microsteps": 16,
    "max_step_rate_hz": 64000.0,  # 20 motor rev/s: 80 deg/s at the table with 90:1
    "follow_time_constant_s": 0.002,
    "encoder_lines": 2500,
    "encoder_location": "motor",
    "limit_overtravel_deg": 0.5,
    "hard_stop_overtravel_deg": 1.0,
    "home_switch_deg": 0.0,
    "initial_position_deg": None,
}
#: Half strokes by joint axis (paper Table 4, ± each): where the simulated switches sit.
_HALF_STROKE_BY_AXIS = {"x": 100.0, "y": 50.0, "z": 50.0, "roll": 10.0}  # Table 4, ± each
_COMMON_KEYS = {
    "node_id",
    "kind",
    "full_steps_per_rev",
    "microsteps",
    "max_step_rate_hz",
    "follow_time_constant_s",
    "power_up_counts",
    "home_switch_side",
    "brake",
    "brake_engage_time_s",
}
_LINEAR_KEYS = _COMMON_KEYS | {
    "lead_mm",
    "scale_resolution_mm",
    "stroke_mm",
    "limit_overtravel_mm",
    "hard_stop_overtravel_mm",
    "home_switch_mm",
    "initial_position_mm",
    "backdrive_speed_mm_s",
}
_ROTARY_KEYS = _COMMON_KEYS | {
    "gear_ratio",
    "encoder_lines",
    "encoder_location",
    "stroke_deg",
    "limit_overtravel_deg",
    "hard_stop_overtravel_deg",
    "home_switch_deg",
    "initial_position_deg",
}
_TOP_KEYS = {"tick_hz", "wake_period_s", "host_node_id", "seed", "defaults", "axes"}


def _non_negative(name: str, key: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{name}.{key}={value!r} is not a number") from err
    if not 0.0 <= number <= 1000.0:
        raise ConfigError(f"{name}.{key}={number} must be within 0..1000")
    return number


def _positive(name: str, key: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{name}.{key}={value!r} is not a number") from err
    if not 0.0 < number < math.inf:  # a quoted "1e999" is a string float() makes inf
        raise ConfigError(f"{name}.{key}={number} must be a finite number > 0")
    return number


def _kind(name: str, raw: dict[str, Any]) -> JointKind:
    """The kind a joint's YAML gives (``linear`` / ``rotary``), else the joint table's."""
    kind_text = raw.get("kind", joint(name).kind.name.lower())
    kind = _KIND_BY_TEXT.get(kind_text) if isinstance(kind_text, str) else None
    if kind is None:
        raise ConfigError(f"{name}.kind={kind_text!r}: expected linear or rotary")
    return kind


def _axis(name: str, raw: dict[str, Any], rng: random.Random) -> AxisConfig:
    kind = _kind(name, raw)
    base = dict(_LINEAR_DEFAULTS if kind is AxisKind.LINEAR else _ROTARY_DEFAULTS)
    unit = "mm" if kind is AxisKind.LINEAR else "deg"
    half = _HALF_STROKE_BY_AXIS[joint(name).axis]
    base["stroke_" + unit] = [-half, half]
    base["node_id"] = joint(name).node_id
    allowed = _LINEAR_KEYS if kind is AxisKind.LINEAR else _ROTARY_KEYS
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ConfigError(
            f"{name}: unknown key(s) {', '.join(unknown)} for a {kind.name.lower()} joint"
        )
    base.update(raw)
    node_id = int(base["node_id"])
    if not 1 <= node_id <= 127:
        raise ConfigError(f"{name}.node_id={node_id} must be within 1..127")
    drive = _drive_train(name, kind, base)
    travel = _travel(name, unit, base, rng)  # draws the initial position before power_up
    brake = base.get("brake", False)
    if not isinstance(brake, bool):
        raise ConfigError(f"{name}.brake={brake!r}: expected true or false")
    engage_s = _non_negative(name, "brake_engage_time_s", base.get("brake_engage_time_s", 0.03))
    if engage_s > 1.0:
        raise ConfigError(f"{name}.brake_engage_time_s={engage_s} must be within 0..1 s")
    power_up = base.get("power_up_counts")
    power_up = rng.randrange(-(2**20), 2**20) if power_up is None else int(power_up)
    return AxisConfig(name=name, node_id=node_id, kind=kind, power_up_counts=power_up,
                      brake_fitted=brake, brake_engage_time_s=engage_s, **drive, **travel)


def _drive_train(name: str, kind: JointKind, base: dict[str, Any]) -> dict[str, Any]:
    """The AxisConfig fields of the motor, screw or worm gear and feedback sensor."""
    steps = int(base["full_steps_per_rev"])
    micro = int(base["microsteps"])
    if steps <= 0 or micro <= 0:
        raise ConfigError(f"{name}: full_steps_per_rev and microsteps must be > 0")
    lead_mm = gear = backdrive = 0.0
    lines = 2500
    location = EncoderLocation.MOTOR
    if kind is AxisKind.LINEAR:
        lead_mm = _positive(name, "lead_mm", base["lead_mm"])
        resolution = _positive(name, "scale_resolution_mm", base["scale_resolution_mm"])
        backdrive = _non_negative(name, "backdrive_speed_mm_s", base["backdrive_speed_mm_s"])
    else:
        gear = _positive(name, "gear_ratio", base["gear_ratio"])
        if gear != round(gear):
            raise ConfigError(f"{name}.gear_ratio={gear} must be a whole number (0x6091)")
        lines = int(_positive(name, "encoder_lines", base["encoder_lines"]))
        try:
            location = EncoderLocation(base["encoder_location"])
        except ValueError as err:
            raise ConfigError(
                f"{name}.encoder_location={base['encoder_location']!r}: expected motor or output"
            ) from err
        counts_per_rev = 4 * lines  # quadrature
        if location is EncoderLocation.MOTOR:
            resolution = 360.0 / gear / counts_per_rev
        else:
            resolution = 360.0 / counts_per_rev
    return {
        "lead_mm": lead_mm, "gear_ratio": gear, "full_steps_per_rev": steps,
        "microsteps": micro, "feedback_resolution_au": resolution, "encoder_location": location,
        "encoder_lines": lines, "backdrive_speed_au_s": backdrive,
        "max_step_rate_hz": _positive(name, "max_step_rate_hz", base["max_step_rate_hz"]),
        "follow_time_constant_s": _positive(name, "follow_time_constant_s",
                                            base["follow_time_constant_s"]),
    }


def _travel(name: str, unit: str, base: dict[str, Any], rng: random.Random) -> dict[str, Any]:
    """The AxisConfig fields of the stroke, switches, end stops and power-up position."""
    stroke = base["stroke_" + unit]
    if not (isinstance(stroke, (list, tuple)) and len(stroke) == 2 and stroke[0] < stroke[1]):
        raise ConfigError(f"{name}.stroke_{unit}={stroke!r}: expected [min, max] with min < max")
    stroke_min, stroke_max = float(stroke[0]), float(stroke[1])
    overtravel = _positive(name, f"limit_overtravel_{unit}", base[f"limit_overtravel_{unit}"])
    hard = _positive(name, f"hard_stop_overtravel_{unit}", base[f"hard_stop_overtravel_{unit}"])
    home = float(base[f"home_switch_{unit}"])
    if not stroke_min < home < stroke_max:
        raise ConfigError(f"{name}.home_switch_{unit}={home} must lie inside the stroke")
    initial = base[f"initial_position_{unit}"]
    if initial is None:
        initial = rng.uniform(stroke_min * 0.8, stroke_max * 0.8)
    initial = float(initial)
    if not stroke_min - overtravel - hard < initial < stroke_max + overtravel + hard:
        raise ConfigError(
            f"{name}.initial_position_{unit}={initial} must lie between the end stops"
        )
    side = base.get("home_switch_side", "positive")
    if side not in ("positive", "negative"):
        raise ConfigError(f"{name}.home_switch_side={side!r}: expected positive or negative")
    return {
        "stroke_min_au": stroke_min, "stroke_max_au": stroke_max,
        "limit_overtravel_au": overtravel, "hard_stop_overtravel_au": hard,
        "home_switch_au": home, "home_switch_positive": side == "positive",
        "initial_position_au": initial,
    }


def config_from_dict(raw: dict[str, Any] | None) -> DriveSetConfig:
    """Build and check a ``DriveSetConfig`` from a parsed YAML mapping (``None``: defaults).

    Raises:
        ConfigError: unknown keys, wrong types, out-of-range values, duplicate node IDs.
    """
    raw = dict(raw or {})
    unknown = sorted(set(raw) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f"unknown top-level key(s): {', '.join(unknown)}")
    seed = int(raw.get("seed", 0))
    rng = random.Random(seed)
    defaults = raw.get("defaults") or {}
    per_axis = raw.get("axes") or {}
    if not isinstance(defaults, dict) or not isinstance(per_axis, dict):
        raise ConfigError("'defaults' and 'axes' must be mappings")
    bad = sorted(set(per_axis) - set(JOINT_NAMES))
    if bad:
        raise ConfigError(f"axes: unknown joint(s) {', '.join(map(str, bad))}; expected J1..J8")
    bad_defaults = sorted(set(defaults) - _LINEAR_KEYS - _ROTARY_KEYS)
    if bad_defaults:
        raise ConfigError(f"defaults: unknown key(s) {', '.join(bad_defaults)}")
    axes = []
    for name in JOINT_NAMES:
        if not isinstance(per_axis.get(name) or {}, dict):
            raise ConfigError(f"axes.{name} must be a mapping")
        own = dict(per_axis.get(name) or {})
        kind = _kind(name, own)
        allowed = _LINEAR_KEYS if kind is AxisKind.LINEAR else _ROTARY_KEYS
        # a global default applies to the joints of the kind it names a unit of
        merged = {k: v for k, v in defaults.items() if k in allowed and k != "node_id"}
        merged.update(own)
        axes.append(_axis(name, merged, rng))
    ids = [a.node_id for a in axes]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"duplicate node IDs {ids}")
    tick_hz = int(raw.get("tick_hz", 1000))
    if not 1000 <= tick_hz <= 10000:
        raise ConfigError(f"tick_hz={tick_hz} must be within 1000..10000")
    wake = _positive("drives", "wake_period_s", raw.get("wake_period_s", 0.001))
    if wake > 0.01:
        raise ConfigError(f"wake_period_s={wake} must be <= 0.01")
    host = int(raw.get("host_node_id", 0x7F))
    if not 1 <= host <= 127 or host in ids:
        raise ConfigError(f"host_node_id={host} must be 1..127 and not a drive's node ID")
    return DriveSetConfig(
        axes=tuple(axes), tick_hz=tick_hz, wake_period_s=wake, host_node_id=host, seed=seed
    )


def load_config(path: str | Path | None = None) -> DriveSetConfig:
    """Load a YAML drive configuration (``None``: the built-in KYCT defaults).

    Raises:
        ConfigError: refused by the strict loader (``config_files.py``: not a regular file,
            too large, not UTF-8, malformed, duplicate key, alias bomb, a number not finite),
            or any check of ``config_from_dict``; one line naming the file.
    """
    if path is None:
        return config_from_dict(None)
    raw = load_yaml_file(path)  # strict: config_files.py
    try:
        return config_from_dict(raw)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None
    except (TypeError, ValueError, OverflowError, AttributeError) as err:
        # a value of the wrong type where config_from_dict converts (int("abc"), a list)
        raise ConfigError(f"{path}: a value of the wrong type or range: {err}") from None


DEFAULT_CONFIG_NAME = "virtual-drives.yaml"


def find_default_config(cwd: str | Path | None = None) -> Path:
    """The default drive configuration: ``./configs/virtual-drives.yaml``, else the packaged one.

    The same order as the host's config lookup (after the command line): the working
    directory's ``configs/`` folder, then the package data of ``dockctl.configs`` read through
    ``importlib.resources`` (this package imports nothing of the host).

    Raises:
        ConfigError: neither exists (a broken install).
    """
    local = (Path.cwd() if cwd is None else Path(cwd)) / "configs" / DEFAULT_CONFIG_NAME
    if local.is_file():
        return local.resolve()
    packaged = resources.files("dockctl.configs") / DEFAULT_CONFIG_NAME
    if isinstance(packaged, Path) and packaged.is_file():
        return packaged
    raise ConfigError(f"{DEFAULT_CONFIG_NAME}: no such file; searched {local}, "
                      f"packaged dockctl.configs/{DEFAULT_CONFIG_NAME}")


def replace_axis(config: DriveSetConfig, name: str, **changes: Any) -> DriveSetConfig:
    """A copy of ``config`` with fields of one axis changed (for tests)."""
    axes = tuple(dataclasses.replace(a, **changes) if a.name == name else a for a in config.axes)
    return dataclasses.replace(config, axes=axes)


__all__ = [
    "JOINT_NAMES",
    "AxisConfig",
    "AxisKind",
    "DriveSetConfig",
    "EncoderLocation",
    "config_from_dict",
    "find_default_config",
    "load_config",
    "replace_axis",
]
