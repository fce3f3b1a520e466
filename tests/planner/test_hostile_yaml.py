"""Hostile configuration files: one line naming the file (and line or key), never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from dockctl.host.errors import ConfigError
from dockctl.host.executor.config import load_machine_config
from dockctl.host.planning import load_mechanism, load_scenario

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _hostile(tmp_path: Path, kind: str) -> Path:
    path = tmp_path / f"{kind}.yaml"
    machine = (CONFIGS / "machine.yaml").read_text()
    if kind == "binary":
        path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe" * 10)
    elif kind == "deep-flow":
        path.write_text("a: " + "[" * 5000 + "]" * 5000 + "\n")
    elif kind == "deep-block":
        path.write_text("".join(" " * (2 * i) + f"k{i}:\n" for i in range(300)))
    elif kind == "huge-int":
        path.write_text(machine.replace("rigid_tolerance_mm: 2.0", "rigid_tolerance_mm: "
                                        + "9" * 400))
    elif kind == "huge-file":
        path.write_text("# " + "x" * 5_000_000 + "\n")
    return path


@pytest.mark.parametrize("kind, needle", [
    ("binary", "not a UTF-8 text file"),
    ("deep-flow", "nested more than"),
    ("deep-block", "indented more than"),
    ("huge-int", "out of range"),
    ("huge-file", "bytes, more than 4000000"),
])
@pytest.mark.parametrize("loader", [load_machine_config, load_mechanism, load_scenario])
def test_hostile_config_is_one_clear_line(tmp_path, kind, needle, loader):
    path = _hostile(tmp_path, kind)
    with pytest.raises(ConfigError) as info:
        loader(path)
    text = str(info.value)
    if kind == "huge-int" and loader is not load_machine_config:
        needle = ""  # another file's schema refuses it on its first unknown key instead
    assert str(path) in text and needle in text and "\n" not in text
