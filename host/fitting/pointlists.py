"""Measured point lists as tracker software exports them: ``name,x,y,z`` (docs/fitting.md).

A point list is read as it comes: comma-, semicolon-, tab- or whitespace-separated (the
separator of the first data line, then the same on every line), an optional header line that
names the columns and may state the unit (``X [mm]``, ``x (m)``, ``x_in``), an optional
UTF-8 byte-order mark, CRLF or LF line ends, blank lines, and comment lines (``#`` or ``//``,
where a ``unit: mm`` / ``units = meters`` also states the unit). Names may be hierarchical
(``Job::Moving::S1``): a nominal ``S1`` matches the one exported name whose last ``::`` part is
``S1``. Every coordinate becomes mm. Any refusal is one ConfigError naming file and line.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path

from dockctl.host.configuration.text_files import read_text_file
from dockctl.host.errors import ConfigError

MM_PER_UNIT = {"mm": 1.0, "m": 1000.0, "in": 25.4}
"""The units a point list may be written in, mm per unit."""

_UNIT_WORDS = {"mm": "mm", "millimeter": "mm", "millimeters": "mm", "millimetre": "mm",
               "millimetres": "mm", "m": "m", "meter": "m", "meters": "m", "metre": "m",
               "metres": "m", "in": "in", "inch": "in", "inches": "in"}
_UNIT_IN_HEADER = re.compile(r"(?:\[|\()\s*([a-z]+)\s*(?:\]|\))|_([a-z]+)$")
_UNIT_IN_COMMENT = re.compile(r"\bunits?\s*[:=]\s*([a-z]+)", re.IGNORECASE)
_NAME_COLUMNS = {"name", "point", "pointname", "point name", "point_name", "id", "label",
                 "target"}
MAX_COORD_MM = 1e6
MAX_NAME = 128


@dataclass(frozen=True)
class ListedPoint:
    """One exported point: its full name, its coordinates in mm, its file line."""

    name: str
    measured_mm: tuple[float, float, float]
    line: int

    @property
    def short_name(self) -> str:
        """The last part of a hierarchical name (``A::B::S1`` -> ``S1``)."""
        return self.name.rsplit("::", 1)[-1].strip()


@dataclass(frozen=True)
class PointList:
    """A parsed point list: its points, the unit they were written in."""

    path: Path
    points: tuple[ListedPoint, ...]
    unit: str


def _unit_word(word: str, where: str) -> str:
    unit = _UNIT_WORDS.get(word.strip().lower())
    if unit is None:
        raise ConfigError(f"{where}: unit {word!r} is not one of mm, m, in")
    return unit


def _split(line: str, sep: str | None) -> list[str]:
    if sep is None:
        return line.split()
    return [c.strip() for c in next(csv.reader([line], delimiter=sep, skipinitialspace=True))]


def _separator(line: str) -> str | None:
    for sep in ("\t", ",", ";"):
        if sep in line:
            return sep
    return None  # whitespace


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _header_columns(cells: list[str], where: str) -> tuple[tuple[int, int, int, int], str | None]:
    """(name, x, y, z column indices, unit stated in the header or None)."""
    lowered = [c.strip().lower() for c in cells]
    index: dict[str, int] = {}
    units = set()
    for i, cell in enumerate(lowered):
        match = _UNIT_IN_HEADER.search(cell)
        base = _UNIT_IN_HEADER.sub("", cell).strip()
        if base in _NAME_COLUMNS and "name" not in index:
            index["name"] = i
        elif base in ("x", "y", "z") and base not in index:
            index[base] = i
            if match:
                units.add(_unit_word(match.group(1) or match.group(2), where))
    missing = [c for c in ("name", "x", "y", "z") if c not in index]
    if missing:
        raise ConfigError(f"{where}: header has no {', '.join(missing)} column "
                          f"(expected name, x, y, z; got {', '.join(cells)})")
    if len(units) > 1:
        raise ConfigError(f"{where}: the header states more than one unit ({', '.join(units)})")
    return (index["name"], index["x"], index["y"], index["z"]), next(iter(units), None)


def _coordinate(text: str, unit: str | None, where: str, name: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{where}: point {name}: not a number: {text[:40]!r}") from None
    if not math.isfinite(value) or abs(value) * MM_PER_UNIT.get(unit or "mm", 1) > MAX_COORD_MM:
        raise ConfigError(f"{where}: point {name}: {text[:40]} is not a finite coordinate "
                          "within ±1 km")
    return value


def read_point_list(path: Path, unit: str | None = None) -> PointList:
    """Read a measured point list (the formats in the module docstring), coordinates in mm.

    Args:
        path: the exported file.
        unit: the unit the measurement file states for it (mm, m, in), or None.

    Raises:
        ConfigError: unreadable or not a regular UTF-8 file, a row without name and three
            numbers, a duplicate name, no unit stated (or two different ones), naming the
            file, the line and the point.
    """
    text = read_text_file(path, "point list").removeprefix("\ufeff")
    stated: dict[str, int] = {}  # unit -> line that states it
    columns, sep, rows = None, None, []
    for line_no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        where = f"{path}:{line_no}"
        if not line:
            continue
        if line.startswith(("#", "//")):
            found = _UNIT_IN_COMMENT.search(line)
            if found:
                stated.setdefault(_unit_word(found.group(1), where), line_no)
            continue
        if sep is None and not rows and columns is None:
            sep = _separator(line)
        cells = _split(line, sep)
        if columns is None and not rows and not all(_is_number(c) for c in cells[1:4]):
            columns, header_unit = _header_columns(cells, where)
            if header_unit:
                stated.setdefault(header_unit, line_no)
            continue
        rows.append((line_no, cells))
    if unit is not None:
        stated.setdefault(_unit_word(unit, f"{path}"), 0)
    if len(stated) > 1:
        lines = ", ".join(f"{u} (line {n})" if n else f"{u} (the measurement file)"
                          for u, n in stated.items())
        raise ConfigError(f"{path}: the unit is stated twice, differently: {lines}")
    if not stated:
        raise ConfigError(f"{path}: the unit is not stated: give it in the header (X [mm]), "
                          "a comment (# unit: mm) or the measurement file (unit: mm)")
    the_unit = next(iter(stated))
    return PointList(path, _points(path, rows, columns, the_unit), the_unit)


def _points(path: Path, rows: list[tuple[int, list[str]]],
            columns: tuple[int, int, int, int] | None, unit: str) -> tuple[ListedPoint, ...]:
    cols = columns or (0, 1, 2, 3)
    seen: dict[str, int] = {}
    out = []
    for line_no, cells in rows:
        where = f"{path}:{line_no}"
        if columns is None and len(cells) != 4 or len(cells) <= max(cols):
            raise ConfigError(f"{where}: expected name, x, y, z; got {len(cells)} fields")
        name = cells[cols[0]].strip()
        if not name or len(name) > MAX_NAME:
            raise ConfigError(f"{where}: expected a point name of 1-{MAX_NAME} characters")
        if name in seen:
            raise ConfigError(f"{where}: point {name} is listed twice (first on line "
                              f"{seen[name]})")
        seen[name] = line_no
        scale = MM_PER_UNIT[unit]
        xyz = tuple(_coordinate(cells[c], unit, where, name) * scale for c in cols[1:])
        out.append(ListedPoint(name, xyz, line_no))  # type: ignore[arg-type]
    if not out:
        raise ConfigError(f"{path}: no points listed")
    return tuple(out)


def match_points(listed: PointList, wanted: list[tuple[str, int]],
                 yaml_path: str) -> dict[str, ListedPoint]:
    """The listed point of each wanted nominal name (exact, else the unique last ``::`` part).

    Args:
        listed: the point list.
        wanted: (nominal name, its line in the measurement file) of every point to find.
        yaml_path: the measurement file, for messages.

    Raises:
        ConfigError: a wanted name not listed, or matched by more than one listed name.
    """
    exact = {p.name: p for p in listed.points}
    by_short: dict[str, list[ListedPoint]] = {}
    for p in listed.points:
        by_short.setdefault(p.short_name, []).append(p)
    out = {}
    for name, line in wanted:
        found = [exact[name]] if name in exact else by_short.get(name, [])
        if not found:
            raise ConfigError(f"{yaml_path}:{line}: point {name} is not in {listed.path} "
                              "(give it measured_mm: null if it was not measured)")
        if len(found) > 1:
            names = ", ".join(f"{p.name} (line {p.line})" for p in found)
            raise ConfigError(f"{yaml_path}:{line}: point {name} matches more than one name "
                              f"in {listed.path}: {names}")
        out[name] = found[0]
    return out
