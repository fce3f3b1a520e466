"""``dockctl dock`` on a udp_multicast port where no drives answer: exit 4, one line naming the
missing heartbeats, no traceback, and nothing but the host heartbeat sent."""

from __future__ import annotations

import numpy as np
import pytest
from mp_rig import PLAN_FAST, bus_args, goal_arg, pose_of, run_dockctl, unique_port

from dockctl.host.planning import load_mechanism

pytestmark = pytest.mark.multiprocess

CONNECT_S = 5.0  # configs/machine.yaml timeouts.connect_s


def test_dock_without_drives_exits_4_naming_the_missing_heartbeats(tmp_path):
    port = unique_port()  # checked silent: no drives on it
    goal = pose_of(load_mechanism(), np.zeros(8)) + np.array([2.0, 1.0, 0.5, 0.0, 0.0, 0.0])
    rec_path = tmp_path / "nodrives.mcap"
    r = run_dockctl(["dock", "--goal", goal_arg(goal), *PLAN_FAST, *bus_args(port),
                     "--record", str(rec_path)], tmp_path, "nodrives", 60)
    assert r.rc == 4, r.stderr + r.diagnosis
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    line = lines[0]
    assert "Traceback" not in r.stderr
    assert line.startswith("dockctl dock: no heartbeat from "), line
    for n in range(1, 9):
        assert f"J{n} (node {n})" in line, line
    assert f"within {CONNECT_S:g} s" in line
    assert r.stdout == ""
    assert CONNECT_S - 0.1 < r.wall_s < CONNECT_S + 10.0, r.wall_s
    # The host listens before it sends anything (one master per bus): with no drive heard it
    # sent nothing at all, recorded nothing, and leaves no empty recording behind.
    assert not rec_path.exists(), "an empty recording was left behind"
