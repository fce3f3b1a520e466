"""The fault matrix (docs/reliability.md): each fault during homing, streaming, idle and a reset,
on J1, the lifts J3/J7 and the rotary J4, across processes over udp_multicast (the virtual axes
in process A, ``dockctl`` in B, the fault from the test process, a signal, or another program
on the bus).

Each row (tests/multiprocess/fault_rows.py, where the expected exit codes and reasons are) asserts
the outcome of the command the fault hit and that each lift moved less than 0.5 mm in the ~2 s
after it (tests/multiprocess/fault_lifts.py); the rows of ``FULL_CHECK`` then require that
``status``, ``reset`` and a ``dock --home`` work. The times are read from the command's recording
on frame timestamps (tests/multiprocess/fault_rig.py). Every row's result is written to
``fault-matrix.jsonl`` in the module's directory, and with ``DOCKCTL_FAULT_TABLE=FILE`` appended
to FILE as well (tests/multiprocess/fault_table.py prints the table of docs/reliability.md).

The rig (tests/multiprocess/fault_configs.py): the shipped drive configuration with power-up
positions at the home switches, and the shipped machine configuration with faster homing moves
for every command but the ``home`` a homing row's fault hits.

Marked ``faults``: not in the default suite; ``.ci/run`` runs it as its own set
(``pytest -m faults``). With ``DOCKCTL_FAULT_LOAD=1`` the whole matrix runs beside the load
the product is designed for, each program in a session of its own as if from other
terminals: three CPU hogs, a passive bus logger (``python -m can.logger``) on the drives' bus and
``dockctl status`` every 2 s.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pytest
from dockctl.host.planning import load_mechanism
from dockctl.host.recording import read_recording
from dockctl.host.transport.bus import LOCAL_GROUP
from fault_apply import INJECTED, POWER_CYCLE, repair
from fault_configs import write_rig_configs
from fault_lifts import lift_motion
from fault_phases import PHASES, PLAN, Rig, joints_or_zero, last_line
from fault_rig import fault_times, ms
from fault_rows import LIFT_HELD_MM, OPEN, ROWS, Row
from mp_rig import (
    LINEAR,
    STEP_TIMES,
    STILL_MM,
    Listener,
    VirtualAxes,
    bus_args,
    estop_events,
    far_goal,
    goal_arg,
    run_dockctl,
)

pytestmark = [pytest.mark.multiprocess, pytest.mark.faults]

@dataclass
class Result:
    fault: str
    phase: str
    joint: int = 0
    rc: int | None = None
    reason: str = ""
    stopped: str = ""  # the host's last e-stop event (what it stopped and verified)
    detect_ms: float | None = None
    stopped_ms: float | None = None
    lifts_mm: dict = field(default_factory=dict)  # "J3" -> mm moved after the stop
    full_check: bool = False
    status_rc: int | None = None
    reset_rc: int | None = None
    next_rc: int | None = None
    load: float = 0.0
    row_s: float = 0.0  # wall time of the whole row
    passed: bool = False  # every expectation of the row met
    extra: dict = field(default_factory=dict)


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


@pytest.fixture(scope="module")
def rig(module_dir):
    return write_rig_configs(module_dir)


@pytest.fixture(scope="module")
def axes(module_dir, rig):
    """One virtual-axes process (the rig's drives) for the rows that need no power cycle."""
    va = VirtualAxes(module_dir, config=rig[0])
    try:
        yield va.ensure()
    finally:
        va.close()


@pytest.fixture(scope="module")
def machine(rig) -> list[str]:
    return ["--machine", str(rig[1])]


@pytest.fixture(scope="module", autouse=True)
def design_load(axes, module_dir):
    """The design load beside the whole matrix when ``DOCKCTL_FAULT_LOAD=1`` (else nothing)."""
    if os.environ.get("DOCKCTL_FAULT_LOAD") != "1":
        yield
        return
    port = str(axes.port)
    status = [sys.executable, "-m", "dockctl.host", "status", *bus_args(axes.port)]
    progs = [[sys.executable, "-c", "while True: pass"]] * 3 + [
        [sys.executable, "-m", "can.logger", "-i", "udp_multicast", "-c", LOCAL_GROUP,
         "--bus-kwargs", f"port={port}", "-f", str(module_dir / "bus-logger.log")],
        [sys.executable, "-c", "import subprocess, time\nwhile True:\n"
         f"    subprocess.run({status!r}, capture_output=True)\n    time.sleep(2)\n"]]
    procs = [subprocess.Popen(a, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True) for a in progs]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait(10)


class Table:
    """Each row's result, appended as a JSON line as soon as the row ends (a run cut short
    keeps the rows it finished)."""

    def __init__(self, module_dir: Path) -> None:
        self.paths = [module_dir / "fault-matrix.jsonl"]
        if os.environ.get("DOCKCTL_FAULT_TABLE"):
            self.paths.append(Path(os.environ["DOCKCTL_FAULT_TABLE"]))

    def write(self, res: Result) -> None:
        line = json.dumps(asdict(res)) + "\n"
        for path in self.paths:
            with open(path, "a") as f:
                f.write(line)


@pytest.fixture(scope="module")
def table(module_dir):
    return Table(module_dir)


# ---- judging a row ---------------------------------------------------------------------------
def _reason(rec, output: str) -> str:
    trips = estop_events(rec) if rec is not None else []
    if trips:
        return trips[0].reason
    lines = [ln for ln in output.strip().splitlines() if ln.strip() and " configs: " not in ln]
    ours = [ln for ln in lines if ln.startswith("dockctl")]
    return (ours or lines or [""])[-1]


def _read(path: Path | None):
    return read_recording(path) if path is not None and path.exists() else None


def _recover(row: Row, rig: Rig, name: str, res: Result) -> None:
    """After the fault is taken away: status, reset, then home and a short dock (the rows of
    the full check); the others leave the next row to reset (and to home, if this one did not
    end as planned)."""
    ax = rig.axes
    repair(row, ax)
    if not row.full_check:
        ax.homed = ax.homed and not _unhomes(row, res)
        ax.touched = True
        return
    st = run_dockctl(["status", *bus_args(ax.port), "--json"], rig.out, f"{name}-status", 30)
    res.status_rc = st.rc
    rs = run_dockctl(["reset", *rig.machine, *bus_args(ax.port)], rig.out, f"{name}-reset", 30)
    res.reset_rc = rs.rc
    goal = far_goal(rig.mech, joints_or_zero(ax, [] if rs.rc == 0 else ["--home"]),
                    (6.0, 3.0, 2.0))
    nd = run_dockctl(["dock", "--home", "--goal", goal_arg(goal), *PLAN, *rig.machine,
                      *bus_args(ax.port), "--record", str(rig.out / f"{name}-next.mcap")],
                     rig.out, f"{name}-next", 150)
    res.next_rc = nd.rc
    res.extra["next_stderr"] = last_line(nd.stderr)
    ax.homed = nd.rc == 0
    ax.touched = True


def _unhomes(row: Row, res: Result) -> bool:
    """The row leaves the drives to be homed again: a homing it cut short, a drive rebooted
    or powered again, a drive's feedback shifted against its motor, or a stall (the drive's
    missed steps lose its homing)."""
    return ((row.phase == "homing" and res.rc != 0) or row.fault in POWER_CYCLE
            or row.fault in ("stall", "encoder glitch", "NMT reset of the lift", "drive boot-up")
            or row.fault.startswith("paired mismatch"))


def _times(row: Row, rec, res: Result) -> None:
    if rec is None:
        return
    t = fault_times(rec, row.joint if row.fault in INJECTED else None)
    res.detect_ms = ms(t.injected_s, t.tripped_s)
    res.stopped_ms = ms(t.injected_s, t.still_s)
    res.extra["trip_to_still_ms"] = ms(t.tripped_s, t.still_s)
    trips = estop_events(rec)
    res.stopped = trips[-1].reason if trips else ""
    res.extra["stream_started"] = any(e.kind == "motion" and e.reason == "stream start"
                                      for e in rec.events)


def _marks(row: Row) -> list:
    return ([pytest.mark.faults_open] if row.name in OPEN else []) + (
        [pytest.mark.faults_extended] if row.extended else [])


@pytest.mark.parametrize("row", [pytest.param(r, id=r.name, marks=_marks(r)) for r in ROWS])
def test_fault(row: Row, axes, mech, machine, module_dir, table):
    res = Result(row.fault, row.phase, row.joint, full_check=row.full_check,
                 load=round(os.getloadavg()[0], 1))
    STEP_TIMES.clear()
    t0_s = time.monotonic()
    axes.ensure(keep_port=True)
    try:
        _run_row(row, Rig(axes, mech, machine, module_dir), res)
    except BaseException:
        if res.extra.get("judged"):
            # an expectation not met, the fault already taken away: the next row homes again
            axes.homed = False
        else:
            # the row itself broke off: the next row starts on fresh drives (same bus)
            axes.close()
        raise
    finally:
        res.row_s = round(time.monotonic() - t0_s, 1)
        res.extra["steps_s"] = dict(STEP_TIMES)
        table.write(res)


def _run_row(row: Row, rig: Rig, res: Result) -> None:
    rc, output, rec_path, a = PHASES[row.phase](row, rig, row.name, res)
    rec = _read(rec_path)
    res.rc = rc
    res.reason = _reason(rec, output)
    _times(row, rec, res)
    second = None
    if a.second is not None:
        second = (a.second.wait(60), a.second.stderr)
        a.second.close()
        res.extra["second_rc"] = second[0]
        res.extra["second"] = (second[1].strip().splitlines() or [""])[-1]
    if a.killed_host:
        # the drives stop by themselves: host heartbeat timeout (250 ms), then the quick stop
        # from search speed; judged on the frames of the last second of the window
        heard = Listener(rig.axes.port).collect(max(0.2, a.t_kill_s + 2.2 - time.monotonic()))
        late = heard.position_span(after_s=a.t_kill_s + 1.2)
        res.extra["drives_still_after_kill"] = bool(
            not np.isnan(late[LINEAR]).any() and late[LINEAR].max() <= STILL_MM)
    lifts = lift_motion(rig.axes.port, rec) if rig.axes.proc.poll() is None else []
    res.lifts_mm = {f"J{m.joint}": m.moved_mm for m in lifts}
    res.extra["lift_window_s"] = {f"J{m.joint}": m.window_s for m in lifts}
    _recover(row, rig, row.name, res)
    print(json.dumps(asdict(res)))
    res.extra["judged"] = True
    _judge(row, res, output, rec, second, a)
    res.passed = True


def _judge(row: Row, res: Result, output: str, rec, second, a) -> None:
    what = f"{row.fault} during {row.phase} on J{row.joint}"
    assert "Traceback" not in output, output
    assert res.rc == row.rc, f"{what}: exit {res.rc}, want {row.rc}\n{output}"
    if row.reason:
        text = output if row.phase == "reset" else res.reason
        assert re.search(row.reason, text), f"{what}: {row.reason!r} not in {text!r}"
    if row.refused:
        assert not res.extra.get("stream_started"), f"{what}: the dock streamed"
    elif res.rc == 3 and rec is not None:
        assert any(e.reason.startswith("all drives stopped") for e in estop_events(rec)) or (
            row.fault in POWER_CYCLE), [e.reason for e in estop_events(rec)]
    if row.fault.startswith("paired mismatch"):
        assert not res.extra.get("stream_started"), f"{what}: the dock streamed"
    for joint, moved in res.lifts_mm.items():
        blind = row.fault in POWER_CYCLE and f"J{row.joint}" == joint
        assert moved is not None or blind, f"{what}: {joint} did not answer after the stop"
        assert moved is None or moved < LIFT_HELD_MM, (
            f"{what}: {joint} moved {moved:.3f} mm after the stop (limit {LIFT_HELD_MM} mm)")
    if second is not None:
        assert second[0] == 4 and "another host" in second[1], second[1]
    if a.killed_host:
        assert res.extra["drives_still_after_kill"], "drives still moving after the host died"
    if row.full_check:
        assert res.status_rc == 0, f"status after {what}: exit {res.status_rc}"
        assert res.reset_rc == 0, f"reset after {what}: exit {res.reset_rc}"
        assert res.next_rc == 0, f"home + dock after {what}: {res.extra['next_stderr']}"
