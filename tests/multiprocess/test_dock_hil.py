"""Hardware-in-loop across processes: ``python -m dockctl.virtual_axes`` in process A (this module's
own, on its own udp_multicast port, interface-local group only), ``dockctl dock --home`` in
process B, then in further processes: ``dockctl status``, a second dock, ``dockctl replay
--execute`` of the first dock, and ``dockctl status`` asked while a dock runs.

Asserts on what the drives did (TPDO1 heard by the test process, ``dockctl status``) and on
what B recorded, not only on exit codes.
"""

from __future__ import annotations

import numpy as np
import pytest
from dockctl.host.planning import load_mechanism
from dockctl.host.recording import read_recording
from mp_rig import (
    FINAL_DEG,
    FINAL_MM,
    PLAN_FAST,
    bus_args,
    estop_events,
    goal_arg,
    ik,
    joints_now,
    pose_of,
    prepare,
    run_dockctl,
    start_long_dock,
    stream_slots,
    stream_start_s,
    wait_until_moving,
    within,
)

pytestmark = pytest.mark.multiprocess


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


# ---- 1. dock across processes, then status ----------------------------------------------------
@pytest.fixture(scope="module")
def first_dock(axes, mech, module_dir):
    prepare(axes, module_dir, "dock1")  # this dock homes in any case (--home)
    zero = pose_of(mech, np.zeros(8))
    goal = zero + np.array([2.0, 1.0, 0.5, 0.0, 0.0, 0.0])
    rec = module_dir / "dock1.mcap"
    dock = run_dockctl(["dock", "--home", "--goal", goal_arg(goal), *PLAN_FAST,
                        *bus_args(axes.port), "--record", str(rec), "--json"],
                       module_dir, "dock1", 120)
    if dock.rc == 0:
        axes.homed = True
    status = run_dockctl(["status", *bus_args(axes.port), "--json"], module_dir, "status1", 30)
    return dock, status, rec, goal


def test_dock_reaches_the_goal_and_records_it(first_dock, mech):
    dock, _, rec_path, goal = first_dock
    assert dock.rc == 0, dock.stderr + dock.diagnosis
    summary = dock.json()
    assert summary["recording"] == str(rec_path)
    rec = read_recording(rec_path)
    assert not rec.salvaged
    reasons = [e.reason for e in rec.events]
    for pair in ("J3, J7", "J2, J6", "J1, J5", "J4, J8"):
        assert f"homed {pair}" in reasons
    assert "final pose verified" in reasons
    assert not estop_events(rec)
    want = ik(mech, goal)
    slots = stream_slots(rec)
    assert len(rec.setpoints) == slots
    assert within(rec.setpoints.positions[-1], want, 1e-3, 1e-4)
    t0 = stream_start_s(rec)
    fb = rec.feedback
    streaming = fb.host_time_s >= t0
    assert streaming.sum() >= 0.8 * slots, f"{streaming.sum()} feedback periods of {slots}"
    # it moved: from the zero pose (after homing) to the goal's joints
    assert within(fb.positions[streaming][0], np.zeros(8), 0.05, 0.01)
    assert abs(want[0]) > 1.0
    assert within(fb.positions[-1], want, FINAL_MM, FINAL_DEG), (fb.positions[-1], want)
    print(f"dock --home: {dock.wall_s:.1f} s wall, stream {summary['total_time_s']:.2f} s, "
          f"final joint error {np.abs(fb.positions[-1] - want).max():.4f} {dock.diagnosis}")


def test_status_afterwards_reports_all_homed_at_the_goal(first_dock, mech):
    dock, status, _, goal = first_dock
    assert dock.rc == 0, dock.stderr + dock.diagnosis
    assert status.rc == 0, status.stderr + status.diagnosis
    drives = status.json()["drives"]
    assert [d["node_id"] for d in drives] == list(range(1, 9))
    assert all(d["homed"] for d in drives), drives
    q = [next(v for k, v in d.items() if k.startswith("position_")) for d in drives]
    assert within(q, ik(mech, goal), FINAL_MM, FINAL_DEG), q


def test_a_second_dock_follows_without_reset(first_dock, axes, mech, module_dir):
    dock, _, _, goal = first_dock
    if dock.rc != 0:
        pytest.fail(f"precondition: the first dock failed: {dock.stderr}{dock.diagnosis}")
    back = goal - np.array([1.0, 0.5, 0.25, 0.0, 0.0, 0.0])
    again = run_dockctl(["dock", "--goal", goal_arg(back), *PLAN_FAST, *bus_args(axes.port),
                         "--record", str(module_dir / "dock2.mcap"), "--json"],
                        module_dir, "dock2", 90)
    assert again.rc == 0, again.stderr + again.diagnosis
    assert within(joints_now(axes.port), ik(mech, back), FINAL_MM, FINAL_DEG)


