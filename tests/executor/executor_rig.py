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


def line(session, delta):
    """(goal, setpoints): a jerk-limited pose line from the measured pose by ``delta``."""
    import numpy as np

    from dockctl.host.executor.motion import measured_pose
    from dockctl.host.executor.profiles import pose_line_profile
    from dockctl.host.planning import Pose

    start, _ = measured_pose(session)
    goal = Pose.from_sequence(start.as_array() + np.asarray(delta, dtype=float))
    sp = pose_line_profile(session, start, goal)
    sp[0] = session.axes.positions()
    return goal, sp
