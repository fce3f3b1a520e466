"""The recording's format_version: 2 is written, 1 (the shipped demo, alpha/beta/gamma in its
/plan and config) is still replayed and compared, a newer one is refused with one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from recording_helpers import write_synthetic

import dockctl.host.cli
from dockctl.host.cli import main
from dockctl.host.recording import RecordingError, read_recording
from dockctl.host.recording import channels as ch
from dockctl.host.recording import metadata

DEMO = Path(__file__).resolve().parents[2] / "recordings" / "demo-dock.mcap"
NEW_KEYS = ["x_mm", "y_mm", "z_mm", "yaw_deg", "pitch_deg", "roll_deg"]


@pytest.fixture(autouse=True)
def _no_plugins(monkeypatch):
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])


def test_a_new_recording_says_version_2(tmp_path: Path) -> None:
    path = tmp_path / "new.mcap"
    write_synthetic(path, duration_s=0.5, frames=False)
    rec = read_recording(path)
    assert ch.FORMAT_VERSION == 2
    assert rec.metadata["dockctl"]["format_version"] == "2"
    assert rec.format_version == 2
    pose_fields = json.loads(ch.channel_schemas()[ch.TOPIC_POSE].schema_data)["properties"]
    assert [k for k in pose_fields if k.endswith(("_mm", "_deg")) and k != "residual_mm"] \
        == NEW_KEYS


def test_the_shipped_version_1_recording_replays_and_compares(capsys) -> None:
    rec = read_recording(DEMO)
    assert "format_version" not in rec.metadata["dockctl"]
    assert rec.format_version == 1
    # what version 1 spelled the old way, and what it already spelled the new way
    assert "alpha_deg" in rec.config["mechanism"]["zero_pose"]
    assert len(rec.poses.poses) and rec.poses.poses.shape[1] == 6
    assert main(["replay", str(DEMO), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["tracking"]["samples"] > 0
    assert main(["compare", str(DEMO), str(DEMO), "--json"]) == 0
    capsys.readouterr()


def test_a_newer_version_is_refused_with_one_line(tmp_path: Path, monkeypatch, capsys) -> None:
    path = tmp_path / "future.mcap"
    monkeypatch.setattr(metadata, "FORMAT_VERSION", 3)
    write_synthetic(path, duration_s=0.5, frames=False)
    monkeypatch.undo()
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])
    with pytest.raises(RecordingError) as info:
        read_recording(path)
    assert str(info.value) == f"{path}: recording format_version 3; this dockctl reads 1..2"
    assert main(["replay", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "recording format_version 3; this dockctl reads 1..2" in err[0], err
