"""Study files: a grid of scenarios × mechanisms × algorithms × seeds × budgets × switches.

Format (YAML, read by the project's strict loader: unknown keys and duplicates are refused
with file:line:key)::

    name: paper replication              # optional
    scenarios: [../scenarios/paper.yaml] # relative to this file; at least one
    mechanisms: [../mechanism-paper-model.yaml]   # optional: default each scenario's own
    algorithms: [lcssa, ssa]             # lcssa, ssa, nsga2
    seeds: 0-19                          # "A-B" (inclusive) or a list of integers
    budgets:                             # at least one
      - {population: 300, iterations: 500}
    seeding: [ruckig, none]              # optional, default [ruckig]
    archive_size: [0]                    # optional, default [100]; 0 = unbounded
    t_max_s: [450]                       # optional, default [450]
    select: average                      # optional: the rule for the selected point
    weights: [1, 1, 1]                   # optional
    docks: {...}                         # optional: dock tasks (host/study/docks.py)

A study with a ``docks:`` section may leave out the plan grid (``scenarios``, ``algorithms``,
``seeds``, ``budgets``): it is then docks only.

Every scenario must be reachable on every mechanism it is paired with (checked on load, one
line naming the joint). ``cells()`` expands the grid in a fixed order.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from pathlib import Path

from dockctl.host.configuration.yaml_files import Section, load_yaml_mapping
from dockctl.host.errors import ConfigError, InputError, ReachError
from dockctl.host.optimise import AlgorithmName
from dockctl.host.optimise.selection import parse_select
from dockctl.host.planning.kinematics import check_move_reachable
from dockctl.host.planning.mechanism import load_mechanism
from dockctl.host.planning.scenario import load_scenario
from dockctl.host.study.cell import Cell
from dockctl.host.study.docks import DockCell, DockGrid, parse_docks

MAX_SEED = 2**32 - 1
MAX_POPULATION = 100_000
MAX_ITERATIONS = 100_000
MAX_CELLS = 100_000
SEEDINGS = ("ruckig", "none")
PLAN_KEYS = ("scenarios", "mechanisms", "algorithms", "seeds", "budgets", "seeding",
             "archive_size", "t_max_s", "select", "weights")


@dataclass(frozen=True)
class Budget:
    """One optimiser budget."""

    population: int
    iterations: int


@dataclass(frozen=True)
class Study:
    """A parsed study file (paths resolved, every value checked)."""

    name: str
    source: str
    scenarios: tuple[Path, ...]
    mechanisms: tuple[Path | None, ...]
    algorithms: tuple[str, ...]
    seeds: tuple[int, ...]
    budgets: tuple[Budget, ...]
    seeding: tuple[str, ...]
    archive_sizes: tuple[int, ...]
    t_max_s: tuple[float, ...]
    select: str
    weights: tuple[float, float, float]
    docks: DockGrid | None = None
    dock_population: int | None = None
    dock_iterations: int | None = None

    def dock_cells(self) -> list[DockCell]:
        """Every dock task (none without a ``docks:`` section)."""
        if self.docks is None:
            return []
        return self.docks.cells(self.dock_population, self.dock_iterations)

    def cells(self) -> list[Cell]:
        """Every plan cell of the grid, in a fixed order (scenario, mechanism, algorithm,
        budget, seeding, archive, t_max, seed)."""
        out = []
        for sc, mech, algo, budget, seeding, archive, t_max, seed in itertools.product(
                self.scenarios, self.mechanisms, self.algorithms, self.budgets, self.seeding,
                self.archive_sizes, self.t_max_s, self.seeds):
            out.append(Cell(scenario=str(sc), mechanism=str(mech) if mech else "",
                            algorithm=algo, seed=seed, population=budget.population,
                            iterations=budget.iterations, seeding=seeding, archive_size=archive,
                            t_max_s=t_max, select=self.select, weights=self.weights))
        return out


def parse_seeds(value: object, where: str = "seeds") -> tuple[int, ...]:
    """``"A-B"`` (inclusive), an integer, or a list of integers -> sorted unique seeds.

    Raises:
        InputError: anything else, an empty range, or a seed outside 0..2**32-1.
    """
    if isinstance(value, str):
        a, sep, b = value.partition("-")
        try:
            lo, hi = int(a), int(b if sep else a)
        except ValueError:
            raise InputError(
                f"{where}: expected A-B or a list of integers, got {value!r}") from None
        seeds = list(range(lo, hi + 1))
    elif isinstance(value, int) and not isinstance(value, bool):
        seeds = [value]
    elif isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool)
                                         for v in value):
        seeds = list(value)
    else:
        raise InputError(f"{where}: expected A-B or a list of integers, got {value!r}")
    if not seeds:
        raise InputError(f"{where}: {value!r} is an empty range")
    bad = [s for s in seeds if not 0 <= s <= MAX_SEED]
    if bad:
        raise InputError(f"{where}: seed {bad[0]} is outside 0..{MAX_SEED}")
    return tuple(sorted(set(seeds)))


def _nonempty(sec: Section, key: str, default: object = ...) -> list:
    values = sec.list(key, default)
    if not values:
        raise sec.error(key, "empty list: the grid has no cells")
    return values


def _paths(sec: Section, key: str, base: Path) -> tuple[Path, ...]:
    out = []
    for v in _nonempty(sec, key):
        if not isinstance(v, str):
            raise sec.error(key, f"expected file paths, got {v!r}")
        p = (base / v).resolve()
        if not p.is_file():
            raise sec.error(key, f"{v!r} not found ({p})")
        out.append(p)
    return tuple(out)


def _choices(sec: Section, key: str, allowed: tuple[str, ...], default: list) -> tuple[str, ...]:
    values = _nonempty(sec, key, default)
    for v in values:
        if v not in allowed:
            raise sec.error(key, f"{v!r} is not one of {', '.join(allowed)}")
    return tuple(values)


def _budgets(sec: Section) -> tuple[Budget, ...]:
    out = []
    for i, item in enumerate(_nonempty(sec, "budgets")):
        b = Section(item, sec.path, f"budgets[{i}]")
        pop = b.int("population", minval=4)
        its = b.int("iterations", minval=1)
        if pop > MAX_POPULATION or its > MAX_ITERATIONS:
            raise b.error("population", f"population <= {MAX_POPULATION} and iterations <= "
                          f"{MAX_ITERATIONS} please, got {pop} x {its}")
        b.finish()
        out.append(Budget(pop, its))
    return tuple(out)


def _numbers(sec: Section, key: str, default: list, low: float, high: float,
             integer: bool = False) -> tuple:
    values = _nonempty(sec, key, default)
    for v in values:
        ok_type = isinstance(v, int) if integer else isinstance(v, (int, float))
        if isinstance(v, bool) or not ok_type or not math.isfinite(v) or not low <= v <= high:
            raise sec.error(key, f"expected {'integers' if integer else 'numbers'} in "
                            f"[{low:g}, {high:g}], got {v!r}")
    return tuple(int(v) if integer else float(v) for v in values)


def load_study(path: str | Path) -> Study:
    """Read and check a study file (see the module docstring).

    Raises:
        ConfigError: malformed YAML, an unknown key, an empty grid, a bad value, a missing
            file, or a scenario unreachable on a mechanism (naming the joint).
    """
    path = Path(path)
    top = Section(load_yaml_mapping(path), path, "")
    base = path.parent
    name = top.str("name", path.stem)
    docks = parse_docks(top.section("docks"), base) if top.has("docks") else None
    if docks is not None and not any(top.has(k) for k in PLAN_KEYS):
        top.finish()
        return Study(name, str(path), (), (None,), (), (), (), (), (), (), "average",
                     (1.0, 1.0, 1.0), docks)
    scenarios = _paths(top, "scenarios", base)
    mechanisms: tuple[Path | None, ...] = (
        _paths(top, "mechanisms", base) if top.has("mechanisms") else (None,))
    known = tuple(a.value for a in AlgorithmName)
    algorithms = _choices(top, "algorithms", known, ...)
    try:
        seeds = parse_seeds(top.raw("seeds"))
    except InputError as err:
        raise top.error("seeds", str(err)) from err
    budgets = _budgets(top)
    seeding = _choices(top, "seeding", SEEDINGS, ["ruckig"])
    archive = _numbers(top, "archive_size", [100], 0, 100_000, integer=True)
    if any(0 < a < 3 for a in archive):
        raise top.error("archive_size", "0 (unbounded) or >= 3 (one per objective)")
    t_max = _numbers(top, "t_max_s", [450.0], 1e-3, 86_400.0)
    select = top.str("select", "average")
    try:
        parse_select(select)
    except ValueError as err:
        raise top.error("select", str(err)) from err
    weights = _numbers(top, "weights", [1.0, 1.0, 1.0], 0.0, 1e6)
    if len(weights) != 3 or not any(weights):
        raise top.error("weights", "expected three numbers >= 0, not all zero")
    top.finish()
    study = Study(name, str(path), scenarios, mechanisms, algorithms, seeds, budgets, seeding,
                  archive, t_max, select, weights, docks)  # type: ignore[arg-type]
    _check_reachable(study)
    if len(study.cells()) > MAX_CELLS:
        raise ConfigError(f"{path}: {len(study.cells())} cells, more than {MAX_CELLS}")
    return study


def _check_reachable(study: Study) -> None:
    for sc_path in study.scenarios:
        sc = load_scenario(sc_path)
        for mech_path in study.mechanisms:
            mech = load_mechanism(mech_path or sc.mechanism_path)  # None: the default
            try:
                check_move_reachable(mech, sc.start_pose.as_array(), sc.goal_pose.as_array())
            except ReachError as err:
                raise ConfigError(f"{study.source}: scenario {sc_path.name} is unreachable on "
                                  f"{Path(mech.source).name}: {err}") from err


def with_overrides(study: Study, seeds: tuple[int, ...] | None = None,
                   population: int | None = None, iterations: int | None = None,
                   repeats: int | None = None) -> Study:
    """The study with ``--seeds``, ``--population``, ``--iterations`` (plans and docks) and
    ``--repeats`` (docks) applied."""
    if seeds is not None and study.seeds:
        study = replace(study, seeds=seeds)
    if repeats is not None and study.docks is not None:
        study = replace(study, docks=replace(study.docks, repeats=repeats))
    if population is not None or iterations is not None:
        study = replace(study, dock_population=population, dock_iterations=iterations)
        study = replace(study, budgets=tuple(
            Budget(population or b.population, iterations or b.iterations)
            for b in study.budgets))
    return study
