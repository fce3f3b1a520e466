"""The machine verbs through the CLI: a real embedded dock, jog, status, replay --execute, and
every bad-input path (one line on stderr, exit 2, nothing recorded, nothing moved)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dockctl.host.cli import main
from dockctl.host.planning import inverse, load_mechanism
from dockctl.host.recording import read_recording

NEAR_ZERO = str(Path(__file__).resolve().parent / "drives-near-zero.yaml")
FAST = ["--select", "fastest", "--population", "24", "--iterations", "15",
        "--drive-config", NEAR_ZERO]


def _run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_dock_goal_end_to_end(tmp_path, capsys):
    rec = tmp_path / "dock.mcap"
    goal = [479.5, 143.8, 1216.0, 0.0, 0.08, 0.3]
    code, out, err = _run(capsys, ["dock", "--goal", ",".join(map(str, goal)), "--record",
                                   str(rec), "--json", *FAST])
    assert code == 0, err
    summary = json.loads(out)
    assert summary["recording"] == str(rec)
    assert max(abs(v) for v in summary["final_pose_error"].values()) < 0.02
    r = read_recording(rec)
    assert not r.salvaged
    expected = inverse(load_mechanism(), np.asarray(goal)[None, :])[0]
    np.testing.assert_allclose(r.feedback.positions[-1], expected, atol=0.02)
    kinds = [e.kind for e in r.events]
    assert "estop" not in kinds
    assert any(e.reason == "final pose verified" for e in r.events)
    assert r.metadata  # config, version, command line
    # replay --execute of that recording on fresh drives reproduces the motion
    rec2 = tmp_path / "again.mcap"
    code, out, err = _run(capsys, ["replay", str(rec), "--execute", "--rate", "0.5",
                                   "--record", str(rec2), "--json", "--drive-config", NEAR_ZERO])
    assert code == 0, err
    again = read_recording(rec2)
    np.testing.assert_allclose(again.feedback.positions[-1], expected, atol=0.02)
    assert json.loads(out)["duration_s"] > 1.9 * (r.setpoints.motion_time_s.max())


def test_status_reports_every_drive(capsys):
    code, out, err = _run(capsys, ["status", "--json", "--drive-config", NEAR_ZERO])
    assert code == 0, err
    rows = json.loads(out)["drives"]
    assert [r["joint"] for r in rows] == [f"J{i}" for i in range(1, 9)]
    assert not any(r["homed"] for r in rows)  # fresh embedded drives are un-homed


@pytest.mark.parametrize("argv, needle", [
    (["dock", "--goal", "1,2,3"], "6 comma-separated"),
    (["dock", "--goal", "478,143,nan,0,0,0"], "finite"),
    (["dock", "--goal", "478,143,1300,0,0,0"], "J3 would need"),
    (["dock", "--plan", "/nonexistent/plan"], "not found"),
    (["dock", "--scenario", "/nonexistent.yaml"], "no such file"),
    (["jog", "w", "+1"], "unknown jog axis"),
    (["jog", "J3", "+2", "--unloaded"], "segment is mounted"),
    (["jog", "x", "abc"], "delta"),
    (["home", "--joints", "J9"], "unknown joint"),
    (["dock", "--goal", "480,143,1215,0,0,0", "--machine", "/nonexistent.yaml"], "no such file"),
    (["replay", "/nonexistent.mcap", "--execute"], "nonexistent"),
    (["replay", "/nonexistent.mcap", "--execute", "--rate", "2"], "rate"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, needle):
    rec = tmp_path / "x.mcap"
    extra = ["--record", str(rec)] if argv[0] in ("dock", "jog", "home") else []
    code, out, err = _run(capsys, argv + extra)
    assert code == 2, (code, err)
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err
    assert not rec.exists()


def test_bad_machine_config_key(tmp_path, capsys):
    bad = tmp_path / "machine.yaml"
    text = (Path(__file__).resolve().parents[2] / "configs" / "machine.yaml").read_text()
    bad.write_text(text.replace("segment_mounted: true", "segment_mountd: true"))
    code, out, err = _run(capsys, ["home", "--machine", str(bad), "--record",
                                   str(tmp_path / "h.mcap")])
    assert code == 2
    assert "segment_mountd" in err or "segment_mounted" in err


def test_unusable_recording_path_stops_before_motion(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    code, out, err = _run(capsys, ["dock", "--goal", "480,143,1215,0,0,0", "--record",
                                   str(blocker / "x.mcap"), *FAST])
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1
    assert "homing" not in err  # refused before the drives were touched


@pytest.mark.parametrize("argv, needle", [
    (["dock", "--goal", "480,144,1216,0,0.1,0", "--population", "-5"], "--population"),
    (["dock", "--goal", "480,144,1216,0,0.1,0", "--population", "1000000000"], "--population"),
    (["dock", "--goal", "480,144,1216,0,0.1,0", "--algorithm", "foo"], "--algorithm"),
    (["dock", "--goal", "480,144,1216,0,0.1,0", "--t-max-s", "0"], "--t-max-s"),
    (["jog", "x", "1000"], "jog limit"),
    (["replay", str(Path(__file__).resolve().parents[2] / "recordings" / "demo-dock.mcap"),
      "--execute", "--rate", "1e-9"], "rate"),
])
def test_bad_options_are_refused_before_anything_moves(tmp_path, capsys, argv, needle):
    """Checked before the session opens: the embedded drives are not even homed first (the
    progress lines "embedded virtual axes: homing first", "homing J3, J7" would be on stderr)."""
    rec = tmp_path / "x.mcap"
    code, out, err = _run(capsys, argv + ["--record", str(rec)])
    assert code == 2, (code, err)
    lines = [l for l in err.splitlines() if l.strip() and not l.startswith("configs:")]
    assert len(lines) == 1 and needle in lines[0], err
    assert "homing" not in err
    assert not rec.exists()
