"""Fixtures for the executor tests: a homed session on embedded virtual axes, recorded."""

from __future__ import annotations

import pytest

from dockctl.host.executor.config import load_machine_config
from dockctl.host.executor.home import home
from dockctl.host.executor.priority import raised_priority
from dockctl.host.planning import load_mechanism

from executor_rig import open_session  # tests/executor/executor_rig.py


@pytest.fixture(autouse=True)
def motion_priority():
    """Every motion here runs at the priority the CLI gives motion verbs (as deployed)."""
    with raised_priority():
        yield


@pytest.fixture
def mech():
    return load_mechanism()


@pytest.fixture
def machine_cfg():
    return load_machine_config()


@pytest.fixture
def homed(tmp_path, mech, machine_cfg):
    """A connected, enabled, homed session; yields (session, recorder, mcap path)."""
    session, rec = open_session(tmp_path, mech, machine_cfg)
    try:
        session.connect()
        session.enable()
        home(session)
        yield session, rec, tmp_path / "run.mcap"
    finally:
        session.close()
        rec.close()
