"""Host against the virtual axes in-process: homing, streaming, e-stop, monitors.

Every test asserts on what moved (the drives' ground truth and feedback) and on what was
recorded, not only on return values.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from dockctl.host.devices.state import MachineState
from dockctl.host.errors import MotionAborted
from dockctl.host.executor.jog import jog_pose
from dockctl.host.executor.motion import check_final_pose, measured_pose, run_stream
from dockctl.host.executor.profiles import pose_line_profile
from dockctl.host.planning import Pose, inverse
from dockctl.host.planning.mechanism import JOINT_NAMES
from dockctl.host.recording import read_recording

from executor_rig import open_session


def _line(session, delta):
    start, _ = measured_pose(session)
    goal = Pose.from_sequence(start.as_array() + np.asarray(delta, dtype=float))
    sp = pose_line_profile(session, start, goal)
    sp[0] = session.axes.positions()
    return goal, sp


def test_homing_leaves_every_joint_at_zero(homed):
    session, rec, path = homed
    assert session.machine.state is MachineState.HOMED
    truth = session.backend.true_positions()
    for name in JOINT_NAMES:
        assert abs(truth[name]) < 0.02, (name, truth[name])
    assert all(d.homed for d in session.axes.drives)
    rec.flush()
    events = [e.reason for e in read_recording(path).events]
    assert any("homed J3, J7" in r for r in events)


def test_stream_moves_exactly_as_planned_and_is_recorded(homed, mech):
    session, rec, path = homed
    goal, sp = _line(session, [3.0, -2.0, 1.5, 0.0, 0.05, 0.2])
    result = run_stream(session, sp, goal, "test")
    pose, err = check_final_pose(session, goal)
    assert np.max(np.abs(err[:3])) < 0.02
    truth = session.backend.true_positions()
    expected = inverse(mech, goal.as_array()[None, :])[0]
    for j, name in enumerate(JOINT_NAMES):
        assert truth[name] == pytest.approx(expected[j], abs=0.02), name
    assert max(result.max_following) < 0.2
    assert session.machine.state is MachineState.HOMED
    rec.flush()
    r = read_recording(path)
    assert r.setpoints.positions.shape[0] == len(sp)
    np.testing.assert_allclose(r.setpoints.positions, sp, atol=1e-9)
    assert r.feedback.positions.shape[0] > 0.9 * len(sp)
    tx = [f for f in r.can_frames
          if f.direction.value == "tx" and 0x301 <= f.arbitration_id <= 0x308]
    assert len(tx) >= 8 * len(sp)


def test_short_host_stall_changes_nothing(homed):
    session, rec, path = homed
    goal, sp = _line(session, [4.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    stalled = []

    def stall(motion_t):
        if motion_t > 0.5 and not stalled:
            stalled.append(motion_t)
            time.sleep(0.15)  # shorter than the 0.3 s lookahead
    result = run_stream(session, sp, goal, "test", stall=stall)
    assert stalled
    check_final_pose(session, goal)
    assert max(result.max_following) < 0.2
    assert session.safety.tripped is None


def test_long_host_stall_is_a_margin_estop_not_a_jump(homed):
    """The host sees its own margin run out (on the receive thread, from the drives' counters)
    and stops with that reason before the drives would underrun (EMCY 0xFF01)."""
    session, rec, path = homed
    goal, sp = _line(session, [8.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    lookahead_s = session.cfg.stream.lookahead_s

    def stall(motion_t):
        if 0.6 < motion_t < 0.7:
            time.sleep(lookahead_s + 0.5)  # longer than the lookahead
    with pytest.raises(MotionAborted, match="stream margin below 50 ms"):
        run_stream(session, sp, goal, "test", stall=stall)
    assert session.machine.state is MachineState.ESTOP
    rec.flush()
    r = read_recording(path)
    t_start = next(e.host_time_s for e in r.events if e.reason == "stream start")
    streaming = r.feedback.host_time_s >= t_start
    fb = r.feedback.positions[streaming, 0]
    assert fb.size > 100
    # per feedback period: the drives send no TPDO1 between the e-stop (PRE-OPERATIONAL) and
    # the host's NMT start that lets it watch them stand, so two records may lie periods apart
    period_s = session.cfg.stream.period_s
    periods = np.maximum(np.abs(np.diff(r.feedback.drive_time_s[streaming])) / period_s, 1.0)
    steps = np.abs(np.diff(fb)) / periods
    assert steps.max() < 0.2, "the axis jumped"
    assert fb[-1] < 8.0 - 1.0, "the move did not stop"


def test_estop_during_stream_stops_all_eight(homed):
    session, rec, path = homed
    goal, sp = _line(session, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    timer = threading.Timer(0.8, session.safety.trip, args=("test e-stop",))
    timer.start()
    try:
        with pytest.raises(MotionAborted, match="test e-stop"):
            run_stream(session, sp, goal, "test")
    finally:
        timer.cancel()
    assert session.estop_latency_s is not None and np.isfinite(session.estop_latency_s)
    assert all(d.estop_ack_s is not None for d in session.axes.drives)
    # Just after the reaction the motors may still settle by a few microsteps (the 2 ms
    # follow lag, then the detent of a de-energised stepper: < 0.05 mm). A move at this
    # speed would cover millimetres in 0.3 s; after settling nothing may move at all.
    before = session.backend.true_positions()
    time.sleep(0.3)
    settled = session.backend.true_positions()
    time.sleep(0.3)
    after = session.backend.true_positions()
    settle = {n: round(settled[n] - before[n], 6) for n in JOINT_NAMES}
    moved = {n: round(after[n] - settled[n], 6) for n in JOINT_NAMES}
    assert all(abs(v) < 0.05 for v in settle.values()), f"still moving: {settle}"
    assert all(abs(v) < 1e-6 for v in moved.values()), f"still moving after settling: {moved}"
    assert before["J1"] < 9.0
    rec.flush()
    events = read_recording(path).events
    assert any(e.kind == "estop" and "test e-stop" in e.reason for e in events)
    assert any("latency_ms" in (e.fields or {}) for e in events if e.kind == "estop")


def test_drive_heartbeat_loss_trips(homed):
    session, rec, path = homed
    goal, sp = _line(session, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    timer = threading.Timer(0.5, session.backend.faults.pause_heartbeat, args=("J6",))
    timer.start()
    t0 = time.monotonic()
    try:
        with pytest.raises(MotionAborted, match="J6: heartbeat lost"):
            run_stream(session, sp, goal, "test")
    finally:
        timer.cancel()
    # detected within three heartbeat periods of the pause (plus scheduling margin); the
    # reaction after it then watches every joint for stop.hold_window_s before it returns
    assert session.safety.tripped.host_time_s - t0 < 0.5 + 3 * 0.1 + 0.5
    assert time.monotonic() - t0 < 0.5 + 3 * 0.1 + 0.5 + session.cfg.stop.hold_window_s + 1.0


def test_missed_steps_trip_a_monitor(homed):
    session, rec, path = homed
    goal, sp = _line(session, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    timer = threading.Timer(0.5, session.backend.faults.stall, args=("J5", 1.0))
    timer.start()
    try:
        with pytest.raises(MotionAborted):
            run_stream(session, sp, goal, "test")
    finally:
        timer.cancel()
    assert session.machine.state is MachineState.ESTOP
    assert session.safety.tripped.joint in ("J5", None)


def test_jog_refused_before_homing(tmp_path, mech, machine_cfg):
    session, rec = open_session(tmp_path, mech, machine_cfg)
    try:
        session.connect()
        session.enable()
        before = session.backend.true_positions()
        with pytest.raises(MotionAborted, match="home first"):
            jog_pose(session, "x", 1.0)
        time.sleep(0.1)
        assert session.backend.true_positions() == before
    finally:
        session.close()
        rec.close()


def test_failed_homing_names_the_joint_and_leaves_it_unhomed(tmp_path, mech, machine_cfg):
    from dockctl.host.executor.home import home

    session, rec = open_session(tmp_path, mech, machine_cfg)
    try:
        session.connect()
        session.enable()
        session.backend.faults.stall("J3", 3.0)  # the lift stage of stage 1 jams
        with pytest.raises(MotionAborted, match="J3"):
            home(session)
        assert not session.axes.drives[2].homed
        assert session.machine.state is MachineState.ESTOP
    finally:
        session.close()
        rec.close()


def test_limit_switch_trips_and_unhomes(homed):
    session, rec, path = homed
    goal, sp = _line(session, [0.0, 8.0, 0.0, 0.0, 0.0, 0.0])
    timer = threading.Timer(0.6, session.backend.faults.trip_limit, args=("J6", True))
    timer.start()
    try:
        with pytest.raises(MotionAborted, match="J6"):
            run_stream(session, sp, goal, "test")
    finally:
        timer.cancel()
    session.backend.faults.trip_limit("J6", True, active=False)
    session.reset()
    time.sleep(0.2)
    session.enable()
    assert session.machine.state is MachineState.ENABLED  # not HOMED: position suspect
    with pytest.raises(MotionAborted, match="home first"):
        jog_pose(session, "x", 1.0)


def _machine_with_park(tmp_path, park):
    from pathlib import Path

    from dockctl.host.executor.config import load_machine_config

    text = (Path(__file__).resolve().parents[2] / "configs" / "machine.yaml").read_text()
    text = text.replace("  # park_pose: [478.0, 143.0, 1220.0, 0.0, 0.0, 0.0]",
                        f"  park_pose: {park}")
    path = tmp_path / "machine.yaml"
    path.write_text(text)
    return load_machine_config(path)


def test_homing_parks_at_the_configured_pose(tmp_path, mech):
    from dockctl.host.executor.home import home

    park = [479.0, 143.5, 1216.0, 0.0, 0.05, 0.5]
    cfg = _machine_with_park(tmp_path, park)
    assert cfg.homing.park_pose == tuple(park)
    session, rec = open_session(tmp_path, mech, cfg)
    try:
        session.connect()
        session.enable()
        home(session)
        assert session.machine.state is MachineState.HOMED
        pose, _ = measured_pose(session)
        np.testing.assert_allclose(pose.as_array()[:3], park[:3], atol=0.02)
        np.testing.assert_allclose(pose.as_array()[3:], park[3:], atol=0.005)
        truth = session.backend.true_positions()
        expected = inverse(mech, np.asarray(park)[None, :])[0]
        for j, name in enumerate(JOINT_NAMES):
            assert truth[name] == pytest.approx(expected[j], abs=0.02), name
    finally:
        session.close()
        rec.close()


def test_unreachable_park_pose_is_refused_before_homing(tmp_path, mech):
    from dockctl.host.errors import ReachError
    from dockctl.host.executor.home import home

    cfg = _machine_with_park(tmp_path, [478.0, 143.0, 1300.0, 0.0, 0.0, 0.0])
    session, rec = open_session(tmp_path, mech, cfg)
    try:
        session.connect()
        session.enable()
        before = session.backend.true_positions()
        with pytest.raises(ReachError, match="J3 would need"):
            home(session)
        time.sleep(0.1)
        assert session.backend.true_positions() == before
    finally:
        session.close()
        rec.close()
