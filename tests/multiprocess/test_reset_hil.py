"""E-stop latched until ``dockctl reset``, a reset that keeps the lifts, and the small stops,
across processes: the virtual axes of the shipped ``configs/virtual-drives.yaml`` (lifts
back-driven at 2 mm/s when de-energised) in process A, every ``dockctl`` in a process of its
own, the test process listening on the bus (udp_multicast, interface-local group, a port of
this module's own).

The lifts' movement is read from the drives' own TPDO1 over the bus, against the position the
drives reported by SDO (``status --query``) before the reset.
"""

from __future__ import annotations

import signal
import threading
import time

import can
import numpy as np
import pytest
from dockctl.host.planning import load_mechanism
from dockctl.host.recording import read_recording
from dockctl.protocol.cia402 import State, state_from_statusword
from dockctl.protocol.pdo import FeedbackPdo
from fault_rig import sdo_download
from mp_rig import (
    LONG_REACH_MM,
    PLAN_FAST,
    ROOT,
    SCALINGS,
    STILL_MM,
    VirtualAxes,
    bus_args,
    dockctl,
    estop_events,
    far_goal,
    goal_arg,
    joints_now,
    open_bus,
    pose_of,
    prepare,
    run_dockctl,
    start_long_dock,
    unique_port,
    wait_until_moving,
)

pytestmark = pytest.mark.multiprocess

SHIPPED_DRIVES = ROOT / "configs" / "virtual-drives.yaml"
LIFTS = (2, 6)  # J3, J7
LIFT_MOVE_MM = 0.5
ABORT_CONNECTION_OPTION_CODE = 0x6007


@pytest.fixture(scope="module")
def axes(module_dir):
    """The shipped drive configuration (lifts back-driven), one process for the module."""
    va = VirtualAxes(module_dir, SHIPPED_DRIVES)
    try:
        yield va.ensure()
    finally:
        va.close()


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


def _query(port: int, out, name: str) -> dict:
    r = run_dockctl(["status", "--query", "--json", *bus_args(port)], out, name, 30)
    assert r.rc == 0, r.stderr + r.diagnosis
    return {d["joint"]: d for d in r.json()["drives"]}


def _positions(rows: dict) -> np.ndarray:
    return np.array([rows[f"J{i}"].get("position_mm", rows[f"J{i}"].get("position_deg"))
                     for i in range(1, 9)], dtype=float)


def _reset_heard(axes, out, name: str, after_s: float = 2.0):
    """``dockctl reset`` while the test process listens, from before its NMT Start until
    ``after_s`` after it ended: (result, J1..J8 TPDO1 positions heard, the last statusword
    of each node)."""
    positions: dict[int, list[float]] = {}
    statuswords: dict[int, int] = {}
    done = threading.Event()

    def listen() -> None:
        bus = open_bus(axes.port)
        try:
            while not done.is_set():
                msg = bus.recv(0.05)
                if msg is None or not 0x181 <= msg.arbitration_id <= 0x188:
                    continue
                fb = FeedbackPdo.decode(msg.arbitration_id, bytes(msg.data))
                n = msg.arbitration_id - 0x180
                positions.setdefault(n, []).append(SCALINGS[n - 1].from_counts(fb.position_counts))
                statuswords[n] = fb.statusword
        finally:
            bus.shutdown()

    t = threading.Thread(target=listen)
    t.start()
    time.sleep(0.2)
    try:
        r = run_dockctl(["reset", *bus_args(axes.port)], out, name, 30)
        time.sleep(after_s)
    finally:
        done.set()
        t.join(5)
    return r, positions, statuswords


def _estop_frame(port: int) -> None:
    """The e-stop frame ``000#8000`` from the test process (what ``dockctl estop`` sends)."""
    bus = open_bus(port)
    try:
        bus.send(can.Message(arbitration_id=0x000, data=bytes([0x80, 0x00]),
                             is_extended_id=False))
    finally:
        bus.shutdown()


def _lift_excursion_mm(heard: dict[int, list[float]], before: np.ndarray) -> np.ndarray:
    """Per lift, the largest distance of any TPDO1 position heard from ``before``."""
    out = []
    for j in LIFTS:
        rows = heard.get(j + 1, [])
        assert len(rows) > 100, f"J{j + 1}: only {len(rows)} TPDO1 frames heard during the reset"
        out.append(max(abs(p - before[j]) for p in rows))
    return np.array(out)


