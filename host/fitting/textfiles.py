"""Plain-text inputs of the measurement file: the YAML pre-check and CSV point lists."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from dockctl.host.configuration.text_files import read_text_file
from dockctl.host.errors import ConfigError

MAX_COORD_MM = 1e6  # 1 km: anything larger is a unit mistake, not a measurement
CSV_HEADER = ("name", "nominal_x_mm", "nominal_y_mm", "nominal_z_mm",
              "measured_x_mm", "measured_y_mm", "measured_z_mm")

PointRow = tuple[str, tuple[float, float, float], tuple[float, float, float] | None]


def read_point_csv(csv_path: Path) -> list[PointRow]:
    """The rows of a point-list CSV file: (name, nominal_mm, measured_mm or None).

    Raises:
        ConfigError: missing, not a regular file, too large, not UTF-8, a wrong header, a
            short row, an empty or long name, a cell that is not a finite number within
            ±1 km (naming the file and line).
    """
    rows = list(csv.reader(read_text_file(csv_path, "point list").splitlines()))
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
