"""SIGKILL across processes: of the dock process B (the drives stop on the lost host heartbeat,
the recording salvages) and of the virtual-axes process A (B e-stops within its detection time).
One virtual-axes process per module, on its own udp_multicast port (interface-local group);
the SIGKILL of A comes last.
"""

from __future__ import annotations

import signal

import numpy as np
import pytest
from dockctl.host.planning import load_mechanism
from dockctl.host.recording import read_recording
from mp_rig import (
    LINEAR,
    STILL_MM,
    Listener,
    bus_args,
    first_estop,
    ik,
    run_dockctl,
    start_long_dock,
    stream_start_s,
    wait_until_moving,
)

pytestmark = pytest.mark.multiprocess


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


# ---- 3. SIGKILL of the dock process -----------------------------------------------------------
def test_sigkill_of_the_dock_stops_the_drives_and_the_recording_salvages(axes, mech, module_dir):
    b, rec_path, goal = start_long_dock(axes, mech, module_dir, "killB")
    try:
        wait_until_moving(axes, b)
        t_kill = b.signal(signal.SIGKILL)
        b.wait(10)
    finally:
        b.close()
    heard = Listener(axes.port).collect(2.2)  # from just after the kill
    codes = {(n, code) for _, n, code in heard.emcy}
    assert {(n, 0x8130) for n in range(1, 9)} <= codes, f"EMCY heard: {sorted(codes)}"
    t_emcy = max(t for t, _, code in heard.emcy if code == 0x8130)
    assert t_emcy - t_kill < 0.25 + 0.5, "drives noticed the lost host heartbeat late"
    # still: over the last second of the window no joint moves by one grating line
    late = [[p for t, p in heard.positions.get(n, []) if t > t_kill + 1.2] for n in range(1, 9)]
    assert all(len(p) > 10 for p in late), [len(p) for p in late]
    spans = np.array([max(p) - min(p) for p in late])
    assert spans[LINEAR].max() <= STILL_MM, f"moving after the kill: {spans}"
    q_final = heard.last_positions()
    status = run_dockctl(["status", *bus_args(axes.port), "--json"], module_dir, "killB-st", 30)
    assert status.rc == 0, status.stderr + status.diagnosis
    drives = status.json()["drives"]
    assert all(d["cia402"] == "QUICK STOP ACTIVE" for d in drives), drives
    assert all(d["last_fault"] == "HOST_HEARTBEAT_LOST" for d in drives), drives
    rec = read_recording(rec_path)
    assert rec.salvaged, "a SIGKILLed writer cannot have finished the file"
    fb = rec.feedback
    assert len(fb) > 50
    assert t_kill - fb.host_time_s[-1] < 1.0, (
        f"salvaged feedback ends {t_kill - fb.host_time_s[-1]:.2f} s before the kill")
    t0 = stream_start_s(rec)
    assert fb.host_time_s[-1] > t0, "no feedback of the stream salvaged"
    want = ik(mech, goal)
    assert abs(want[0] - q_final[0]) > 1.0, "J1 reached its goal: the kill was not mid-move"
    print(f"SIGKILL B: last EMCY 0x8130 {(t_emcy - t_kill) * 1000:.0f} ms after the kill; "
          f"salvaged {rec.messages_read} messages, feedback up to "
          f"{(t_kill - fb.host_time_s[-1]) * 1000:.0f} ms before the kill")


# ---- 4. SIGKILL of the virtual axes mid-dock (last: it ends the module's drives) -----------
ESTOP_S = 1.0  # configs/machine.yaml timeouts.estop_s: how long B waits for the drives' reports


@pytest.fixture(scope="module")
def drives_killed(axes, mech, module_dir):
    b, rec_path, _ = start_long_dock(axes, mech, module_dir, "killA")
    try:
        wait_until_moving(axes, b)
        t_kill = axes.proc.signal(signal.SIGKILL)
        rc = b.wait(90)
        stderr = b.stderr
        why = stderr + b.diagnosis()
        t_exit = b.ended_s
    finally:
        b.close()
        axes.proc.wait(10)
    return rc, stderr, why, t_kill, t_exit, read_recording(rec_path)


def test_sigkill_of_the_drives_is_an_estop_within_the_detection_time(drives_killed):
    rc, stderr, why, t_kill, t_exit, rec = drives_killed
    assert rc == 3, why
    assert "Traceback" not in stderr
    assert not rec.salvaged, rec.salvage_reason
    trip = first_estop(rec)
    assert "feedback lost" in trip.reason or "heartbeat lost" in trip.reason, trip.reason + why
    detect = trip.host_time_s - t_kill
    # configs/machine.yaml: feedback timeout 0.25 s, heartbeat 3 x 100 ms (the last heartbeat
    # may be up to one period, plus jitter, older than the kill); + one loop period and a
    # scheduling margin on this loaded 2-core machine
    assert 0.1 < detect < 0.30 + 0.25, f"e-stop {detect:.3f} s after the kill"
    last_line = stderr.strip().splitlines()[-1]
    # with no drive left to report, no joint is verified held: the lifts lead the line, loud
    assert last_line.startswith("dockctl dock: LIFT J3 NOT VERIFIED (NO FEEDBACK); LIFT J7 "
                                "NOT VERIFIED (NO FEEDBACK). dock aborted: "), stderr
    assert "lost" in last_line and "J1 NOT VERIFIED (no feedback)" in last_line, stderr
    assert rec.feedback.host_time_s[-1] > t_kill - 0.1, "feedback stopped before the kill"
    print(f"SIGKILL A: B e-stopped {detect * 1000:.0f} ms after the kill ({trip.reason!r}), "
          f"exited {t_exit - t_kill:.1f} s after it")


def test_dock_exits_promptly_once_the_drives_are_lost(drives_killed):
    rc, _, why, _, t_exit, rec = drives_killed
    if rc != 3:
        pytest.fail(f"precondition: B did not exit 3: {why}")
    trip = first_estop(rec)
    # the e-stop, the wait for the drives' reports, then nothing left to talk to
    assert t_exit - trip.host_time_s < ESTOP_S + 2.0, (
        f"B exited {t_exit - trip.host_time_s:.1f} s after its e-stop")
