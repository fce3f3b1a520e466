"""Measurement files: what an instrument saw of the two segments (format: docs/fitting.md).

Read strictly through the project's YAML loader (``host/configuration/yaml_files.py``):
unknown and duplicate keys, NaN, wrong shapes and out-of-range numbers are refused in one line
naming the file, the line and the key. Point lists may live in a CSV file beside the YAML, and
the measured coordinates of a group in a tracker's point-list export (``measured:``, read by
``pointlists.py``), matched to the nominals by name.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from dockctl.host.configuration.yaml_files import Section, load_yaml_mapping
from dockctl.host.errors import ConfigError, InputError
from dockctl.host.fitting.listed import ListedExports
from dockctl.host.fitting.textfiles import MAX_COORD_MM, read_point_csv
from dockctl.host.planning.pose import Pose

FORMAT = "dockctl.measurement/1"
"""The value of the ``format`` key of every measurement file this version reads."""

MAX_POINTS = 1000


class Insertion(enum.Enum):
    """The direction the moving segment travels along its own axis to mate."""

    PLUS_X = "+x"
    MINUS_X = "-x"

    @property
    def sign(self) -> float:
        """+1 for +x, -1 for -x."""
        return 1.0 if self is Insertion.PLUS_X else -1.0


@dataclass(frozen=True)
class Point:
    """One named target.

    Attributes:
        name: unique within its group.
        nominal_mm: coordinates in the group's own frame (world for reference points).
        measured_mm: coordinates measured in the instrument frame; None if not measured (the
            point is then not usable).
    """

    name: str
    nominal_mm: tuple[float, float, float]
    measured_mm: tuple[float, float, float] | None


@dataclass(frozen=True)
class Accuracy:
    """The instrument's stated accuracy per coordinate: ``(fixed + per_m · distance) / k``.

    Attributes:
        fixed_um: constant part, µm.
        per_m_um: part proportional to the distance from the instrument, µm per m.
        coverage_factor: k of the stated figure (1: the figure is 1 sigma; 2: a 95 % figure).
    """

    fixed_um: float
    per_m_um: float
    coverage_factor: float = 1.0

    def sigma_mm(self, measured_mm: np.ndarray) -> np.ndarray:
        """1 sigma per coordinate (mm) of points measured at (N, 3) instrument coordinates."""
        distance_m = np.linalg.norm(measured_mm, axis=-1) / 1000.0
        return (self.fixed_um + self.per_m_um * distance_m) / self.coverage_factor / 1000.0


@dataclass(frozen=True)
class Measurement:
    """A parsed measurement file (mm and degrees).

    Attributes:
        source: the file it came from ("" if built in code).
        instrument: free text.
        accuracy: stated accuracy of every measured coordinate.
        instrument_pose: the instrument frame in the world frame, if given as a transform.
        reference_points: world points (nominal = world coordinates) the instrument frame is
            fitted from when ``instrument_pose`` is None.
        mating_points: targets on the fixed mating segment, nominal in its frame.
        contact_pose: the moving segment's frame in the mating segment's frame at contact.
        moving_points: targets on the moving segment, nominal in its frame (the pose frame).
        standoff_mm: how far short of contact, along the segment axis, the dock stops.
        insertion: the direction of the final insertion along the moving segment's axis.
    """

    source: str
    instrument: str
    accuracy: Accuracy
    instrument_pose: tuple[float, ...] | None
    reference_points: tuple[Point, ...]
    mating_points: tuple[Point, ...]
    contact_pose: Pose
    moving_points: tuple[Point, ...]
    standoff_mm: float
    insertion: Insertion


def _one_line(text: str) -> str:
    return text.replace("\r", "\\r").replace("\n", "\\n")


def _number(sec: Section, key: str, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise sec.error(key, f"{where}expected a number, got {_short(value)}")
    if isinstance(value, int) and abs(value) > MAX_COORD_MM:
        raise sec.error(key, f"{where}{_short(value)} is out of range (|x| <= {MAX_COORD_MM:g})")
    v = float(value)
    if not math.isfinite(v):
        raise sec.error(key, f"{where}must be finite, got {v}")
    if abs(v) > MAX_COORD_MM:
        raise sec.error(key, f"{where}{v:g} is out of range (|x| <= {MAX_COORD_MM:g})")
    return v


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _vector(sec: Section, key: str, n: int, allow_null: bool = False) -> tuple[float, ...] | None:
    value = sec.raw(key)
    if value is None and allow_null:
        return None
    if not isinstance(value, list) or len(value) != n:
        shape = f"a list of {len(value)}" if isinstance(value, list) else _short(value)
        raise sec.error(key, f"expected {n} numbers, got {shape}")
    return tuple(_number(sec, key, f"[{i}]: ", v) for i, v in enumerate(value))


def _scalar(sec: Section, key: str, default: Any = ..., **bounds: float) -> float:
    if sec.has(key):
        _number(sec, key, "", sec.data[key])  # refuses huge integers before float() overflows
    return sec.float(key, default, **bounds)


def _pose(sec: Section, key: str) -> Pose:
    values = _vector(sec, key, 6)
    try:
        return Pose.from_sequence(values)
    except InputError as err:
        raise sec.error(key, str(err)) from err


def _point(item: Any, path: Path, where: str, listed: bool
           ) -> tuple[Point, tuple[str, int] | None]:
    """A point of the YAML list, and (name, line) if its measurement is to come from the
    group's point list (``measured_mm`` absent: ``null`` means not measured)."""
    sec = Section(item, path, where)
    name = sec.str("name")
    if not name.strip() or len(name) > 64:
        raise sec.error("name", f"expected a name of 1-64 characters, got {_short(name)}")
    from_list = listed and not sec.has("measured_mm")
    measured = None if from_list else _vector(sec, "measured_mm", 3, True)
    if listed and measured is not None:
        raise sec.error("measured_mm", "measured twice: here and in the group's point list "
                        "(measured:); give one")
    point = Point(name, _vector(sec, "nominal_mm", 3), measured)
    sec.finish()
    return point, ((name, getattr(item, "line", 0)) if from_list else None)


