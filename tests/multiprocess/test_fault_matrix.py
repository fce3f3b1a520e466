"""The fault matrix (docs/reliability.md): each fault during homing, streaming and idle, across
processes over udp_multicast (the virtual axes in process A, ``dockctl`` in B, the fault from
the test process, a signal, or another program on the bus).

Each row asserts the outcome of the command the fault hit (exit code, the reason it gives), and
that afterwards ``status``, ``reset`` and a ``dock --home`` (homing and a short dock) work. The
times are read from the dock's recording on frame timestamps (tests/multiprocess/fault_rig.py):
fault → the host's e-stop frame, and fault → the position read that verified the last drive
still. Rows with no host left to record (a killed host) time the drives' own stop from the
frames this test hears. Every row's result is written to ``fault-matrix.jsonl`` in the module's
directory, and with ``DOCKCTL_FAULT_TABLE=FILE`` appended to FILE as well (the table of
docs/reliability.md is made from it).

Marked ``faults``: not in the default suite; ``.ci/run`` runs it as its own set
(``pytest -m faults``). With ``DOCKCTL_FAULT_LOAD=1`` the whole matrix runs beside the load
the product is designed for, each program in a session of its own as if from other
terminals: three CPU hogs, a passive bus logger (``python -m can.logger``) on the drives' bus and
``dockctl status`` every 2 s.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pytest
from dockctl.host.planning import load_mechanism
from dockctl.host.transport.bus import LOCAL_GROUP
from dockctl.host.recording import read_recording
from fault_rig import (
    ENCODER_GLITCH,
    HEARTBEAT_PAUSED,
    LIMIT_SWITCH,
    MUTE,
    RPDO_DELAYED,
    RPDO_DROPPED,
    STALL,
    clear_all,
    fault_times,
    inject,
    ms,
    start_flood,
)
from mp_rig import (
    LINEAR,
    STILL_MM,
    Listener,
    Proc,
    bus_args,
    dockctl,
    estop_events,
    far_goal,
    goal_arg,
    prepare,
    run_dockctl,
    start_long_dock,
    wait_until_moving,
)

pytestmark = [pytest.mark.multiprocess, pytest.mark.faults]

NODE = 1  # the faulted drive (J1)
#: a small planner run for the short docks of a row (the fastest point is the ruckig-seeded one)
PLAN = ["--select", "fastest", "--population", "10", "--iterations", "4"]
FLOOD_HZ, FLOOD_S = 3000.0, 5.0
DLC_HZ = 200.0


@dataclass(frozen=True)
class Row:
    """One fault in one phase, and what must come of it."""

    fault: str
    phase: str  # homing | streaming | idle
    rc: int  # exit code of the command the fault hit
    reason: str  # in the first e-stop event (rc 3) or on stderr; "" for none
    note: str = ""


@dataclass
class Result:
    fault: str
    phase: str
    rc: int | None = None
    reason: str = ""
    detect_ms: float | None = None
    stopped_ms: float | None = None
    status_rc: int | None = None
    reset_rc: int | None = None
    next_rc: int | None = None
    load: float = 0.0
    extra: dict = field(default_factory=dict)


INJECTED = {"stall": STALL, "encoder glitch": ENCODER_GLITCH, "limit switch": LIMIT_SWITCH,
            "heartbeat paused": HEARTBEAT_PAUSED, "RPDO dropped": RPDO_DROPPED,
            "RPDO delayed 200 ms": RPDO_DELAYED, "drive muted": MUTE}

ROWS = [
    # ---- drive faults (SDO 0x2020 on J1) ------------------------------------------------------
    Row("stall", "homing", 3, "J1: motor blocked"),
    Row("stall", "streaming", 3, "J1: motor blocked"),
    Row("stall", "idle", 3, "J1: motor blocked"),
    Row("encoder glitch", "homing", 3, "J1: encoder glitch"),
    Row("encoder glitch", "streaming", 3, "J1: encoder glitch"),
    Row("encoder glitch", "idle", 3, "re-home the pair"),  # refused before the stream
    Row("limit switch", "homing", 3, "J1: homing failed"),
    Row("limit switch", "streaming", 3, "J1: positive limit switch"),
    Row("limit switch", "idle", 3, "J1: limit switch"),
    Row("heartbeat paused", "homing", 3, "J1: heartbeat lost"),
    Row("heartbeat paused", "streaming", 3, "J1: heartbeat lost"),
    Row("heartbeat paused", "idle", 4, "no heartbeat from J1"),
    Row("RPDO dropped", "homing", 0, ""),
    Row("RPDO dropped", "streaming", 3, "J1: setpoint underrun"),
    Row("RPDO dropped", "idle", 3, "J1 holds 0 of the"),
    Row("RPDO delayed 200 ms", "homing", 0, ""),
    Row("RPDO delayed 200 ms", "streaming", 0, ""),
    Row("RPDO delayed 200 ms", "idle", 0, ""),
    Row("drive muted", "homing", 3, "J1: heartbeat lost"),
    Row("drive muted", "streaming", 3, "J1: "),
    Row("drive muted", "idle", 4, "no heartbeat from J1"),
    # ---- processes ----------------------------------------------------------------------------
    Row("drives killed", "homing", 3, ""),
    Row("drives killed", "streaming", 3, ""),
    Row("drives killed", "idle", 4, "no heartbeat from J1"),
    Row("host stopped 0.5 s", "homing", 3, ""),
    Row("host stopped 0.5 s", "streaming", 3, ""),
    Row("host stopped 2 s", "homing", 3, ""),
    Row("host stopped 2 s", "streaming", 3, ""),
    Row("host killed", "homing", -9, ""),
    Row("host killed", "streaming", -9, ""),
    Row("second dock", "homing", 0, ""),
    Row("second dock", "streaming", 0, ""),
    # ---- other programs on the bus ------------------------------------------------------------
    Row("flood 3000 frames/s", "homing", 0, ""),
    Row("flood 3000 frames/s", "streaming", 0, ""),
    Row("flood 3000 frames/s", "idle", 0, ""),
    Row("wrong-DLC frames", "homing", 0, ""),
    Row("wrong-DLC frames", "streaming", 0, ""),
    Row("wrong-DLC frames", "idle", 0, ""),
]


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


@pytest.fixture(scope="module", autouse=True)
def design_load(axes, module_dir):
    """The design load beside the whole matrix when ``DOCKCTL_FAULT_LOAD=1`` (else nothing)."""
    if os.environ.get("DOCKCTL_FAULT_LOAD") != "1":
        yield
        return
    axes.ensure()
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


@pytest.fixture(scope="module")
def table(module_dir):
    path = module_dir / "fault-matrix.jsonl"
    extra = os.environ.get("DOCKCTL_FAULT_TABLE")
    rows: list[Result] = []
    yield rows
    lines = [json.dumps(asdict(r)) + "\n" for r in rows]
    path.write_text("".join(lines))
    if extra:
        with open(extra, "a") as f:
            f.writelines(lines)


# ---- applying a fault ------------------------------------------------------------------------
class Applied:
    """A fault applied; ``end()`` takes back what can be taken back (signals, floods)."""

    def __init__(self) -> None:
        self.flood = None
        self.second: Proc | None = None
        self.killed_host = False
        self.t_kill_s = 0.0  # time.monotonic() of the SIGKILL

    def end(self) -> None:
        if self.flood is not None:
            self.flood.wait(FLOOD_S + 30)


def apply(row: Row, axes, b: Proc | None, out: Path, name: str) -> Applied:
    a = Applied()
    fault = row.fault
    if fault in INJECTED:
        assert inject(axes.port, NODE, INJECTED[fault]), f"J1 did not acknowledge {fault}"
    elif fault == "drives killed":
        axes.proc.signal(signal.SIGKILL)
    elif fault.startswith("host stopped"):
        pause_s = float(fault.split()[2])
        b.signal(signal.SIGSTOP)
        time.sleep(pause_s)
        b.signal(signal.SIGCONT)
    elif fault == "host killed":
        a.t_kill_s = b.signal(signal.SIGKILL)
        a.killed_host = True
    elif fault == "second dock":
        a.second = dockctl(["dock", "--goal", "480,144,1216,0,0,0", *PLAN, *bus_args(axes.port),
                            "--record", str(out / f"{name}-second.mcap")], out, f"{name}-C")
    elif fault.startswith("flood"):
        a.flood = start_flood(axes.port, "random", FLOOD_HZ, FLOOD_S, out)
    elif fault == "wrong-DLC frames":
        a.flood = start_flood(axes.port, "wrong-dlc", DLC_HZ, FLOOD_S, out)
    else:
        raise AssertionError(fault)
    return a


def _repair(row: Row, axes) -> None:
    """The fault taken away: a 0x2020 fault switched off; a muted or killed drive set powered
    again (a new virtual-axes process, un-homed)."""
    if row.fault in ("drive muted", "drives killed"):
        axes.close()
        axes.proc = None
        axes.ensure(keep_port=True)
        return
    if axes.proc.poll() is None:
        clear_all(axes.port)


# ---- the phases ------------------------------------------------------------------------------
def _reason(rec, stderr: str) -> str:
    trips = estop_events(rec) if rec is not None else []
    if trips:
        return trips[0].reason
    lines = [ln for ln in stderr.strip().splitlines() if ln.startswith("dockctl")]
    return lines[-1] if lines else ""


def _read(path: Path):
    return read_recording(path) if path.exists() else None


def _fault_while(b: Proc, ready, row, axes, out: Path, name: str):
    """Waits for ``ready(b)``, applies the fault to the running command ``b`` and waits for it
    to end: (exit code, its stderr, the fault applied)."""
    try:
        ready(b)
        a = apply(row, axes, b, out, name)
        rc = b.wait(90)
        a.end()
        return rc, b.stderr, a
    finally:
        b.close()


def _during_homing(row, axes, out, name, res: Result):
    prepare(axes, out, name)
    rec_path = out / f"{name}.mcap"
    b = dockctl(["home", *bus_args(axes.port), "--record", str(rec_path)], out, f"{name}-B")

    def homing_started(b: Proc) -> None:
        b.wait_for_stderr("homing J1, J5", 60.0)
        time.sleep(0.3)

    rc, stderr, a = _fault_while(b, homing_started, row, axes, out, name)
    return rc, stderr, rec_path, a


def _during_streaming(row, axes, mech, out, name, res: Result):
    b, rec_path, _goal = start_long_dock(axes, mech, out, name)
    rc, stderr, a = _fault_while(b, lambda b: wait_until_moving(axes, b), row, axes, out, name)
    return rc, stderr, rec_path, a


def _at_idle(row, axes, mech, out, name, res: Result):
    """Applied while no command runs; then ``status``, then a dock with the fault present."""
    home = prepare(axes, out, name)
    a = apply(row, axes, None, out, name)
    st = run_dockctl(["status", *bus_args(axes.port), "--json"], out, f"{name}-idle-status", 30)
    res.extra["status_with_fault_rc"] = st.rc
    res.extra["status_with_fault"] = (st.stderr.strip().splitlines() or [""])[-1]
    if row.fault == "drives killed":
        res.extra["status_with_fault_ok"] = st.rc == 4
    goal = far_goal(mech, _joints_or_zero(axes, home), (10.0, 4.0, 2.0))
    rec_path = out / f"{name}.mcap"
    r = run_dockctl(["dock", *home, "--goal", goal_arg(goal), *PLAN, *bus_args(axes.port),
                     "--record", str(rec_path)], out, f"{name}-B", 120)
    if r.rc == 0:
        axes.homed = True
    a.end()
    return r.rc, r.stderr, rec_path, a


def _joints_or_zero(axes, home: list[str]) -> np.ndarray:
    """Where the joints stand (their TPDO1), or the zero pose if they are to be homed or a
    drive sends no TPDO1 (muted, killed)."""
    if home or axes.proc.poll() is not None:
        return np.zeros(8)
    q = Listener(axes.port).collect(0.3).last_positions()
    return q if np.isfinite(q).all() else np.zeros(8)


def _recover(row, axes, mech, out, name, res: Result) -> None:
    """After the fault is taken away: status, reset, then home and a short dock."""
    _repair(row, axes)
    st = run_dockctl(["status", *bus_args(axes.port), "--json"], out, f"{name}-status", 30)
    res.status_rc = st.rc
    rs = run_dockctl(["reset", *bus_args(axes.port)], out, f"{name}-reset", 30)
    res.reset_rc = rs.rc
    goal = far_goal(mech, _joints_or_zero(axes, [] if rs.rc == 0 else ["--home"]),
                    (6.0, 3.0, 2.0))
    nd = run_dockctl(["dock", "--home", "--goal", goal_arg(goal), *PLAN, *bus_args(axes.port),
                      "--record", str(out / f"{name}-next.mcap")], out, f"{name}-next", 150)
    res.next_rc = nd.rc
    res.extra["next_stderr"] = (nd.stderr.strip().splitlines() or [""])[-1]
    axes.homed = nd.rc == 0
    axes.touched = nd.rc != 0  # a completed dock leaves the drives ready for the next row


def _times(row, rec, res: Result, killed_listener) -> None:
    if rec is None:
        return
    t = fault_times(rec, NODE if row.fault in INJECTED else None)
    res.detect_ms = ms(t.injected_s, t.tripped_s)
    res.stopped_ms = ms(t.injected_s, t.still_s)
    res.extra["trip_to_still_ms"] = ms(t.tripped_s, t.still_s)


@pytest.mark.parametrize("row", ROWS, ids=[f"{r.fault}-{r.phase}".replace(" ", "_") for r in ROWS])
def test_fault(row: Row, axes, mech, module_dir, table):
    name = f"{row.fault}-{row.phase}".replace(" ", "_").replace("/", "")
    res = Result(row.fault, row.phase, load=round(os.getloadavg()[0], 1))
    table.append(res)
    axes.ensure(keep_port=True)
    try:
        _run_row(row, axes, mech, module_dir, name, res)
    except BaseException:
        # whatever failed, the next row starts on fresh, fault-free drives (same bus)
        axes.close()
        raise


def _run_row(row: Row, axes, mech, module_dir: Path, name: str, res: Result) -> None:
    if row.phase == "homing":
        rc, stderr, rec_path, a = _during_homing(row, axes, module_dir, name, res)
    elif row.phase == "streaming":
        rc, stderr, rec_path, a = _during_streaming(row, axes, mech, module_dir, name, res)
    else:
        rc, stderr, rec_path, a = _at_idle(row, axes, mech, module_dir, name, res)
    rec = _read(rec_path)
    res.rc = rc
    res.reason = _reason(rec, stderr)
    _times(row, rec, res, None)
    second = None
    if a.second is not None:
        second_rc = a.second.wait(60)
        second = (second_rc, a.second.stderr)
        a.second.close()
        res.extra["second_rc"] = second_rc
        res.extra["second"] = (second[1].strip().splitlines() or [""])[-1]
    if a.killed_host:
        # the drives stop by themselves: host heartbeat timeout (250 ms), then the quick stop
        # from search speed; judged on the frames of the last second of the window
        heard = Listener(axes.port).collect(max(0.2, a.t_kill_s + 2.2 - time.monotonic()))
        late = heard.position_span(after_s=a.t_kill_s + 1.2)
        res.extra["drives_still_after_kill"] = bool(
            not np.isnan(late[LINEAR]).any() and late[LINEAR].max() <= STILL_MM)
    _recover(row, axes, mech, module_dir, name, res)
    print(json.dumps(asdict(res)))
    assert "Traceback" not in stderr, stderr
    assert rc == row.rc, f"{row.fault} during {row.phase}: exit {rc}, want {row.rc}\n{stderr}"
    if row.reason:
        assert row.reason in res.reason, (res.reason, stderr)
    if rc == 3 and rec is not None and "not starting" not in res.reason:  # else nothing moved
        assert any(e.reason.startswith("all drives stopped") for e in estop_events(rec)) or (
            row.fault in ("drive muted", "drives killed")), [e.reason for e in estop_events(rec)]
    if second is not None:
        assert second[0] == 4 and "another host" in second[1], second[1]
    if a.killed_host:
        assert res.extra["drives_still_after_kill"], "drives still moving after the host died"
    assert res.status_rc == 0, f"status after {row.fault}: exit {res.status_rc}"
    assert res.reset_rc == 0, f"reset after {row.fault}: exit {res.reset_rc}"
    assert res.next_rc == 0, f"home + dock after {row.fault}: {res.extra['next_stderr']}"
