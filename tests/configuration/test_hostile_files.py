"""Every file kind the CLI reads refuses every hostile file in one line, exit 2, quickly, before
anything moves and without writing any output: each kind x each case, as the CLI runs.

The kinds: scenario, mechanism, machine, virtual drives (embedded, and the drives' own
process), measurement, study, and a measurement's tracker point list. What is bounded is the
CPU time the one command used (Python start-up included): an expanded alias bomb or a parse of
a huge file costs CPU whatever else runs, while a busy machine only delays the command. A
hang (a FIFO read) is caught by the wall-clock timeout. Both are printed (``pytest -s``).
"""

from __future__ import annotations

import os
import resource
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
CPU_BOUND_S = 3.0  # an input check: 0.8-1.0 s of CPU, most of it the CLI's own start-up
HANG_TIMEOUT_S = 60.0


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


def _cpu_of_children_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _run(argv: list[str], cwd: Path) -> tuple[subprocess.CompletedProcess, float]:
    """Run one command; its CPU seconds (the children's rusage across the run)."""
    start_cpu, start_wall = _cpu_of_children_s(), time.monotonic()
    proc = subprocess.run([DOCKCTL, *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=HANG_TIMEOUT_S, stdin=subprocess.DEVNULL)
    cpu_s = _cpu_of_children_s() - start_cpu
    print(f"\n{cpu_s:.2f} s CPU, {time.monotonic() - start_wall:.2f} s wall", end="")
    return proc, cpu_s


def _check_refusal(proc, cpu_s: float, shown: Path, line: int | None, fragment: str,
                   cwd: Path, before: set[str]) -> None:
    err = proc.stderr.strip()
    print(f" (load {os.getloadavg()[0]:.1f}): {err}")
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    where = f"{shown}:{line}:" if line is not None else f"{shown}:"
    assert where in err, (where, err)
    assert fragment in err, (fragment, err)
    assert cpu_s < CPU_BOUND_S, f"{cpu_s:.2f} s of CPU"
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
    proc, cpu_s = _run(argv, workdir)
    _check_refusal(proc, cpu_s, shown, line, fragment, workdir, before)


POINT_LIST = "measurements/demo-tracker-export.csv"
POINT_LIST_CASES = {  # case -> (spoilt text of S1's x, or None; the refusal's fragment)
    "400-digit integer": ("9" * 400, "is not a finite coordinate"),
    "1e999": ("1e999", "1e999 is not a finite coordinate"),
    "NaN": ("nan", "nan is not a finite coordinate"),
    "inf": ("-inf", "-inf is not a finite coordinate"),
    "duplicate point": (None, "is listed twice"),
    "non-UTF-8": (None, "not a UTF-8 text file"),
    "over the size cap": (None, "more than 4000000"),
    "FIFO": (None, "FIFO"),
    "device": (None, "character device"),
    "directory": (None, "directory"),
}


@pytest.mark.parametrize("case", POINT_LIST_CASES)
def test_hostile_point_list_refused(case: str, workdir: Path) -> None:
    """A measurement file's tracker point list, as `dockctl fit` reads it."""
    target = workdir / "configs" / POINT_LIST
    yaml_path = workdir / "configs" / "measurements" / "demo-tracker.yaml"
    text = target.read_text(encoding="utf-8")
    s1 = "DOCK-0413::Moving::S1,3756.0701,"
    line = text[: text.index(s1)].count("\n") + 1
    spoilt, fragment = POINT_LIST_CASES[case]
    shown: Path = target
    if spoilt is not None:
        target.write_text(text.replace(s1, s1.replace("3756.0701", spoilt)), encoding="utf-8")
    elif case == "duplicate point":
        target.write_text(text.replace(s1, s1.replace("S1", "S2")), encoding="utf-8")
        line += 1  # S2's own row comes after the spoilt S1 row
    elif case in ("non-UTF-8", "over the size cap"):
        extra = b"// \xff\xfe\n" if case == "non-UTF-8" else b"// " + b"x" * 4_000_001 + b"\n"
        target.write_bytes(target.read_bytes() + extra)
        line = text.count("\n") + 1 if case == "non-UTF-8" else None
    else:
        target.unlink()
        line = None
        if case == "FIFO":
            os.mkfifo(target)
        elif case == "directory":
            target.mkdir()
        else:
            shown = Path("/dev/zero")
            yaml_path.write_text(yaml_path.read_text(encoding="utf-8").replace(
                "demo-tracker-export.csv", "/dev/zero"), encoding="utf-8")
    before = {str(p.relative_to(workdir)) for p in workdir.rglob("*") if p.is_file()}
    proc, cpu_s = _run(["fit", str(yaml_path)], workdir)
    _check_refusal(proc, cpu_s, shown, line, fragment, workdir, before)