def _csv_points(sec: Section, key: str, base: Path) -> list[Point]:
    csv_path = base / sec.str(key)
    rows = read_point_csv(csv_path)
    return [Point(*row) for row in rows]


def _points(sec: Section, key: str, base: Path, exports: ListedExports,
            measured_key: str) -> tuple[Point, ...]:
    raw = sec.raw(key)
    listed = sec.has(measured_key)
    wanted: list[tuple[str, int]] = []
    if isinstance(raw, str) and not listed:
        points = _csv_points(sec, key, base)
    elif isinstance(raw, (str, dict)):  # nominals in a point list of their own
        nominal = exports.read(sec, key)
        points = [Point(p.short_name, p.measured_mm, None) for p in nominal.points]
        wanted = [(p.short_name, nominal_line(sec, key)) for p in nominal.points]
    elif isinstance(raw, list):
        parsed = [_point(item, sec.path, f"{sec.where}.{key}[{i}]", listed)
                  for i, item in enumerate(raw)]
        points = [p for p, _ in parsed]
        wanted = [w for _, w in parsed if w is not None]
    else:
        raise sec.error(key, f"expected a list of points or a CSV file name, got {_short(raw)}")
    if len(points) > MAX_POINTS:
        raise sec.error(key, f"{len(points)} points, at most {MAX_POINTS}")
    seen: set[str] = set()
    for p in points:
        if p.name in seen:
            raise sec.error(key, f"duplicate point name {p.name!r}")
        seen.add(p.name)
    if listed:
        points = exports.fill(sec, measured_key, points, wanted)
    return tuple(points)


def nominal_line(sec: Section, key: str) -> int:
    """The line of ``key`` in the measurement file."""
    return getattr(sec.data, "key_lines", {}).get(key, 0)


def _instrument(sec: Section, base: Path, exports: ListedExports
                ) -> tuple[str, Accuracy, tuple[float, ...] | None, tuple[Point, ...]]:
    name = sec.str("name", "")
    acc = sec.section("accuracy")
    accuracy = Accuracy(
        fixed_um=_scalar(acc, "fixed_um", minval=0.0, maxval=1e4),
        per_m_um=_scalar(acc, "per_m_um", 0.0, minval=0.0, maxval=1e4),
        coverage_factor=_scalar(acc, "coverage_factor", 1.0, minval=0.5, maxval=5.0),
    )
    acc.finish()
    if accuracy.fixed_um == 0.0 and accuracy.per_m_um == 0.0:
        raise acc.error("fixed_um", "a stated accuracy of zero cannot weight a fit")
    if sec.has("pose") == sec.has("reference_points"):
        raise sec.error("pose", "give exactly one of pose (the instrument frame in the world "
                        "frame) or reference_points (world points it is fitted from)")
    pose = _vector(sec, "pose", 6) if sec.has("pose") else None  # any attitude, ±90° pitch too
    refs = (_points(sec, "reference_points", base, exports, "reference_measured")
            if sec.has("reference_points") else ())
    sec.finish()
    return name, accuracy, pose, refs


def load_measurement(path: str | Path) -> Measurement:
    """Load and check a measurement file.

    Args:
        path: the YAML file (format in docs/fitting.md).

    Returns:
        The frozen Measurement.

    Raises:
        ConfigError: unreadable, binary or malformed file, nesting too deep, an unknown or
            missing key, a value of the wrong shape, not finite or out of range.
    """
    path = Path(path)
    top = Section(load_yaml_mapping(path, "measurement file"), path, "")
    fmt = top.str("format")
    if fmt != FORMAT:
        raise top.error("format", f"expected {FORMAT!r}, got {_short(fmt)}")
    base = path.parent
    exports = ListedExports(base, str(path))
    name, accuracy, instrument_pose, refs = _instrument(top.section("instrument"), base,
                                                        exports)
    mating = top.section("mating")
    contact = _pose(mating, "contact_pose")
    mating_points = _points(mating, "points", base, exports, "measured")
    mating.finish()
    moving = top.section("moving")
    moving_points = _points(moving, "points", base, exports, "measured")
    moving.finish()
    exports.finish()
    docking = top.section("docking")
    standoff_mm = _scalar(docking, "standoff_mm", minval=0.0, maxval=1000.0)
    insertion = Insertion(docking.str("insertion", choices=[i.value for i in Insertion]))
    docking.finish()
    top.finish()
    return Measurement(
        source=str(path), instrument=name, accuracy=accuracy, instrument_pose=instrument_pose,
        reference_points=refs, mating_points=mating_points, contact_pose=contact,
        moving_points=moving_points, standoff_mm=standoff_mm, insertion=insertion,
    )