def test_replay_execute_repeats_the_recorded_dock(first_dock, axes, mech, module_dir):
    """Back to the recording's start pose, then ``dockctl replay --execute`` in another
    process: the same setpoints reach the drives and they end where the first dock ended."""
    dock, _, rec_path, goal = first_dock
    if dock.rc != 0:
        pytest.fail(f"precondition: the first dock failed: {dock.stderr}{dock.diagnosis}")
    prepare(axes, module_dir, "replay")
    zero = pose_of(mech, np.zeros(8))
    back = run_dockctl(["dock", "--goal", goal_arg(zero), *PLAN_FAST, *bus_args(axes.port),
                        "--record", str(module_dir / "back.mcap")], module_dir, "back", 90)
    assert back.rc == 0, back.stderr + back.diagnosis
    assert within(joints_now(axes.port), np.zeros(8), FINAL_MM, FINAL_DEG)
    again = module_dir / "replayed.mcap"
    r = run_dockctl(["replay", str(rec_path), "--execute", *bus_args(axes.port),
                     "--record", str(again)], module_dir, "replay", 90)
    assert r.rc == 0, r.stderr + r.diagnosis
    first, second = read_recording(rec_path), read_recording(again)
    assert not second.salvaged
    # the replayed stream is the last one (a short approach to its start may come first)
    t = np.asarray(second.setpoints.motion_time_s)
    last = int(np.nonzero(t == 0.0)[0][-1])
    replayed = second.setpoints.positions[last:]
    assert len(replayed) == len(first.setpoints)
    np.testing.assert_allclose(replayed[1:], first.setpoints.positions[1:], atol=1e-6)
    want = ik(mech, goal)
    assert within(second.feedback.positions[-1], want, FINAL_MM, FINAL_DEG)
    assert within(joints_now(axes.port), want, FINAL_MM, FINAL_DEG)


def test_jog_across_processes_moves_the_pose_axis(first_dock, axes, mech, module_dir):
    """``dockctl jog z +1.5`` in its own process: only z changes, by 1.5 mm, at the drives."""
    dock, *_ = first_dock
    if dock.rc != 0:
        pytest.fail(f"precondition: the first dock failed: {dock.stderr}{dock.diagnosis}")
    prepare(axes, module_dir, "jog")
    before = pose_of(mech, joints_now(axes.port))
    rec_path = module_dir / "jog.mcap"
    r = run_dockctl(["jog", "z", "+1.5", *bus_args(axes.port), "--record", str(rec_path),
                     "--json"], module_dir, "jog", 60)
    assert r.rc == 0, r.stderr + r.diagnosis
    want = before + np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0])
    assert within(joints_now(axes.port), ik(mech, want), FINAL_MM, FINAL_DEG)
    np.testing.assert_allclose(r.json()["pose"], want, atol=FINAL_MM)
    rec = read_recording(rec_path)
    assert not rec.salvaged and len(rec.setpoints) > 10 and len(rec.feedback) > 10
    assert not estop_events(rec)


def test_status_from_another_process_leaves_a_running_dock_alone(axes, mech, module_dir):
    """``dockctl status`` is read-only: asked from a second terminal while B docks, it must not
    stop, disable or otherwise disturb B's motion."""
    b, rec_path, goal = start_long_dock(axes, mech, module_dir, "busy")
    try:
        wait_until_moving(axes, b)
        status = run_dockctl(["status", *bus_args(axes.port), "--json"], module_dir,
                             "busy-status", 30)
        rc = b.wait(60)
        why = b.stderr + b.diagnosis()
    finally:
        b.close()
    assert status.rc == 0, status.stderr + status.diagnosis
    drives = status.json()["drives"]
    assert [d["cia402"] for d in drives] == ["OPERATION ENABLED"] * 8, drives
    assert rc == 0, why
    rec = read_recording(rec_path)
    assert not estop_events(rec), [e.reason for e in estop_events(rec)]
    assert "final pose verified" in [e.reason for e in rec.events]
    assert within(rec.feedback.positions[-1], ik(mech, goal), FINAL_MM, FINAL_DEG)
