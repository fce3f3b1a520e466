"""The host's strict YAML loader and the virtual drives' thin copy refuse the same hostile files
the same way (one ConfigError line naming file and line), and read what a valid file holds."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from hostile import YAML_CASES, Valid, alias_bomb, write_case

from dockctl.host.configuration.yaml_files import load_yaml_mapping
from dockctl.host.errors import ConfigError as HostConfigError
from dockctl.virtual_axes.config_files import load_yaml_file
from dockctl.virtual_axes.errors import ConfigError as DrivesConfigError

VALID = Valid("# a comment\nname: x\nlimits:\n  speed_mm_s: 12.5\n  pose: [1, 2.5, 3]\n",
              "12.5", "limits.speed_mm_s")
LOADERS = {"host": (load_yaml_mapping, HostConfigError),
           "virtual_axes": (load_yaml_file, DrivesConfigError)}


@pytest.mark.parametrize("case", YAML_CASES)
@pytest.mark.parametrize("loader", LOADERS)
def test_hostile_case_refused(loader: str, case: str, tmp_path: Path) -> None:
    load, error = LOADERS[loader]
    shown, line, fragment = write_case(case, VALID, tmp_path / "f.yaml")
    start = time.process_time()  # CPU, not wall: a loaded machine delays, it does not add work
    with pytest.raises(error) as info:
        load(shown)
    elapsed = time.process_time() - start
    message = str(info.value)
    assert "\n" not in message
    assert (f"{shown}:{line}:" if line is not None else f"{shown}:") in message, message
    assert fragment in message, message
    assert elapsed < 1.0, f"{elapsed:.2f} s of CPU"


@pytest.mark.parametrize("loader", LOADERS)
def test_valid_file_read_with_yaml_12_floats(loader: str, tmp_path: Path) -> None:
    load, _ = LOADERS[loader]
    path = tmp_path / "ok.yaml"
    path.write_text(VALID.text + "small: 1e-3\nanchored: &a [1, 2]\nagain: *a\n",
                    encoding="utf-8")
    data = load(path)
    assert data["limits"]["speed_mm_s"] == 12.5 and data["limits"]["pose"] == [1, 2.5, 3]
    assert data["small"] == 0.001 and data["again"] == [1, 2]


@pytest.mark.parametrize("loader", LOADERS)
def test_recursive_alias_refused(loader: str, tmp_path: Path) -> None:
    load, error = LOADERS[loader]
    path = tmp_path / "r.yaml"
    path.write_text("a: &x [1, *x]\n", encoding="utf-8")
    with pytest.raises(error, match="recursive alias"):
        load(path)


def test_bomb_sizes() -> None:
    """The two bombs test the two limits: the count (110 aliases) and the size (50 aliases)."""
    assert alias_bomb(12).count("*") == 110 and alias_bomb(6).count("*") == 50
