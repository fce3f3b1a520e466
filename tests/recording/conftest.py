"""Fixtures of the recording tests (helpers live in recording_helpers.py)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from recording_helpers import write_synthetic


@pytest.fixture
def synthetic(tmp_path: Path) -> Callable[..., Path]:
    """Factory: ``synthetic(name, **kwargs)`` writes a synthetic recording and returns its path."""

    def make(name: str = "run.mcap", **kwargs) -> Path:
        path = tmp_path / name
        write_synthetic(path, **kwargs)
        return path

    return make


@pytest.fixture(autouse=True)
def _only_replay_commands(monkeypatch: pytest.MonkeyPatch) -> None:
    """Run ``dockctl.host.cli.main`` with just the replay/compare verbs: other verbs and plugins are
    other people's work in progress and must not break these tests."""
    import dockctl.host.cli
    monkeypatch.setattr(dockctl.host.cli, "COMMAND_MODULES", ("dockctl.host.cli.replay",), raising=False)
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [], raising=False)