def test_estop_is_latched_across_processes_until_reset_and_reset_keeps_the_lifts(axes, module_dir):
    home = prepare(axes, module_dir, "latch")
    if home:
        r = run_dockctl(["home", *bus_args(axes.port)], module_dir, "latch-home", 90)
        assert r.rc == 0, r.stderr + r.diagnosis
        axes.homed = True
    c = run_dockctl(["estop", *bus_args(axes.port), "--json"], module_dir, "latch-estop", 30)
    assert c.rc == 0, c.stderr + c.diagnosis
    before = _positions(_query(axes.port, module_dir, "latch-q1"))
    goal = goal_arg(pose_of(load_mechanism(), np.zeros(8)) + [2.0, 1.0, 0.5, 0, 0, 0])
    for verb in (["dock", "--goal", goal, *PLAN_FAST], ["jog", "z", "+1"], ["home"]):
        r = run_dockctl([*verb, *bus_args(axes.port)], module_dir, f"latch-{verb[0]}", 60)
        last = r.stderr.strip().splitlines()[-1]
        assert r.rc == 3, r.stderr + r.diagnosis
        assert "Traceback" not in r.stderr
        assert last.startswith(f"dockctl {verb[0]}: refused: E-STOP latched since "), last
        assert "UTC" in last and "e-stop frame on the bus" in last and "dockctl reset" in last
    after = _positions(_query(axes.port, module_dir, "latch-q2"))
    assert np.abs(after - before).max() <= STILL_MM, f"moved while latched: {before} -> {after}"
    st = run_dockctl(["status", "--query", *bus_args(axes.port)], module_dir, "latch-st1", 30)
    assert st.rc == 0, st.stderr + st.diagnosis
    line = st.stdout.strip().splitlines()[-1]
    assert line.startswith("E-STOP latched since ") and "dockctl reset" in line, st.stdout
    r, heard, _ = _reset_heard(axes, module_dir, "latch-reset")
    assert r.rc == 0, r.stderr + r.diagnosis
    moved = _lift_excursion_mm(heard, before)
    assert moved.max() < LIFT_MOVE_MM, f"lifts moved {moved} mm during the reset"
    for j in LIFTS:
        assert f"J{j + 1}: QUICK STOP ACTIVE, holding" in r.stdout, r.stdout
    st = run_dockctl(["status", "--query", "--json", *bus_args(axes.port)], module_dir,
                     "latch-st2", 30)
    assert st.rc == 0 and st.json()["estop_latched"] is None, st.stdout + st.stderr
    print(f"reset after estop: lifts J3, J7 moved {moved[0]:.3f}, {moved[1]:.3f} mm "
          f"(TPDO1 over the bus) {r.diagnosis}")
    jog = run_dockctl(["jog", "z", "+1", *bus_args(axes.port)], module_dir, "latch-jog", 60)
    assert jog.rc == 0, jog.stderr + jog.diagnosis
    time.sleep(0.6)  # past the drives' 0.25 s host heartbeat timeout
    st = run_dockctl(["status", "--json", *bus_args(axes.port)], module_dir, "latch-st", 30)
    faults = {d["joint"]: d["last_fault"] for d in st.json()["drives"]}
    assert "HOST_HEARTBEAT_LOST" not in faults.values(), f"after an orderly end: {faults}"


def test_reset_fault_resets_a_faulted_drive_and_keeps_the_lifts(axes, mech, module_dir):
    # J1 takes the next e-stop as a fault (0x6007 = 1): it ends in FAULT
    b = None
    try:
        axes.ensure()
        assert sdo_download(axes.port, 1, ABORT_CONNECTION_OPTION_CODE, 0, 1, 2)
        b, _, _ = start_long_dock(axes, mech, module_dir, "fault")
        wait_until_moving(axes, b)
        _estop_frame(axes.port)  # at once: a process start-up under load may come too late
        assert b.wait(40) == 3, b.stderr
        time.sleep(0.3)
        rows = _query(axes.port, module_dir, "fault-q")
        assert rows["J1"]["cia402"] == "FAULT", rows["J1"]
        before = _positions(rows)
        r, heard, statuswords = _reset_heard(axes, module_dir, "fault-reset")
        assert r.rc == 0, r.stderr + r.diagnosis
        assert "J1: SWITCH ON DISABLED" in r.stdout and "(found FAULT)" in r.stdout, r.stdout
        moved = _lift_excursion_mm(heard, before)
        assert moved.max() < LIFT_MOVE_MM, f"lifts moved {moved} mm during the reset"
        assert state_from_statusword(statuswords[1]) is not State.FAULT, hex(statuswords[1])
        print(f"reset of a FAULT J1: lifts moved {moved[0]:.3f}, {moved[1]:.3f} mm {r.diagnosis}")
    finally:
        if b is not None:
            b.close()
        sdo_download(axes.port, 1, ABORT_CONNECTION_OPTION_CODE, 0, 3, 2)


def _nmt_frame(port: int, command: int, node: int) -> None:
    bus = open_bus(port)
    try:
        bus.send(can.Message(arbitration_id=0x000, data=bytes([command, node]),
                             is_extended_id=False))
    finally:
        bus.shutdown()


