"""Shared fixtures: a fresh python-can virtual channel per test, and leak checks."""

from __future__ import annotations

import threading
import uuid

import can
import pytest


@pytest.fixture
def virtual_channel() -> str:
    """A unique python-can ``virtual`` channel name; fails the test if it is left open."""
    from can.interfaces import virtual

    name = f"test-{uuid.uuid4().hex[:12]}"
    yield name
    leaked = name in virtual.channels and len(virtual.channels[name]) > 0
    assert not leaked, f"virtual channel {name} left open by the test"


@pytest.fixture
def virtual_bus(virtual_channel: str):
    """A python-can ``virtual`` bus on a fresh channel, closed after the test."""
    bus = can.Bus(interface="virtual", channel=virtual_channel, receive_own_messages=False)
    try:
        yield bus
    finally:
        bus.shutdown()


@pytest.fixture(autouse=True)
def _no_leaked_threads():
    """Fail a test that leaves a non-daemon thread running."""
    before = set(threading.enumerate())
    yield
    leaked = [
        t for t in threading.enumerate() if t not in before and t.is_alive() and not t.daemon
    ]
    for t in leaked:
        t.join(timeout=2.0)
    leaked = [t for t in leaked if t.is_alive()]
    assert not leaked, f"threads left running: {[t.name for t in leaked]}"


@pytest.fixture(scope="session", autouse=True)
def _harness_autogroup():
    """The motion processes under test raise their session's autogroup with their nice
    (host/executor/priority.py, docs/testing.md); the test process that watches them from
    the bus is raised alike where permitted, so it is not starved of the CPU by the very
    processes it times. Restored at the end."""
    path = "/proc/self/autogroup"
    try:
        with open(path) as f:
            old = f.read().split()[-1]
        with open(path, "w") as f:
            f.write("-10")
    except (OSError, IndexError):
        yield
        return
    try:
        yield
    finally:
        try:
            with open(path, "w") as f:
                f.write(old)
        except OSError:
            pass
