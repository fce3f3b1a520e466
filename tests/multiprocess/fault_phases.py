"""The phases of a fault-matrix row (test_fault_matrix.py): the fault during a homing, a
dock's stream, at idle (then a dock with the fault present) or during a ``reset`` after an
e-stop. Each phase function returns (exit code, the command's output, its recording or None,
the fault applied)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from fault_apply import apply
from fault_rig import POSITION_ACTUAL_VALUE, sdo_upload_i32
from fault_rows import LIFTS, Row
from mp_rig import (
    SCALINGS,
    Listener,
    Proc,
    bus_args,
    dockctl,
    far_goal,
    goal_arg,
    open_bus,
    run_dockctl,
    wait_until_moving,
)

#: a small planner run for the docks of a row (the fastest point is the ruckig-seeded one)
PLAN = ["--select", "fastest", "--population", "4", "--iterations", "1"]
#: the long docks a streaming row's fault hits: ~6 s (x, y, z mm)
LONG_REACH = (40.0, 12.0, 6.0)
SHORT_REACH = (10.0, 4.0, 2.0)
#: the roll (deg) of the docks of a J4 row, so that the rotary moves
ROLL_DEG = 0.3
DROPPED_MM = 20.0
#: (stderr line, delay s) after which a homing row's fault comes, by faulted joint: the pair's
#: homing has begun (J4/J8 home last and briefly: their fault is there before they start)
HOMING_AT = {0: ("homing J1, J5", 0.3), 1: ("homing J1, J5", 0.3), 3: ("homing J3, J7", 0.0),
             7: ("homing J3, J7", 0.0), 4: ("homing J1, J5", 0.0)}


class Rig:
    """What a row needs: the drives, the mechanism, the rig's machine file, the output dir."""

    def __init__(self, axes, mech, machine: list[str], out: Path) -> None:
        self.axes, self.mech, self.machine, self.out = axes, mech, machine, out

    def prepare(self, name: str) -> list[str]:
        """Drives out of any e-stop (``reset`` unless fresh); ``--home`` if not homed."""
        ax = self.axes
        ax.ensure()
        if ax.touched:
            r = run_dockctl(["reset", *self.machine, *bus_args(ax.port)], self.out,
                            f"{name}-prepare", 60)
            assert r.rc == 0, f"reset before the row: {r.stderr}{r.diagnosis}"
        ax.touched = True
        if ax.homed and _lifts_dropped(ax.port):
            ax.homed = False  # a lift left unheld has sunk far from any row's pose: home again
        return [] if ax.homed else ["--home"]

    def dock(self, home: list[str], reach, name: str, roll: bool = False) -> Proc:
        here = np.zeros(8) if home else joints_or_zero(self.axes, home)
        goal = far_goal(self.mech, here, reach)
        if roll:  # the roll farther from here, so that J4/J8 move
            goal[5] = -ROLL_DEG if here[3] > 0 else ROLL_DEG
        return dockctl(["dock", *home, "--goal", goal_arg(goal), *PLAN, *self.machine,
                        *bus_args(self.axes.port), "--record", str(self.out / f"{name}.mcap")],
                       self.out, f"{name}-B")

    def second_dock(self, name: str):
        return lambda: dockctl(
            ["dock", "--goal", "480,144,1216,0,0,0", *PLAN, *self.machine,
             *bus_args(self.axes.port), "--record", str(self.out / f"{name}-second.mcap")],
            self.out, f"{name}-C")


def _lifts_dropped(port: int) -> bool:
    """A lift farther than ``DROPPED_MM`` from the zero pose (the rows' docks stay within a
    few mm of it), by SDO (0x6064), so the drives need not be OPERATIONAL."""
    bus = open_bus(port)
    try:
        for node in LIFTS:
            got = sdo_upload_i32(bus, node, POSITION_ACTUAL_VALUE)
            if got is not None and abs(SCALINGS[node - 1].from_counts(got[0])) > DROPPED_MM:
                return True
        return False
    finally:
        bus.shutdown()


def joints_or_zero(axes, home: list[str]) -> np.ndarray:
    """Where the joints stand (their TPDO1), or the zero pose if they are to be homed or a
    drive sends no TPDO1 (muted, killed, PRE-OPERATIONAL)."""
    if home or axes.proc.poll() is not None:
        return np.zeros(8)
    q = Listener(axes.port).collect(0.3).last_positions()
    return q if np.isfinite(q).all() else np.zeros(8)


