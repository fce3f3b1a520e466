"""The guards across processes: the virtual axes in process A, ``dockctl`` in process B, the
test process C as a second transmitter on the same udp_multicast bus (interface-local group,
this module's own port).

* No step: after an encoder glitch on an idle J1 (0x2020, as an integration tool would inject
  it) the next dock is refused before anything moves, exit 3, saying to re-home the pair; the
  re-homed pair docks again.
* A quick stop from another process travels no further than braking from the speed then.
* Every EMCY with an error code trips B, whatever its manufacturer bytes; 0x0000 does not.
* A second transmitter (TPDO1 forged ahead of J1's own, SYNC, NMT, host heartbeat, a drive's
  boot-up) trips B with a reason naming the frame.
* ``replay --execute`` of a crafted recording (too fast, cut off, torn) is refused (exit 2)
  before homing, and nothing moves.
"""

from __future__ import annotations

import threading
import time

import can
import numpy as np
import pytest
from dockctl.host.planning import load_mechanism
from dockctl.host.recording import read_recording
from dockctl.protocol.pdo import FeedbackPdo
from crafted import quintic_x, truncate, write_setpoints
from fault_rig import FAULT_INJECTION, sdo_download
from mp_rig import (
    LINEAR,
    PLAN_FAST,
    SCALINGS,
    STILL_MM,
    Proc,
    bus_args,
    dockctl,
    far_goal,
    goal_arg,
    joints_now,
    open_bus,
    prepare,
    run_dockctl,
    wait_until_moving,
)

pytestmark = pytest.mark.multiprocess

GLITCH_SUB = 5  # 0x2020:05, INTEGER32: one jump of the feedback by this many counts
#: 0x6085 quick-stop deceleration of the drives: 50000 counts/s² (docs/protocol.md §4)
QUICK_STOP_DECEL_MM_S2 = 50.0
JOG_MM = 12.0


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


@pytest.fixture(scope="module")
def homed(axes, module_dir):
    """The drives homed once for the module (later tests reset and re-use them)."""
    prepare(axes, module_dir, "home")
    r = run_dockctl(["home", *bus_args(axes.port), "--record", str(module_dir / "home.mcap")],
                    module_dir, "home", 120)
    assert r.rc == 0, r.stderr + r.diagnosis
    axes.homed = True
    return axes


def _jog_towards_zero(axes, out, name: str, mm: float = JOG_MM) -> tuple[Proc, object]:
    """Start ``dockctl jog x ±mm`` in process B (towards the middle of J1's stroke)."""
    prepare(axes, out, name)
    j1 = joints_now(axes.port)[0]
    delta = -mm if j1 > 0 else mm
    rec = out / f"{name}.mcap"
    b = dockctl(["jog", "x", f"{delta:+g}", *bus_args(axes.port), "--record", str(rec)], out,
                f"{name}-B")
    return b, rec


def _send(port: int, can_id: int, data: bytes) -> float:
    bus = open_bus(port)
    try:
        bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
        return time.time()
    finally:
        bus.shutdown()


def _during_jog(homed, out, name: str, hostile) -> tuple[int, str, object]:
    """B jogs; once J1 moves, ``hostile(port)`` runs in this process; B's exit, stderr and
    recording."""
    b, rec = _jog_towards_zero(homed, out, name)
    try:
        wait_until_moving(homed, b)
        hostile(homed.port)
        rc = b.wait(40)
        err = b.stderr.rstrip() + "\n" + b.diagnosis()  # the diagnosis is the last line
    finally:
        b.close()
    return rc, err, read_recording(rec)


# ---- no step, ever ----------------------------------------------------------------------------
def _line_with(stderr: str, words: str) -> str:
    """The ``dockctl …:`` line of stderr that holds ``words`` ('' if none)."""
    found = [ln for ln in stderr.splitlines() if ln.startswith("dockctl") and words in ln]
    return found[-1] if found else ""


@pytest.mark.parametrize("counts, words", [(1500, "starts away from the measured joints"),
                                           (3000, "no rigid segment")])
