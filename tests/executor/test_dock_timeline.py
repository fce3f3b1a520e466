"""The dock's timeline: planned while homing (from the park pose homing ends at), the plan
taken at the start pose, the wall time split by phase in the summary and the recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dockctl.host.cli import main
from dockctl.host.executor.dock import WALL_PHASES
from dockctl.host.recording import read_recording

NEAR_ZERO = str(Path(__file__).resolve().parent / "drives-near-zero.yaml")
FAST = ["--select", "fastest", "--population", "24", "--iterations", "15",
        "--drive-config", NEAR_ZERO]


def test_dock_plans_while_homing_and_splits_its_wall_time(tmp_path, capsys):
    rec = tmp_path / "dock.mcap"
    goal = [479.5, 143.8, 1216.0, 0.0, 0.08, 0.3]
    code = main(["dock", "--goal", ",".join(map(str, goal)), "--record", str(rec), *FAST])
    out, err = capsys.readouterr()
    assert code == 0, err
    # the plan was started before homing, and the split is printed
    assert err.index("planning dock:") < err.index("homing first")
    assert "wall time" in out and "waiting" in out
    r = read_recording(rec)
    event = next(e for e in r.events if e.reason == "wall time")
    assert list(event.fields) == [f"{k}_s" for k in WALL_PHASES]
    split = event.fields
    assert split["homing_s"] > 0.0 and split["stream_s"] > 0.0 and split["planning_s"] > 0.0
    # planned from the park pose (zero), and streamed from the measured joints without a step
    start = np.array(list(r.plan["start_pose"].values()))
    np.testing.assert_allclose(start, [478.0, 143.0, 1215.0, 0.0, 0.0, 0.0], atol=1e-9)
    starts = [e for e in r.events if e.reason == "stream start" and e.fields]
    assert max(starts[-1].fields["start_step"]) <= 0.02
    assert "estop" not in [e.kind for e in r.events]
