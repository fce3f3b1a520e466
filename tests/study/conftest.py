"""Study tests: host's own verbs only."""

from __future__ import annotations

import pytest

import dockctl.host.cli


@pytest.fixture(autouse=True)
def _no_plugins(monkeypatch):
    """Only host's own verbs."""
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])
