"""Helpers of the executor tests (a module with a unique name: tests/*/conftest.py clash)."""

from __future__ import annotations

from pathlib import Path

from dockctl.host.executor.session import Session
from dockctl.host.recording import RecordingMetadata, open_recording
from dockctl.host.transport.bus import BusConfig

HERE = Path(__file__).resolve().parent
NEAR_ZERO = HERE / "drives-near-zero.yaml"


def open_session(tmp_path: Path, mech, cfg, name: str = "run", drives: Path = NEAR_ZERO):
    rec = open_recording(tmp_path / f"{name}.mcap", RecordingMetadata(verb="test"))
    session = Session(BusConfig(None), cfg, mech, rec, backend_config=str(drives))
    return session, rec
