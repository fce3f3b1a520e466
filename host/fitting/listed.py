"""A measurement file's ``measured:`` point lists: each read once, matched to the nominals by
name, every listed point accounted for (docs/fitting.md, "Tracker point lists")."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from dockctl.host.configuration.yaml_files import Section
from dockctl.host.errors import ConfigError
from dockctl.host.fitting.pointlists import MM_PER_UNIT, PointList, match_points, read_point_list


class ListedExports:
    """The point lists one measurement file names (a file may serve several groups)."""

    def __init__(self, base: Path, yaml_path: str) -> None:
        self.base = base
        self.yaml_path = yaml_path
        self._lists: dict[Path, PointList] = {}
        self._used: dict[Path, set[str]] = {}

    def read(self, sec: Section, key: str) -> PointList:
        """The point list named by ``key`` (``file.csv`` or ``{file: file.csv, unit: m}``)."""
        raw = sec.raw(key)
        unit = None
        if isinstance(raw, dict):
            spec = sec.section(key)
            name = spec.str("file")
            unit = spec.str("unit", None, choices=MM_PER_UNIT) if spec.has("unit") else None
            spec.finish()
        elif isinstance(raw, str):
            name = raw
        else:
            raise sec.error(key, "expected a point list file name or {file: F, unit: mm|m|in}")
        path = (self.base / name).resolve()
        if path not in self._lists:
            self._lists[path] = read_point_list(path, unit)
            self._used[path] = set()
        elif unit is not None and self._lists[path].unit != unit:
            raise sec.error(key, f"{name} is read in {self._lists[path].unit} elsewhere")
        return self._lists[path]

    def fill(self, sec: Section, key: str, points: list[Any], wanted: list[tuple[str, int]]
             ) -> list[Any]:
        """``points`` with the measured coordinates of the ``wanted`` names from the list."""
        listed = self.read(sec, key)
        found = match_points(listed, wanted, self.yaml_path)
        self._used[listed.path].update(p.name for p in found.values())
        return [replace(p, measured_mm=found[p.name].measured_mm) if p.name in found else p
                for p in points]

    def finish(self) -> None:
        """Refuse a listed point that no nominal of the measurement file matched."""
        for path, listed in self._lists.items():
            for p in listed.points:
                if p.name not in self._used[path]:
                    raise ConfigError(f"{path}:{p.line}: point {p.name} matches no nominal "
                                      f"point of {self.yaml_path}")
