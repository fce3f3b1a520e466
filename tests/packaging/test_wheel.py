"""The built wheel: one ``dockctl`` top-level name, the configs as package data, and ``plan``
from an empty directory outside the checkout reading only the packaged defaults."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted(
    p.relative_to(ROOT).as_posix() for p in (ROOT / "configs").rglob("*.yaml")
)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
         "-w", str(out), str(ROOT)],
        check=True, capture_output=True, timeout=240,
    )
    (found,) = out.glob("dockctl-*.whl")
    return found


def test_wheel_holds_one_top_level_name_and_the_configs(wheel: Path) -> None:
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"dockctl"}
    for rel in CONFIGS:
        assert f"dockctl/{rel}" in names
    assert "dockctl/protocol/kyct_drive.eds" in names
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    assert "[can.io.message_reader]" in text and ".mcap = " in text


def test_plan_from_an_empty_directory_reads_the_packaged_configs(wheel: Path, tmp_path) -> None:
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    code = ("import sys; from dockctl.host.cli import main; sys.exit(main(sys.argv[1:]))")
    run = subprocess.run(
        [sys.executable, "-c", code, "plan", "--scenario", "configs/scenarios/demo.yaml",
         "--out", "plan", "--population", "12", "--iterations", "4", "--t-max-s", "80"],
        cwd=empty, env=env, capture_output=True, text=True, timeout=240,
    )
    assert run.returncode == 0, run.stderr
    assert (empty / "plan" / "profile.csv").is_file()
    (line,) = [x for x in run.stderr.splitlines() if "configs:" in x]
    packaged = site / "dockctl" / "configs"
    assert f"scenarios/demo.yaml {packaged / 'scenarios' / 'demo.yaml'} (packaged default)" in line
    # the scenario names its mechanism (../mechanism.yaml): the packaged file beside it
    assert f"mechanism.yaml {packaged / 'mechanism.yaml'} (given)" in line
    assert str(ROOT) not in line