def test_a_glitched_idle_joint_refuses_the_next_dock_before_anything_moves(
        homed, mech, module_dir, counts, words):
    prepare(homed, module_dir, f"glitch{counts}")
    assert sdo_download(homed.port, 1, FAULT_INJECTION, GLITCH_SUB, counts, 4)
    try:
        before = joints_now(homed.port)
        goal = far_goal(mech, before, (10.0, 4.0, 2.0))
        rec = module_dir / f"glitch{counts}.mcap"
        r = run_dockctl(["dock", "--goal", goal_arg(goal), *PLAN_FAST, *bus_args(homed.port),
                         "--record", str(rec)], module_dir, f"glitch{counts}-dock", 120)
        after = joints_now(homed.port)
    finally:  # the advice, which later tests rely on: re-home the pair
        home = run_dockctl(["home", "--joints", "J1,J5", *bus_args(homed.port), "--record",
                            str(module_dir / f"glitch{counts}-rehome.mcap")], module_dir,
                           f"glitch{counts}-rehome", 120)
    assert r.rc == 3, r.stderr + r.diagnosis
    line = _line_with(r.stderr, words)
    assert line and "dockctl home --joints J1,J5" in line, r.stderr
    assert "Traceback" not in r.stderr
    assert np.abs(after - before)[LINEAR].max() <= STILL_MM, f"moved: {before} -> {after}"
    recording = read_recording(rec)
    assert not [e for e in recording.events if e.reason == "stream start"], "a stream started"
    assert not [e for e in recording.events if e.kind == "estop"], "refused, not e-stopped"
    # the advice works: the re-homed pair docks (after the held lifts' report of the home
    # command's heartbeat ending, 250 ms after it, so that it cannot land inside this dock)
    assert home.rc == 0, home.stderr + home.diagnosis
    time.sleep(1.0)
    again = run_dockctl(["dock", "--goal", goal_arg(goal), *PLAN_FAST, *bus_args(homed.port),
                         "--record", str(module_dir / f"glitch{counts}-dock2.mcap")],
                        module_dir, f"glitch{counts}-dock2", 120)
    assert again.rc == 0, again.stderr + again.diagnosis


# ---- a quick stop travels no further than braking from the speed then -------------------------
class _J1Feedback:
    """J1's TPDO1 positions and frame stamps, heard in this process while it runs."""

    def __init__(self, port: int) -> None:
        self.frames: list[tuple[float, float]] = []
        self._stop = threading.Event()
        self._bus = open_bus(port)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._bus.recv(0.05)
            if msg is not None and msg.arbitration_id == 0x181 and len(msg.data) == 8:
                fb = FeedbackPdo.decode(0x181, bytes(msg.data))
                self.frames.append((msg.timestamp, SCALINGS[0].from_counts(fb.position_counts)))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._bus.shutdown()


def test_a_quick_stop_from_another_process_travels_no_further_than_braking_allows(
        homed, module_dir):
    """B jogs 40 mm; once J1 has covered 15 mm (near its 19 mm/s cruise) this process sends the
    e-stop frame; J1's travel after it, from the drives' own feedback heard here, is within
    v²/(2·0x6085) of the speed then, plus one frame's latency at that speed."""
    b, rec = _jog_towards_zero(homed, module_dir, "qstop", 40.0)
    heard = _J1Feedback(homed.port)
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and b.poll() is None:
            frames = list(heard.frames)
            if frames and abs(frames[-1][1] - frames[0][1]) >= 15.0:
                break
            time.sleep(0.005)
        stop_s = _send(homed.port, 0x000, b"\x80\x00")
        rc = b.wait(40)
        err = b.stderr.rstrip() + "\n" + b.diagnosis()
    finally:
        heard.close()
        b.close()
    assert rc == 3, err
    before = [(t, p) for t, p in heard.frames if t <= stop_s]
    assert len(before) >= 6, "J1's feedback before the stop was not heard"
    (t0, p0), (t1, p1) = before[-6], before[-1]
    speed = abs(p1 - p0) / (t1 - t0)
    assert speed > 10.0, f"J1 was not near its cruise at the stop ({speed:.2f} mm/s)"
    at_stop = p1 + (p1 - p0) / (t1 - t0) * (stop_s - t1)
    final = joints_now_after_reset(homed, module_dir)
    travel = abs(final[0] - at_stop)
    allowed = speed ** 2 / (2 * QUICK_STOP_DECEL_MM_S2) + speed * 0.005 + 0.02
    print(f"quick stop from {speed:.2f} mm/s: J1 travelled {travel:.3f} mm after the e-stop "
          f"frame (braking at {QUICK_STOP_DECEL_MM_S2:g} mm/s² allows {allowed:.3f} mm) "
          f"{b.diagnosis()}")
    assert travel <= allowed, f"travelled {travel:.3f} mm, braking allows {allowed:.3f} mm"
    assert _line_with(err, "e-stop on the bus"), err


def joints_now_after_reset(axes, out) -> np.ndarray:
    r = run_dockctl(["reset", *bus_args(axes.port)], out, "qstop-reset", 30)
    assert r.rc == 0, r.stderr + r.diagnosis
    return joints_now(axes.port)


