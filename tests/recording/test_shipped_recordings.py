"""Recordings shipped in recordings/ still load and replay (none shipped yet: skipped)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dockctl.host.cli import main
from dockctl.host.recording import read_recording

SHIPPED = sorted((Path(__file__).resolve().parents[2] / "recordings").glob("*.mcap"))


@pytest.mark.skipif(not SHIPPED, reason="no recording shipped in recordings/ yet")
@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_recording_loads_and_replays(path: Path, capsys) -> None:
    rec = read_recording(path)
    assert not rec.salvaged, rec.salvage_reason
    assert len(rec.setpoints) and len(rec.feedback) and rec.events
    assert rec.metadata["dockctl"]["version"]
    assert main(["replay", str(path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["tracking"]["samples"] > 0
