"""Lifts never drop, and the host says what held each joint: faults on a lift mid-dock across
processes, with the shipped drive configuration (configs/virtual-drives.yaml: J3/J7 loaded,
back-driven at 2 mm/s when de-energised, each with a holding brake).

The virtual axes run in process A, ``dockctl dock`` in B; the fault comes from this process:
an SDO download to 0x2020 (negative limit switch or stall on J3, encoder glitch on J7) or an
NMT reset of J3 (``000#8103``). This process listens to the bus throughout and measures how far
the lift moved after B's e-stop frame, on the frames' own timestamps (TPDO1 positions), and
reads the drive's ground truth (0x2030:09) before the fault and 2 s after the stop. With the
brake switched off in a copy of the configuration, B must say NOT HELD for the lift, with its
speed, in its last line and in the recording.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np
import pytest
import yaml
from dockctl.host.planning import load_mechanism
from dockctl.host.recording import read_recording
from dockctl.protocol.cia402 import SW_HOMED
from dockctl.protocol.errors import DecodeError
from dockctl.protocol.pdo import FeedbackPdo
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind
from fault_rig import ENCODER_GLITCH, STALL, Injection, clear_all, inject
from mp_rig import (
    PLAN_FAST,
    ROOT,
    SCALINGS,
    VirtualAxes,
    bus_args,
    dockctl,
    far_goal,
    first_estop,
    goal_arg,
    open_bus,
    run_dockctl,
    wait_until_moving,
)

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

SHIPPED = ROOT / "configs" / "virtual-drives.yaml"
NEGATIVE_LIMIT = Injection(6, 1, 1)  # 0x2020:06 bit 0: the negative limit switch
AXIS_PHYSICS, TRUE_POSITION = 0x2030, 9
#: the product's bound (docs/reliability.md): a lift moves less than this after a stop
HELD_MM = 0.5
AFTER_STOP_S = 2.0
REACH_MM = (30.0, 10.0, 8.0)  # a dock of ~5 s that moves the lifts (z)


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


@pytest.fixture(scope="module")
def shipped_axes(module_dir):
    va = VirtualAxes(module_dir, config=SHIPPED)
    try:
        yield va.ensure()
    finally:
        va.close()


@dataclass
class Tap:
    """Every TPDO1 and NMT frame on the bus, stamped on this process's monotonic clock from
    the frame's own (socket) timestamp, heard by a thread of this process."""

    port: int
    feedback: dict[int, list[tuple[float, float, int]]] = field(default_factory=dict)
    nmt: list[tuple[float, bytes]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._stop = threading.Event()
        self._bus = open_bus(self.port)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        wall_to_mono = time.monotonic() - time.time()
        while not self._stop.is_set():
            msg = self._bus.recv(0.05)
            if msg is None:
                continue
            t = msg.timestamp + wall_to_mono if msg.timestamp else time.monotonic()
            cid, data = msg.arbitration_id, bytes(msg.data)
            if cid == 0x000 and len(data) == 2:
                self.nmt.append((t, data))
            elif 0x181 <= cid <= 0x188:
                try:
                    fb = FeedbackPdo.decode(cid, data)
                except (DecodeError, ValueError):
                    continue
                n = cid - 0x180
                self.feedback.setdefault(n, []).append(
                    (t, SCALINGS[n - 1].from_counts(fb.position_counts), fb.statusword))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._bus.shutdown()

    def estop_s(self, after_s: float) -> float:
        found = [t for t, d in self.nmt if d == b"\x80\x00" and t > after_s]
        assert found, f"no e-stop frame heard after the fault; NMT frames: {self.nmt}"
        return found[0]

    def window(self, node: int, start_s: float, length_s: float) -> np.ndarray:
        """(t, position) rows of one node's TPDO1 within [start, start + length]."""
        rows = [(t, p) for t, p, _ in self.feedback.get(node, [])
                if start_s <= t <= start_s + length_s]
        return np.array(rows).reshape(-1, 2)


def true_position_mm(port: int, node: int, timeout_s: float = 1.0) -> float:
    """The drive's ground truth 0x2030:09 by an SDO upload from this process (mm)."""
    cid, payload = SdoRequest(node, SdoRequestKind.UPLOAD, AXIS_PHYSICS, TRUE_POSITION).encode()
    bus = open_bus(port)
    try:
        bus.send(can.Message(arbitration_id=cid, data=payload, is_extended_id=False))
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            msg = bus.recv(left)
            if (msg is not None and msg.arbitration_id == 0x580 + node
                    and bytes(msg.data[1:4]) == bytes([0x30, 0x20, TRUE_POSITION])):
                return int.from_bytes(bytes(msg.data[4:8]), "little", signed=True) / 1000.0
    finally:
        bus.shutdown()
    pytest.fail(f"node {node}: no answer to the 0x2030:09 upload")


def nmt_reset(port: int, node: int) -> None:
    bus = open_bus(port)
    try:
        bus.send(can.Message(arbitration_id=0x000, data=bytes([0x81, node]),
                             is_extended_id=False))
    finally:
        bus.shutdown()


@dataclass
class Outcome:
    rc: int
    stderr: str
    rec: object
    moved_bus_mm: float  # max - min of the lift's TPDO1 positions over 2 s after the e-stop
    frames: int
    moved_true_mm: float  # ground truth: from just before the fault to 2 s after the stop
    estop_s: float


def _home_what_is_lost(axes: VirtualAxes, out: Path, name: str) -> list[str]:
    """Home only the joints whose drives report un-homed (a stall, a glitch or a reset
    un-homes one lift; its pair is homed with it); ``["--home"]`` for the dock if no drive
    reports at all (fresh drives in PRE-OPERATIONAL)."""
    tap = Tap(axes.port)
    try:
        time.sleep(0.3)
    finally:
        tap.close()
    if len(tap.feedback) < 8:
        return ["--home"]
    lost = [f"J{n}" for n, rows in sorted(tap.feedback.items()) if not rows[-1][2] & SW_HOMED]
    if lost:
        r = run_dockctl(["home", "--joints", ",".join(lost), *bus_args(axes.port)], out,
                        f"{name}-home", 120)
        assert r.rc == 0, r.stderr + r.diagnosis
    return []


def _lift_case(axes: VirtualAxes, mech, out: Path, name: str, node: int, fault) -> Outcome:
    """A dock in B, the fault on lift ``node`` once J1 moves; what the lift did afterwards."""
    axes.ensure()
    if axes.touched:
        clear_all(axes.port)
        r = run_dockctl(["reset", *bus_args(axes.port)], out, f"{name}-reset", 30)
        assert r.rc == 0, r.stderr + r.diagnosis
    axes.touched = True
    home = _home_what_is_lost(axes, out, name)
    goal = far_goal(mech, np.zeros(8), REACH_MM)
    rec_path = out / f"{name}.mcap"
    b = dockctl(["dock", *home, "--goal", goal_arg(goal), *PLAN_FAST, *bus_args(axes.port),
                 "--record", str(rec_path)], out, f"{name}-B")
    tap = None
    try:
        b.wait_for_stderr("docking:", 120.0)
        wait_until_moving(axes, b)
        tap = Tap(axes.port)
        truth0 = true_position_mm(axes.port, node)
        t_fault = time.monotonic()
        fault()
        rc = b.wait(60)
        stderr = b.stderr + b.diagnosis()
        estop = tap.estop_s(t_fault)
        time.sleep(max(0.0, estop + AFTER_STOP_S + 0.2 - time.monotonic()))
        truth1 = true_position_mm(axes.port, node)
    finally:
        if tap is not None:
            tap.close()
        b.close()
    w = tap.window(node, estop, AFTER_STOP_S)
    moved = float(np.ptp(w[:, 1])) if len(w) else float("nan")
    outcome = Outcome(rc, stderr, read_recording(rec_path), moved, len(w),
                      abs(truth1 - truth0), estop)
    print(f"{name}: J{node} moved {outcome.moved_bus_mm:.3f} mm on TPDO1 over "
          f"{AFTER_STOP_S} s after the e-stop ({outcome.frames} frames), "
          f"{outcome.moved_true_mm:.3f} mm true from the fault on; "
          f"load {os.getloadavg()[0]:.1f}")
    return outcome


def _stop_event(rec):
    stops = [e for e in rec.events if e.kind == "estop" and "joints" in (e.fields or {})]
    assert stops, [(e.kind, e.reason) for e in rec.events]
    return stops[-1]


def _last_line(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if ln.startswith("dockctl")]
    return lines[-1] if lines else ""


def _assert_held_by_brake(o: Outcome, joint: str, why: str) -> None:
    assert o.rc == 3, o.stderr
    assert "Traceback" not in o.stderr, o.stderr
    assert o.frames > 100, f"{why}: hardly any TPDO1 from {joint} after the stop"
    assert o.moved_bus_mm < HELD_MM, f"{why}: {joint} moved {o.moved_bus_mm:.3f} mm"
    assert o.moved_true_mm < HELD_MM, f"{why}: {joint} moved {o.moved_true_mm:.3f} mm (truth)"
    stop = _stop_event(o.rec)
    assert stop.fields["joints"][joint]["hold"] == "held by brake", stop.fields["joints"]
    assert joint in stop.fields["holding"] and not stop.fields["not_held"], stop.fields
    last = _last_line(o.stderr)
    assert f"{joint} held by brake" in last, last
    assert "NOT HELD" not in o.stderr, o.stderr


def test_negative_limit_switch_on_j3_mid_dock_is_held_by_brake(shipped_axes, mech, module_dir):
    o = _lift_case(shipped_axes, mech, module_dir, "limit-j3", 3,
                   lambda: inject(shipped_axes.port, 3, NEGATIVE_LIMIT))
    assert "negative limit switch" in _last_line(o.stderr), o.stderr
    _assert_held_by_brake(o, "J3", "negative limit switch on J3")


def test_stall_on_j3_mid_dock_is_held_by_brake(shipped_axes, mech, module_dir):
    o = _lift_case(shipped_axes, mech, module_dir, "stall-j3", 3,
                   lambda: inject(shipped_axes.port, 3, STALL))
    assert "motor blocked" in _last_line(o.stderr), o.stderr
    _assert_held_by_brake(o, "J3", "stall on J3")


def test_encoder_glitch_on_j7_mid_dock_is_held_by_brake(shipped_axes, mech, module_dir):
    o = _lift_case(shipped_axes, mech, module_dir, "glitch-j7", 7,
                   lambda: inject(shipped_axes.port, 7, ENCODER_GLITCH))
    assert "encoder glitch" in _last_line(o.stderr), o.stderr
    _assert_held_by_brake(o, "J7", "encoder glitch on J7")


def test_nmt_reset_of_j3_mid_dock_is_held_by_brake(shipped_axes, mech, module_dir):
    """The reboot restarts J3's position counter: TPDO1 after it is judged on its own; the
    ground truth covers the silence between the reboot and the host's NMT start."""
    o = _lift_case(shipped_axes, mech, module_dir, "reset-j3", 3,
                   lambda: nmt_reset(shipped_axes.port, 3))
    _assert_held_by_brake(o, "J3", "NMT reset of J3")


def test_without_a_brake_the_lift_is_reported_not_held(module_dir, mech):
    """J3's brake switched off in a copy of the shipped config: the same limit switch fault
    lets J3 sink, and B says NOT HELD with the speed, loudest, and records it."""
    raw = yaml.safe_load(SHIPPED.read_text())
    raw["axes"]["J3"]["brake"] = False
    config = module_dir / "virtual-drives-j3-no-brake.yaml"
    config.write_text(yaml.safe_dump(raw))
    axes = VirtualAxes(module_dir, config=config)
    try:
        axes.ensure()
        o = _lift_case(axes, mech, module_dir, "limit-j3-no-brake", 3,
                       lambda: inject(axes.port, 3, NEGATIVE_LIMIT))
    finally:
        axes.close()
    assert o.rc == 3, o.stderr
    assert "Traceback" not in o.stderr, o.stderr
    assert o.moved_bus_mm > 2.0, f"J3 should sink ~2 mm/s: moved {o.moved_bus_mm:.3f} mm"
    stop = _stop_event(o.rec)
    j3 = stop.fields["joints"]["J3"]
    assert j3["hold"] == "NOT HELD", stop.fields["joints"]
    assert j3["speed_mm_s"] == pytest.approx(-2.0, abs=0.2), j3
    assert "J3" in stop.fields["not_held"] and "J3" not in stop.fields["holding"]
    assert "J3 NOT HELD (moving -" in stop.reason, stop.reason
    assert any("J3 has no holding brake" in e.reason for e in o.rec.events
               if e.kind == "warning"), [e.reason for e in o.rec.events]
    last = _last_line(o.stderr)
    assert last.startswith("dockctl dock: LIFT J3 NOT HELD (MOVING -"), last
    assert "MM/S" in last and "J3 NOT HELD (moving -" in last, last
    loud = [ln for ln in o.stderr.splitlines() if "LIFT J3 NOT HELD" in ln]
    assert len(loud) >= 3, loud  # at detection, first of the final lines, the last line
    assert "J7 held by torque" in last, last
