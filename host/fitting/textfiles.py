"""Plain-text inputs of the measurement file: the YAML pre-check and CSV point lists."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from dockctl.host.configuration.yaml_files import MAX_FILE_BYTES
from dockctl.host.configuration.yaml_files import precheck_yaml as _precheck
from dockctl.host.errors import ConfigError

MAX_COORD_MM = 1e6  # 1 km: anything larger is a unit mistake, not a measurement
CSV_HEADER = ("name", "nominal_x_mm", "nominal_y_mm", "nominal_z_mm",
              "measured_x_mm", "measured_y_mm", "measured_z_mm")

PointRow = tuple[str, tuple[float, float, float], tuple[float, float, float] | None]


def _read_bounded(path: Path) -> bytes:
    """At most MAX_FILE_BYTES + 1 bytes (``/dev/zero`` must not fill the memory)."""
    with path.open("rb") as f:
        return f.read(MAX_FILE_BYTES + 1)


def precheck_yaml(path: Path) -> None:
    """Refuse what would make the YAML parser slow or crash before it sees it (the project's
    common check, :func:`dockctl.host.configuration.yaml_files.precheck_yaml`)."""
    try:
        path.stat()
    except OSError:
        return  # the YAML loader reports it
    _precheck(path, "measurement file")


def read_point_csv(csv_path: Path) -> list[PointRow]:
    """The rows of a point-list CSV file: (name, nominal_mm, measured_mm or None).

    Raises:
        OSError, UnicodeDecodeError: unreadable or not UTF-8 (the caller names the key).
        ConfigError: too large, a wrong header, a short row, an empty or long name, a cell
            that is not a finite number within ±1 km (naming the file and line).
    """
    data = _read_bounded(csv_path)
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f"{csv_path}: more than {MAX_FILE_BYTES} bytes")
    rows = list(csv.reader(data.decode("utf-8").splitlines()))
    if not rows or tuple(c.strip() for c in rows[0]) != CSV_HEADER:
        raise ConfigError(f"{csv_path}:1: header must be {','.join(CSV_HEADER)}")
    points = []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(CSV_HEADER):
            raise ConfigError(f"{csv_path}:{line}: expected {len(CSV_HEADER)} fields, "
                              f"got {len(row)}")
        cells = [c.strip() for c in row]
        if not cells[0] or len(cells[0]) > 64:
            raise ConfigError(f"{csv_path}:{line}: expected a name of 1-64 characters")
        try:
            nominal = tuple(_csv_float(c) for c in cells[1:4])
            measured = (None if all(c == "" for c in cells[4:7])
                        else tuple(_csv_float(c) for c in cells[4:7]))
        except ValueError as err:
            raise ConfigError(f"{csv_path}:{line}: {cells[0]!r}: {err}") from None
        points.append((cells[0], nominal, measured))
    return points


def _csv_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"not a number: {text[:40]!r}") from None
    if not math.isfinite(value) or abs(value) > MAX_COORD_MM:
        raise ValueError(f"must be a finite number within ±{MAX_COORD_MM:g}, got {text}")
    return value