def last_line(text: str) -> str:
    """The last line a command printed, leaving out its note of the configs it read."""
    lines = [ln for ln in text.strip().splitlines() if ln.strip() and " configs: " not in ln]
    return (lines or [""])[-1]


# ---- the phases: each returns (exit code, the command's output, recording path, applied) -----
def _fault_while(b: Proc, ready, row: Row, rig: Rig, name: str):
    try:
        ready(b)
        a = apply(row, rig.axes, b, rig.second_dock(name))
        rc = b.wait(90)
        a.end()
        return rc, b.stderr + b.stdout, a
    finally:
        b.close()


def _during_homing(row: Row, rig: Rig, name: str, res):
    rig.prepare(name)
    rec = rig.out / f"{name}.mcap"
    # the shipped homing moves: the fault hits the product's own homing
    b = dockctl(["home", *bus_args(rig.axes.port), "--record", str(rec)], rig.out, f"{name}-B")
    text, delay_s = HOMING_AT[row.joint]

    def homing_started(b: Proc) -> None:
        b.wait_for_stderr(text, 60.0)
        time.sleep(delay_s)

    rc, out, a = _fault_while(b, homing_started, row, rig, name)
    rig.axes.homed = rig.axes.homed or rc == 0
    return rc, out, rec, a


def _during_streaming(row: Row, rig: Rig, name: str, res):
    home = rig.prepare(name)
    b = rig.dock(home, LONG_REACH, name, roll=row.joint == 4)
    b.wait_for_stderr("docking:", 90.0)
    rig.axes.homed = True
    rc, out, a = _fault_while(b, lambda b: wait_until_moving(rig.axes, b), row, rig, name)
    return rc, out, rig.out / f"{name}.mcap", a


def _at_idle(row: Row, rig: Rig, name: str, res):
    """Applied while no command runs, the drives homed; then (J1 and process rows) ``status``,
    then a dock with the fault present."""
    if rig.prepare(name):  # homed before the fault: the dock it hits does not home
        hm = run_dockctl(["home", *rig.machine, *bus_args(rig.axes.port), "--record",
                          str(rig.out / f"{name}-home.mcap")], rig.out, f"{name}-home", 120)
        assert hm.rc == 0, f"homing before the idle row: {hm.stderr}{hm.diagnosis}"
        rig.axes.homed = True
    home: list[str] = []
    a = apply(row, rig.axes, None, rig.second_dock(name))
    if row.joint in (0, 1):  # what status says with the fault present (recorded, not judged)
        st = run_dockctl(["status", *bus_args(rig.axes.port), "--json"], rig.out,
                         f"{name}-idle-status", 30)
        res.extra["status_with_fault_rc"] = st.rc
        res.extra["status_with_fault"] = last_line(st.stderr + st.stdout)
    b = rig.dock(home, SHORT_REACH, name, roll=row.joint == 4)
    try:
        rc = b.wait(120)
        out = b.stderr + b.stdout
    finally:
        b.close()
    if rc == 0:
        rig.axes.homed = True
    a.end()
    return rc, out, rig.out / f"{name}.mcap", a


def _host_on_bus(port: int, b: Proc, timeout_s: float = 20.0) -> None:
    """Block until the command ``b`` is on the bus (its first NMT, SDO request or heartbeat)."""
    bus = open_bus(port)
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and b.poll() is None:
            msg = bus.recv(0.05)
            if msg is not None and (msg.arbitration_id in (0x000, 0x77F)
                                    or 0x601 <= msg.arbitration_id <= 0x608):
                return
    finally:
        bus.shutdown()


def _during_reset(row: Row, rig: Rig, name: str, res):
    """The drives as a reset leaves them, e-stopped (``dockctl estop``); the fault comes once
    the next ``reset`` is on the bus."""
    rig.prepare(name)
    port = rig.axes.port
    es = run_dockctl(["estop", *bus_args(port)], rig.out, f"{name}-estop", 30)
    assert es.rc == 0, f"estop before the reset row: {es.stderr}"
    b = dockctl(["reset", *rig.machine, *bus_args(port)], rig.out, f"{name}-B")
    rc, out, a = _fault_while(b, lambda b: _host_on_bus(port, b), row, rig, name)
    return rc, out, None, a


PHASES = {"homing": _during_homing, "streaming": _during_streaming, "idle": _at_idle,
          "reset": _during_reset}


