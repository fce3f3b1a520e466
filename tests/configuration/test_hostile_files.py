"""Every file kind the CLI reads refuses every hostile file in one line, exit 2, quickly, before
anything moves and without writing any output: each kind x each case, as the CLI runs.

The kinds: scenario, mechanism, machine, virtual drives (embedded, and the drives' own
process), measurement, study, and a measurement's tracker point list. Wall time is that of the
one command (Python start-up included), bounded generously for a loaded 2-core machine and
printed (``pytest -s``) so that the numbers can be read.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import pytest

from hostile import YAML_CASES, Valid, write_case

DOCKCTL = str(Path(sys.executable).with_name("dockctl"))
WALL_BOUND_S = 5.0  # an input check: about 1 s when quiet, generous for a loaded machine


@dataclass(frozen=True)
class Kind:
    """A file kind: the packaged file that is spoilt, the number in it, the command."""

    name: str
    relative: str
    anchor: str  # text holding the number to spoil
    key: str
    argv: tuple[str, ...]  # "{file}" is the hostile file
    number: str = ""  # the number inside anchor (default: all of it)


KINDS = (
    Kind("scenario", "scenarios/demo.yaml", "500.19", "start_pose",
         ("plan", "--scenario", "{file}", "--out", "out")),
    Kind("mechanism", "mechanism.yaml", "-1150.0", "stage1_x_mm",
         ("fit", "configs/measurements/demo.yaml", "--mechanism", "{file}")),
    Kind("machine", "machine.yaml", "period_s: 0.01", "period_s",
         ("home", "--machine", "{file}"), number="0.01"),
    Kind("virtual drives (embedded)", "virtual-drives.yaml", "23.4",
         "axes.J1.initial_position_mm", ("home", "--drive-config", "{file}")),
    Kind("virtual drives (process)", "virtual-drives.yaml", "23.4",
         "axes.J1.initial_position_mm",
         ("virtual-axes", "--interface", "virtual", "--drive-config", "{file}")),
    Kind("measurement", "measurements/demo.yaml", "20.0", "docking.standoff_mm",
         ("fit", "{file}")),
    Kind("study", "studies/table5.yaml", "repeats: 5", "docks.repeats",
         ("study", "{file}", "--out", "out"), number="5"),
)


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    """A working directory with a copy of the packaged configs (their relative references)."""
    src = resources.files("dockctl.configs")
    shutil.copytree(str(src), tmp_path / "configs", ignore=shutil.ignore_patterns("__*"))
    return tmp_path


def _run(argv: list[str], cwd: Path) -> tuple[subprocess.CompletedProcess, float]:
    start = time.monotonic()
    proc = subprocess.run([DOCKCTL, *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=60, stdin=subprocess.DEVNULL)
    return proc, time.monotonic() - start


def _check_refusal(proc, wall_s: float, shown: Path, line: int | None, fragment: str,
                   cwd: Path, before: set[str]) -> None:
    err = proc.stderr.strip()
    print(f"\n{wall_s:.2f} s (load {os.getloadavg()[0]:.1f}): {err}")
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    where = f"{shown}:{line}:" if line is not None else f"{shown}:"
    assert where in err, (where, err)
    assert fragment in err, (fragment, err)
    assert wall_s < WALL_BOUND_S, f"{wall_s:.2f} s"
    assert proc.stdout == ""
    written = {str(p.relative_to(cwd)) for p in cwd.rglob("*") if p.is_file()} - before
    assert not written, f"output written: {written}"


@pytest.mark.parametrize("case", YAML_CASES)
@pytest.mark.parametrize("kind", KINDS, ids=[k.name for k in KINDS])
def test_hostile_file_refused(kind: Kind, case: str, workdir: Path) -> None:
    target = workdir / "configs" / kind.relative
    valid = Valid(target.read_text(encoding="utf-8"), kind.anchor, kind.key, kind.number)
    target.unlink()
    shown, line, fragment = write_case(case, valid, target)
    before = {str(p.relative_to(workdir)) for p in workdir.rglob("*") if p.is_file()}
    argv = [a.replace("{file}", str(shown)) for a in kind.argv]
    proc, wall_s = _run(argv, workdir)
    _check_refusal(proc, wall_s, shown, line, fragment, workdir, before)
