"""Bad study files and overrides are refused before any cluster starts: one line, exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from study_helpers import SCENARIOS, write_study

from dockctl.host.cli import main
from dockctl.host.study.study_file import load_study, parse_seeds, with_overrides

CASES = {
    "unknown key": {"algoritms": "[lcssa]"},
    "empty algorithms": {"algorithms": "[]"},
    "empty scenarios": {"scenarios": "[]"},
    "empty budgets": {"budgets": "[]"},
    "empty seed range": {"seeds": "5-3"},
    "unknown algorithm": {"algorithms": "[pso]"},
    "unreachable scenario": {"scenarios": f"[{SCENARIOS / 'paper.yaml'}]"},
    "missing scenario": {"scenarios": "[nope.yaml]"},
    "unknown budget key": {"budgets": "[{population: 12, iterations: 4, generations: 3}]"},
    "population too small": {"budgets": "[{population: 2, iterations: 4}]"},
    "bad seeding": {"seeding": "[random]"},
    "bad select": {"select": "best"},
    "negative t_max": {"t_max_s": "[-1]"},
    "archive of two": {"archive_size": "[2]"},
    "malformed YAML": {"seeds": "[0, 1"},
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_study_file_exit_2_one_line(case: str, tmp_path: Path, capsys) -> None:
    study = write_study(tmp_path / "s.yaml", **CASES[case])
    out = tmp_path / "out"
    code = main(["study", str(study), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("dockctl study: "), err
    assert not out.exists()


def test_errors_name_file_line_and_key(tmp_path: Path) -> None:
    study = write_study(tmp_path / "s.yaml", algoritms="[lcssa]")
    with pytest.raises(Exception, match=r"s\.yaml:7: algoritms: unknown key"):
        load_study(study)
    unreachable = write_study(tmp_path / "u.yaml", scenarios=f"[{SCENARIOS / 'paper.yaml'}]")
    with pytest.raises(Exception, match=r"paper\.yaml is unreachable on mechanism\.yaml: J6 "):
        load_study(unreachable)


@pytest.mark.parametrize("args", [["--seeds", "3-1"], ["--seeds", "x"], ["--population", "2"],
                                  ["--population", "1e9"], ["--iterations", "0"],
                                  ["--workers", "0"], ["--scheduler", "localhost:8786"]])
def test_bad_overrides_exit_2(args: list[str], tmp_path: Path, capsys) -> None:
    study = write_study(tmp_path / "s.yaml")
    code = main(["study", str(study), "--out", str(tmp_path / "out"), *args])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_grid_and_overrides(tmp_path: Path) -> None:
    study = load_study(write_study(tmp_path / "s.yaml"))
    cells = study.cells()
    assert len(cells) == 8 and len({c.task_id for c in cells}) == 8
    assert [c.task_id for c in cells] == [c.task_id for c in load_study(
        write_study(tmp_path / "s.yaml")).cells()]  # ids are stable
    small = with_overrides(study, parse_seeds("4-6"), population=8, iterations=2)
    assert {c.seed for c in small.cells()} == {4, 5, 6}
    assert {(c.population, c.iterations) for c in small.cells()} == {(8, 2)}
    assert parse_seeds([3, 1, 3]) == (1, 3)


def test_the_paper_study_file_loads() -> None:
    study = load_study(SCENARIOS.parent / "studies" / "paper.yaml")
    assert study.algorithms == ("lcssa", "ssa") and study.seeding == ("ruckig", "none")
    assert study.archive_sizes == (500,) and len(study.seeds) == 20
    assert {(b.population, b.iterations) for b in study.budgets} == {(300, 500)}
    assert len(study.cells()) == 80


def test_study_verb_imports_light() -> None:
    """Building the CLI parser must not import dask or the planner (every verb pays for it)."""
    import subprocess
    import sys

    code = ("import sys, dockctl.host.cli.study; "
            "print([m for m in ('dask', 'distributed', 'matplotlib', 'pymoo', 'scipy') "
            "if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.strip()
    assert out == "[]"