def test_reset_after_the_lifts_rebooted_leaves_them_holding(axes, module_dir):
    """A drive that rebooted (NMT reset node, a power cycle) lost its configuration: its quick
    stop option is back at the default 2 (ramp, then power off). The reset writes the
    configuration again before it enables anything, so the lifts stay in QUICK STOP ACTIVE,
    still so 2 s after the reset ended, and do not sink."""
    prepare(axes, module_dir, "reboot")
    _estop_frame(axes.port)
    time.sleep(0.3)
    for node in (3, 7):
        _nmt_frame(axes.port, 0x81, node)  # reset node: every object back to its default
    time.sleep(0.5)  # boot-up
    axes.homed = False  # a rebooted stepper forgets its place
    r, heard, statuswords = _reset_heard(axes, module_dir, "reboot-reset", after_s=2.0)
    assert r.rc == 0, r.stderr + r.diagnosis
    for j in LIFTS:
        assert f"J{j + 1}: QUICK STOP ACTIVE, holding" in r.stdout, r.stdout
        state = state_from_statusword(statuswords[j + 1])
        assert state is State.QUICK_STOP_ACTIVE, f"J{j + 1} 2 s after the reset: {state}"
        rows = heard[j + 1]
        assert len(rows) > 100, f"J{j + 1}: only {len(rows)} TPDO1 frames heard"
        sank = max(rows) - min(rows)
        assert sank < LIFT_MOVE_MM, f"J{j + 1} moved {sank:.3f} mm during the reset"
    print(f"reset after the lifts rebooted: {r.diagnosis}")


def test_reset_beside_a_running_dock_is_refused_and_the_dock_goes_on(axes, mech, module_dir):
    home = prepare(axes, module_dir, "beside")
    here = joints_now(axes.port) if not home else np.zeros(8)
    goal = far_goal(mech, here, LONG_REACH_MM)
    rec_path = module_dir / "beside.mcap"
    # the average-optimal point under a 40 s bound (not the fastest, ~6 s): a dock of 10-40 s,
    # so the reset, started as the stream starts, lands mid-dock even after a slow start-up
    b = dockctl(["dock", *home, "--goal", goal_arg(goal), "--population", "12", "--iterations",
                 "5", "--t-max-s", "40", *bus_args(axes.port), "--record", str(rec_path)],
                module_dir, "beside-B")
    try:
        b.wait_for_stderr("docking:", 90.0)
        axes.homed = True
        r = run_dockctl(["reset", *bus_args(axes.port)], module_dir, "beside-reset", 30)
        running = b.poll() is None
        rc_b = b.wait(120)
        why = b.stderr + b.diagnosis()
    finally:
        b.close()
    assert running, f"the dock ended before the reset did: {why}"
    assert r.rc == 4, r.stderr + r.diagnosis
    assert "another host is driving this bus" in r.stderr.strip().splitlines()[-1], r.stderr
    assert rc_b == 0, why
    assert not estop_events(read_recording(rec_path)), "the dock was stopped"


def test_a_dock_started_with_sigint_ignored_still_estops_on_sigint(axes, mech, module_dir):
    def ignore_sigint() -> None:  # as a shell starts a script's background job
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    b, rec_path, _ = start_long_dock(axes, mech, module_dir, "ign", preexec_fn=ignore_sigint)
    try:
        wait_until_moving(axes, b)
        b.signal(signal.SIGINT)
        rc = b.wait(30)
        stderr = b.stderr + b.diagnosis()
    finally:
        b.close()
    assert rc == 3, stderr
    assert "dockctl dock: dock interrupted: E-STOP" in stderr, stderr
    assert any("operator interrupt" in e.reason for e in estop_events(read_recording(rec_path)))


def test_bad_time_bound_is_refused_before_anything_is_sent(axes, module_dir):
    goal = goal_arg(pose_of(load_mechanism(), np.zeros(8)) + [2.0, 1.0, 0.5, 0, 0, 0])
    rec = module_dir / "tmax.mcap"
    host_frames: list[int] = []

    def listen() -> None:
        bus = open_bus(axes.port)
        try:
            end = time.monotonic() + 3.0
            while (left := end - time.monotonic()) > 0:
                msg = bus.recv(left)
                if msg is not None and (msg.arbitration_id in (0x000, 0x080, 0x77F)
                                        or 0x200 <= msg.arbitration_id < 0x280
                                        or 0x600 <= msg.arbitration_id < 0x680):
                    host_frames.append(msg.arbitration_id)
        finally:
            bus.shutdown()

    t = threading.Thread(target=listen)
    t.start()
    try:
        r = run_dockctl(["dock", "--home", "--goal", goal, "--t-max-s", "0.001",
                         *bus_args(axes.port), "--record", str(rec)], module_dir, "tmax", 30)
    finally:
        t.join(10)
    assert r.rc == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dockctl dock: --t-max-s 0.001: "), r.stderr
    assert not rec.exists(), "a recording was written"
    assert not host_frames, f"frames sent: {[hex(i) for i in host_frames]}"


def test_estop_that_no_drive_acknowledges_exits_4(module_dir):
    port = unique_port()  # silent: no drives
    r = run_dockctl(["estop", *bus_args(port)], module_dir, "estop-none", 30)
    assert r.rc == 4, r.stderr + r.stdout
    assert "no drive acknowledged" in r.stderr.strip().splitlines()[-1], r.stderr