# ---- every EMCY with an error code trips ------------------------------------------------------
def test_an_emcy_whose_bytes_are_not_a_kyct_statusword_trips(homed, module_dir):
    frame = bytes.fromhex("104309ffffffffff")  # 0x4310 temperature, no KYCT statusword
    rc, err, rec = _during_jog(homed, module_dir, "emcy-foreign",
                               lambda port: _send(port, 0x081, frame))
    assert rc == 3, err
    assert "J1" in _line_with(err, "0x4310"), err
    assert [e for e in rec.events if e.kind == "fault" and "0x4310" in e.reason]


def test_an_error_reset_emcy_is_information_not_a_trip(homed, module_dir):
    frame = bytes.fromhex("000000ffffffffff")
    rc, err, rec = _during_jog(homed, module_dir, "emcy-reset",
                               lambda port: _send(port, 0x081, frame))
    assert rc == 0, err
    assert [e for e in rec.events if e.kind == "info" and "NO_ERROR" in e.reason]
    assert not [e for e in rec.events if e.kind == "estop"]


# ---- a second transmitter ---------------------------------------------------------------------
def _forge_j1_feedback(port: int, seconds: float = 1.0) -> None:
    """For every TPDO1 of J1 heard, send one with the next period counter and 0.245 mm more,
    so that it arrives just ahead of the drive's own."""
    bus = open_bus(port)
    try:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            msg = bus.recv(0.05)
            if msg is None or msg.arbitration_id != 0x181 or len(msg.data) != 8:
                continue
            fb = FeedbackPdo.decode(0x181, bytes(msg.data))
            forged = FeedbackPdo(1, fb.position_counts + 245, fb.statusword,
                                 (fb.period_counter + 1) % 65536)
            bus.send(can.Message(arbitration_id=0x181, data=forged.encode()[1],
                                 is_extended_id=False))
    finally:
        bus.shutdown()


@pytest.mark.parametrize("name, hostile, words", [
    ("tpdo1", _forge_j1_feedback, "two TPDO1 from J1 (node 1)"),
    ("sync", lambda port: _send(port, 0x080, b"\x05"), "SYNC 080#05"),
    ("nmt", lambda port: _send(port, 0x000, b"\x01\x00"), "NMT command 000#0100"),
    ("heartbeat", lambda port: _send(port, 0x77F, b"\x05"), "host heartbeat 0x77F 77F#05"),
    ("boot-up", lambda port: _send(port, 0x702, b"\x00"), "J2 (node 2) booted mid-session"),
])
def test_a_second_transmitter_trips_naming_the_frames(homed, module_dir, name, hostile, words):
    rc, err, rec = _during_jog(homed, module_dir, f"second-{name}", hostile)
    assert rc == 3, err
    assert " at " in _line_with(err, words), err
    assert "Traceback" not in err
    assert [e for e in rec.events if e.kind == "estop" and words in e.reason]


# ---- replay --execute verifies first ----------------------------------------------------------
@pytest.mark.parametrize("name, craft, words", [
    ("fast", lambda p: write_setpoints(p, quintic_x(32.0, 1.5)), "mm/s vs limit 20"),
    ("cut", lambda p: write_setpoints(p, quintic_x(5.0, 6.0)[:300]), "does not end at rest"),
    ("torn", lambda p: truncate(write_setpoints(p, quintic_x(5.0, 6.0))), "truncated"),
])
def test_a_crafted_recording_is_refused_before_homing_and_nothing_moves(
        homed, module_dir, name, craft, words):
    """A recording in dockctl's layout with 40 mm/s setpoints, one cut off mid-motion and one
    torn: ``replay --execute --home`` refuses each with exit 2 before homing (the drives are
    heard where they were, still homed) and writes no recording."""
    prepare(homed, module_dir, f"replay-{name}")
    path = craft(module_dir / f"crafted-{name}.mcap")
    before = joints_now(homed.port)
    out = module_dir / f"replay-{name}-run.mcap"
    r = run_dockctl(["replay", str(path), "--execute", "--home", *bus_args(homed.port),
                     "--record", str(out)], module_dir, f"replay-{name}", 60)
    after = joints_now(homed.port)
    assert r.rc == 2, r.stderr + r.diagnosis
    assert _line_with(r.stderr, words) and "Traceback" not in r.stderr, r.stderr
    assert np.abs(after - before)[LINEAR].max() <= STILL_MM, f"moved: {before} -> {after}"
    assert not out.exists(), "a refused replay left a recording"
    assert r.wall_s < 15.0, f"refused only after {r.wall_s:.1f} s (homing?)"
