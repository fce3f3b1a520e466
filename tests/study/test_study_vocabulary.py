"""A study directory whose dock rows spell the pose the former way (final_pose_error.alpha_deg)
is refused with one line naming the key now, exit 2, before a cell runs or a report is written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dockctl.host.cli import main
from dockctl.host.errors import InputError
from dockctl.host.study.results import RESULTS_FILE, read_rows
from study_helpers import write_study


def _dock_row(task: str, angles: tuple[str, str, str]) -> dict:
    error = {"x_mm": 0.001, "y_mm": 0.0, "z_mm": 0.0, **{k: 0.0001 for k in angles}}
    return {"task": task, "status": "ok", "cell": {"kind": "dock"}, "error": None,
            "result": {"total_time_s": 12.0, "final_pose_error": error}}


def _write_rows(out: Path, *rows: dict) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / RESULTS_FILE
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_rows_in_the_vocabulary_are_read(tmp_path: Path) -> None:
    path = _write_rows(tmp_path, _dock_row("d1", ("yaw_deg", "pitch_deg", "roll_deg")))
    assert [r["task"] for r in read_rows(path)] == ["d1"]


def test_an_old_dock_row_names_the_new_key(tmp_path: Path) -> None:
    path = _write_rows(tmp_path, _dock_row("d1", ("yaw_deg", "pitch_deg", "roll_deg")),
                       _dock_row("d2", ("alpha_deg", "beta_deg", "gamma_deg")))
    with pytest.raises(InputError) as info:
        read_rows(path)
    assert str(info.value).startswith(
        f"{path}:2: task d2: final_pose_error: 'alpha_deg' is now 'yaw_deg' (pose keys: ")


def test_study_over_old_rows_exit_2_before_running(tmp_path: Path, capsys) -> None:
    study = write_study(tmp_path / "study.yaml")
    out = tmp_path / "out"
    path = _write_rows(out, _dock_row("d2", ("alpha_deg", "beta_deg", "gamma_deg")))
    before = path.read_bytes()
    code = main(["study", str(study), "--out", str(out), "--workers", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "'alpha_deg' is now 'yaw_deg'" in err[0], err
    assert path.read_bytes() == before  # no cell ran, nothing appended
    assert not (out / "report.md").exists()
