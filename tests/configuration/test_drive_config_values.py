"""The virtual drives' file with random bytes or bad values: one line, exit 2, no traceback,
from ``dockctl virtual-axes --drive-config FILE`` and in-process; a pose number that does not
fit a float is bad input, not an OverflowError."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import pytest

from dockctl.host.errors import InputError
from dockctl.host.planning.paper_frame import Frame, pose_from_frame
from dockctl.virtual_axes.drive_config import load_config
from dockctl.virtual_axes.errors import ConfigError

DOCKCTL = str(Path(sys.executable).with_name("dockctl"))

BAD_VALUES = {
    "text seed": "seed: abc\n",
    "list tick rate": "tick_hz: [1, 2]\n",
    "quoted infinite lead": "defaults:\n  lead_mm: '1e999'\n",
    "infinite lead": "defaults:\n  lead_mm: 1e999\n",
    "huge seed": "seed: " + "9" * 400 + "\n",
    "mapping as an axis": "axes:\n  J1: 7\n",
    "text node id": "axes:\n  J1: {node_id: x}\n",
    "top-level list": "- 1\n",
}


@pytest.mark.parametrize("case", sorted(BAD_VALUES))
def test_bad_value_is_a_config_error(case: str, tmp_path: Path) -> None:
    path = tmp_path / "drives.yaml"
    path.write_text(BAD_VALUES[case], encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("seed", range(6))
def test_random_bytes_from_the_cli(seed: int, tmp_path: Path) -> None:
    path = tmp_path / "drives.yaml"
    path.write_bytes(random.Random(seed).randbytes(400))
    proc = subprocess.run([DOCKCTL, "virtual-axes", "--interface", "virtual", "--drive-config",
                           str(path)], capture_output=True, text=True, timeout=60,
                          stdin=subprocess.DEVNULL)
    err = proc.stderr.strip()
    assert proc.returncode == 2 and len(err.splitlines()) == 1 and str(path) in err, err
    assert "Traceback" not in err


@pytest.mark.parametrize("case", ["text seed", "quoted infinite lead", "huge seed"])
def test_bad_value_from_the_cli(case: str, tmp_path: Path) -> None:
    path = tmp_path / "drives.yaml"
    path.write_text(BAD_VALUES[case], encoding="utf-8")
    proc = subprocess.run([DOCKCTL, "virtual-axes", "--interface", "virtual", "--drive-config",
                           str(path)], capture_output=True, text=True, timeout=60,
                          stdin=subprocess.DEVNULL)
    err = proc.stderr.strip()
    assert proc.returncode == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err


@pytest.mark.parametrize("frame", list(Frame))
def test_a_pose_number_beyond_a_float_is_bad_input(frame: Frame) -> None:
    with pytest.raises(InputError, match="fit a float"):
        pose_from_frame([10**400, 0, 0, 0, 0, 0], frame)
