"""Dock tasks of a study: Table 5 on the virtual axes (the ``docks:`` section of a study file).

Format (inside a study file; paths relative to it)::

    docks:
      experiments: [../scenarios/table5-1.yaml, ...]   # scenarios: approach start, dock to goal
      mechanisms: [../mechanism-paper-model.yaml]       # optional: each scenario's own/default
      drive_config: virtual-drives-paper-model.yaml     # optional: the virtual drives' file
      machine: ../machine.yaml                          # optional: the machine file (--machine)
      repeats: 5                                        # docks of each experiment
      algorithm: lcssa                                  # how each dock plans (dockctl dock)
      population: 30
      iterations: 20
      seed: 0                                           # repeat r plans with seed + r
      t_max_s: 100
      select: [margins, average]                        # one rule or a list: every experiment
                                                        # docked with each (margins, average,
                                                        # fastest)

An experiment that a mechanism cannot reach is not an error here: its repeats are recorded as
``refused``, naming the joint (``reachability``), and the others run.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

from dockctl.host.errors import ReachError
from dockctl.host.configuration.yaml_files import Section

DOCK_ALGORITHMS = ("lcssa", "ssa", "nsga2")
DOCK_SELECT = ("margins", "average", "fastest")
MAX_REPEATS = 1000
MAX_DOCK_POPULATION = 5000
MAX_DOCK_ITERATIONS = 20000


@dataclass(frozen=True)
class DockCell:
    """One dock task: one repeat of one experiment on one mechanism.

    Attributes:
        scenario: the experiment's scenario file (absolute path).
        mechanism: the mechanism file, or "" for the scenario's own (else the default).
        drive_config: the virtual drives' file, or "" for the default.
        machine: the machine file, or "" for the default.
        repeat: 0-based repeat index.
        algorithm, population, iterations, seed, t_max_s, select: ``dockctl dock``'s planner.
    """

    scenario: str
    mechanism: str
    drive_config: str
    machine: str
    repeat: int
    algorithm: str
    population: int
    iterations: int
    seed: int
    t_max_s: float
    select: str
    kind: str = "dock"

    def as_dict(self) -> dict:
        """The cell as JSON-ready values."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> DockCell:
        """Inverse of ``as_dict``."""
        return cls(**d)

    @property
    def task_id(self) -> str:
        """A stable id: the hash of the cell's canonical JSON (same cell, same id)."""
        text = json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))
        return "d" + hashlib.sha256(text.encode()).hexdigest()[:15]

    @property
    def experiment(self) -> tuple[str, str]:
        """(scenario, mechanism): the repeats of one experiment share it."""
        return (self.scenario, self.mechanism)


@dataclass(frozen=True)
class DockGrid:
    """A parsed ``docks:`` section."""

    experiments: tuple[Path, ...]
    mechanisms: tuple[Path | None, ...]
    drive_config: Path | None
    machine: Path | None
    repeats: int
    algorithm: str
    population: int
    iterations: int
    seed: int
    t_max_s: float
    select: tuple[str, ...]

    def cells(self, population: int | None = None, iterations: int | None = None
              ) -> list[DockCell]:
        """Every dock task, in a fixed order (experiment, mechanism, rule, repeat); ``population``
        and ``iterations`` override the section's (``--population``, ``--iterations``)."""
        return [DockCell(scenario=str(sc), mechanism=str(mech) if mech else "",
                         drive_config=str(self.drive_config) if self.drive_config else "",
                         machine=str(self.machine) if self.machine else "",
                         repeat=r, algorithm=self.algorithm,
                         population=population or self.population,
                         iterations=iterations or self.iterations, seed=self.seed + r,
                         t_max_s=self.t_max_s, select=rule)
                for sc in self.experiments for mech in self.mechanisms
                for rule in self.select for r in range(self.repeats)]


def _file(sec: Section, key: str, base: Path, value: object) -> Path:
    if not isinstance(value, str):
        raise sec.error(key, f"expected a file path, got {value!r}")
    p = (base / value).resolve()
    if not p.is_file():
        raise sec.error(key, f"{value!r} not found ({p})")
    return p


def _files(sec: Section, key: str, base: Path) -> tuple[Path, ...]:
    values = sec.list(key)
    if not values:
        raise sec.error(key, "empty list: no dock experiments")
    return tuple(_file(sec, key, base, v) for v in values)


def parse_docks(sec: Section, base: Path) -> DockGrid:
    """Read a ``docks:`` section (see the module docstring).

    Raises:
        ConfigError: an unknown key, an empty list, a bad value or a missing file.
    """
    experiments = _files(sec, "experiments", base)
    mechanisms: tuple[Path | None, ...] = (
        _files(sec, "mechanisms", base) if sec.has("mechanisms") else (None,))
    drive = (_file(sec, "drive_config", base, sec.raw("drive_config"))
             if sec.has("drive_config") else None)
    machine = (_file(sec, "machine", base, sec.raw("machine"))
               if sec.has("machine") else None)
    repeats = sec.int("repeats", minval=1)
    if repeats > MAX_REPEATS:
        raise sec.error("repeats", f"at most {MAX_REPEATS}, got {repeats}")
    algorithm = sec.str("algorithm", "lcssa", choices=DOCK_ALGORITHMS)
    population = sec.int("population", 30, minval=4)
    iterations = sec.int("iterations", 20, minval=1)
    if population > MAX_DOCK_POPULATION or iterations > MAX_DOCK_ITERATIONS:
        raise sec.error("population", f"population <= {MAX_DOCK_POPULATION} and iterations <= "
                        f"{MAX_DOCK_ITERATIONS} please, got {population} x {iterations}")
    seed = sec.int("seed", 0, minval=0)
    if seed + repeats - 1 > 2**32 - 1:
        raise sec.error("seed", f"seed + repeats - 1 must be <= {2**32 - 1}")
    t_max_s = sec.float("t_max_s", 100.0, above=0.0, maxval=3600.0)
    select = _rules(sec)
    sec.finish()
    return DockGrid(experiments, mechanisms, drive, machine, repeats, algorithm, population,
                    iterations, seed, t_max_s, select)


def _rules(sec: Section) -> tuple[str, ...]:
    """``select``: one rule or a non-empty list of distinct rules (default margins)."""
    if not sec.has("select"):
        return ("margins",)
    value = sec.raw("select")
    rules = value if isinstance(value, list) else [value]
    if not rules or len(set(map(str, rules))) != len(rules) or not all(
            isinstance(r, str) and r in DOCK_SELECT for r in rules):
        raise sec.error("select", f"expected one of {', '.join(DOCK_SELECT)} or a list of "
                        f"distinct ones, got {value!r}")
    return tuple(rules)


def reachability(cell: DockCell) -> str | None:
    """Why ``cell``'s experiment cannot be docked on its mechanism (naming the joint), or None.

    Both poses are checked: the approach goes from the homed zero pose to the start pose, the
    dock from there to the goal.
    """
    from dockctl.host.planning.kinematics import check_move_reachable
    from dockctl.host.planning.mechanism import load_mechanism
    from dockctl.host.planning.scenario import load_scenario

    sc = load_scenario(cell.scenario)
    mech = load_mechanism(cell.mechanism or sc.mechanism_path)  # None: the default
    try:
        check_move_reachable(mech, sc.start_pose.as_array(), sc.goal_pose.as_array())
    except ReachError as err:
        return (f"{Path(cell.scenario).name} is unreachable on {Path(mech.source).name}: "
                f"{err}")
    return None
