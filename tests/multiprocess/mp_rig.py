"""Rig for the hardware-in-loop tests across processes: the virtual axes in one process,
``dockctl`` in others, talking over python-can ``udp_multicast`` on the interface-local group
only (docs/testing.md), each module on a port of its own.

Helpers here start and always clean up the subprocesses (output goes to files, never to pipes
that could fill up), wait with timeouts only, and listen on the bus from the test process to
see what the drives really do (TPDO1 positions, heartbeats, EMCY).
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import can
import numpy as np
import pytest
from dockctl.host.transport.bus import LOCAL_GROUP
from dockctl.protocol.errors import DecodeError
from dockctl.protocol.frames import Emcy, Heartbeat
from dockctl.protocol.pdo import FeedbackPdo
from dockctl.protocol.scaling import KYCT125_SCALING, KYCT140_SCALING

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
#: drives that power up close to their home switches (short homing)
NEAR_ZERO = ROOT / "tests" / "executor" / "drives-near-zero.yaml"
#: ... and just below the switch edges: homing ~3.6 s instead of ~9 s with NEAR_ZERO
AT_HOME = HERE / "drives-at-home.yaml"
PORT_LO, PORT_HI = 43200, 60000
SCALINGS = [KYCT140_SCALING if j in (3, 7) else KYCT125_SCALING for j in range(8)]
DOCKCTL = [sys.executable, "-m", "dockctl.host"]
#: a small, quick planner run
PLAN_FAST = ["--select", "fastest", "--population", "12", "--iterations", "5"]

_ports = itertools.count()


def udp_rcvbuf_errors() -> int | None:
    """The kernel's count of UDP/IPv6 datagrams dropped for a full socket receive buffer
    (machine-wide, /proc/net/snmp6): a rise during a run means frames were lost on the bus."""
    try:
        for line in Path("/proc/net/snmp6").read_text().splitlines():
            if line.startswith("Udp6RcvbufErrors"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def _quiet(port: int, listen_s: float = 0.25) -> bool:
    """True if nothing at all is heard on this port of the local group for ``listen_s``."""
    bus = can.Bus(interface="udp_multicast", channel=LOCAL_GROUP, port=port)
    try:
        return bus.recv(listen_s) is None
    finally:
        bus.shutdown()


def unique_port() -> int:
    """A port in 43200..60000 from the pid and a counter, checked to be silent (another test or
    session may be on a port that collides)."""
    span = PORT_HI - PORT_LO
    for _ in range(20):
        k = next(_ports)
        port = PORT_LO + (os.getpid() * 7919 + k * 104729 + time.monotonic_ns() // 1000) % span
        if _quiet(port):
            return port
    raise RuntimeError("no silent udp_multicast port found")


def socket_drops(pid: int) -> int | None:
    """Datagrams the kernel dropped on the UDP/IPv6 sockets of process ``pid`` (its receive
    buffer was full: the process read too slowly), from /proc/net/udp6; None if unreadable."""
    inodes = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if link.startswith("socket:["):
                inodes.add(link[8:-1])
        rows = Path(f"/proc/{pid}/net/udp6").read_text().splitlines()[1:]
    except OSError:
        return None
    return sum(int(r.split()[-1]) for r in rows if r.split()[9] in inodes)


def bus_args(port: int) -> list[str]:
    return ["--interface", "udp_multicast", "--port", str(port)]


def open_bus(port: int) -> can.BusABC:
    return can.Bus(interface="udp_multicast", channel=LOCAL_GROUP, port=port)


# ---- processes ---------------------------------------------------------------------------
#: wall seconds of every ``dockctl`` process by its name (the rows' time budget, per step)
STEP_TIMES: dict[str, float] = {}


class Proc:
    """A subprocess with stdout/stderr in files; killed (process group) on ``close``.

    While it runs, the kernel's drop counter of its UDP sockets is sampled (``poll``), so a
    failure can say whether frames were lost because the process read too slowly.
    """

    live: ClassVar[list[Proc]] = []

    def __init__(self, argv: list[str], out_dir: Path, name: str, preexec_fn=None) -> None:
        self.argv = argv
        self.name = name
        self.out_path = out_dir / f"{name}.out"
        self.err_path = out_dir / f"{name}.err"
        self._out = open(self.out_path, "w")  # noqa: SIM115
        self._err = open(self.err_path, "w")  # noqa: SIM115
        self.started_s = time.monotonic()
        self._drops0 = udp_rcvbuf_errors()
        # cwd: the test's own folder, so a command's default recordings/ lands there
        self.popen = subprocess.Popen(argv, cwd=out_dir, stdout=self._out, stderr=self._err,
                                      stdin=subprocess.DEVNULL, start_new_session=True,
                                      preexec_fn=preexec_fn)
        self.ended_s: float | None = None
        self.socket_drops = 0
        Proc.live.append(self)

    def _sample(self) -> None:
        n = socket_drops(self.popen.pid)
        if n is not None:
            self.socket_drops = max(self.socket_drops, n)

    def diagnosis(self) -> str:
        """Machine load and UDP drops (for failure text): machine-wide since this process
        started, and per process on its own sockets."""
        now = udp_rcvbuf_errors()
        drops = "?" if now is None or self._drops0 is None else str(now - self._drops0)
        for p in Proc.live:
            if p.popen.poll() is None:
                p._sample()
        per = ", ".join(f"{p.name} {p.socket_drops}" for p in Proc.live)
        return (f"[load {os.getloadavg()[0]:.1f}; kernel UDP receive-buffer drops since "
                f"{self.name} started: {drops}; dropped on each process's sockets: {per}]")

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> int | None:
        if self.popen.poll() is None:
            self._sample()
        rc = self.popen.poll()
        if rc is not None and self.ended_s is None:
            self.ended_s = time.monotonic()
        return rc

    def wait(self, timeout_s: float) -> int:
        """Exit code; fails the test (after killing it) if it does not end in time."""
        deadline = time.monotonic() + timeout_s
        while self.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        try:
            rc = self.popen.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f"{self.name} did not end within {timeout_s} s {self.diagnosis()}; "
                        f"stderr:\n{self.stderr}")
        if self.ended_s is None:
            self.ended_s = time.monotonic()
        return rc

    def wait_for_stderr(self, text: str, timeout_s: float) -> float:
        """Block until ``text`` appears on stderr; returns the monotonic time it was seen."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.stderr:
                return time.monotonic()
            if self.poll() is not None:
                if text in self.stderr:
                    return time.monotonic()
                pytest.fail(f"{self.name} ended (exit {self.popen.returncode}) before printing "
                            f"{text!r} {self.diagnosis()}; stderr:\n{self.stderr}")
            time.sleep(0.02)
        pytest.fail(f"{self.name}: no {text!r} on stderr within {timeout_s} s "
                    f"{self.diagnosis()}; stderr:\n{self.stderr}")

    def signal(self, sig: int) -> float:
        os.kill(self.popen.pid, sig)
        return time.monotonic()

    @property
    def stderr(self) -> str:
        self._err.flush()
        return self.err_path.read_text(errors="replace")

    @property
    def stdout(self) -> str:
        self._out.flush()
        return self.out_path.read_text(errors="replace")

    def kill(self) -> None:
        if self.popen.poll() is None:
            try:
                os.killpg(self.popen.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            try:
                self.popen.wait(5)
            except subprocess.TimeoutExpired:
                pass
        self.poll()

    def close(self) -> None:
        self.kill()
        self._out.close()
        self._err.close()
        if self in Proc.live:
            Proc.live.remove(self)
        end = self.ended_s if self.ended_s is not None else time.monotonic()
        STEP_TIMES[self.name] = round(end - self.started_s, 2)


def dockctl(argv: list[str], out_dir: Path, name: str, preexec_fn=None) -> Proc:
    """Start ``dockctl ARGV`` in its own process (``preexec_fn`` runs in the child first)."""
    return Proc(DOCKCTL + argv, out_dir, name, preexec_fn)


@dataclass
class Completed:
    rc: int
    stdout: str
    stderr: str
    wall_s: float
    diagnosis: str = ""

    def json(self) -> dict:
        return json.loads(self.stdout)


def run_dockctl(argv: list[str], out_dir: Path, name: str, timeout_s: float) -> Completed:
    """Run ``dockctl ARGV`` to completion (killed and failed after ``timeout_s``)."""
    p = dockctl(argv, out_dir, name)
    try:
        rc = p.wait(timeout_s)
        return Completed(rc, p.stdout, p.stderr, p.ended_s - p.started_s, p.diagnosis())
    finally:
        p.close()


class VirtualAxes:
    """``python -m dockctl.virtual_axes`` on its own port; ``ensure()`` (re)starts it, ``homed`` says
    whether a dock has homed this process's drives yet."""

    def __init__(self, out_dir: Path, config: Path = AT_HOME) -> None:
        self.out_dir = out_dir
        self.config = config
        self.port: int | None = None
        self.proc: Proc | None = None
        self.homed = False
        self.touched = False  # a dockctl command has talked to these drives (reset before use)
        self.starts = 0

    def ensure(self, keep_port: bool = False) -> VirtualAxes:
        """The drive process running; a new one (un-homed) if it is not, on a fresh silent
        port, or with ``keep_port`` on the same one (a power cycle of the same bus)."""
        if self.proc is not None and self.proc.poll() is None:
            return self
        if self.proc is not None:
            self.proc.close()
        if not (keep_port and self.port is not None):
            self.port = unique_port()
        self.homed = False
        self.touched = False
        self.starts += 1
        self.proc = Proc([sys.executable, "-m", "dockctl.virtual_axes", "--interface", "udp_multicast",
                          "--channel", LOCAL_GROUP, "--port", str(self.port),
                          "--config", str(self.config)], self.out_dir, f"axes{self.starts}")
        self.proc.wait_for_stderr("virtual-axes: 8 drives", 20.0)
        heard = Listener(self.port).collect(0.6).heartbeat_nodes()
        assert heard == set(range(1, 9)), f"drive heartbeats heard: {sorted(heard)}"
        return self

    def close(self) -> None:
        if self.proc is not None:
            self.proc.close()


# ---- listening on the bus from the test process -------------------------------------------
@dataclass
class Heard:
    """What the test process heard on the bus in one window."""

    positions: dict[int, list[tuple[float, float]]] = field(default_factory=dict)  # node -> (t, pos)
    heartbeats: dict[int, list[tuple[float, int]]] = field(default_factory=dict)
    emcy: list[tuple[float, int, int]] = field(default_factory=list)  # (t, node, code)
    frames: int = 0

    def heartbeat_nodes(self) -> set[int]:
        return {n for n in self.heartbeats if 1 <= n <= 8}

    def last_positions(self) -> np.ndarray:
        """J1..J8 last TPDO1 position (NaN where none came), mm/deg."""
        out = np.full(8, np.nan)
        for n, rows in self.positions.items():
            if 1 <= n <= 8 and rows:
                out[n - 1] = rows[-1][1]
        return out

    def position_span(self, after_s: float = -np.inf) -> np.ndarray:
        """Per joint max - min of the positions heard later than ``after_s`` (time.monotonic
        clock; NaN where none came)."""
        out = np.full(8, np.nan)
        for n, rows in self.positions.items():
            p = [pos for t, pos in rows if t > after_s]
            if 1 <= n <= 8 and p:
                out[n - 1] = max(p) - min(p)
        return out


class Listener:
    """Opens a bus on ``port`` per window and decodes the drives' frames."""

    def __init__(self, port: int) -> None:
        self.port = port

    def collect(self, window_s: float) -> Heard:
        heard = Heard()
        bus = open_bus(self.port)
        try:
            end = time.monotonic() + window_s
            wall_to_monotonic_s = time.monotonic() - time.time()
            while (left := end - time.monotonic()) > 0:
                msg = bus.recv(left)
                if msg is None:
                    break
                heard.frames += 1
                # the frame's socket timestamp (wall clock) on the monotonic clock of
                # Proc.signal(): when the frame arrived, not when this loop got to it
                now = (msg.timestamp + wall_to_monotonic_s if msg.timestamp
                       else time.monotonic())
                cid, data = msg.arbitration_id, bytes(msg.data)
                try:
                    if 0x181 <= cid <= 0x188:
                        fb = FeedbackPdo.decode(cid, data)
                        n = cid - 0x180
                        heard.positions.setdefault(n, []).append(
                            (now, SCALINGS[n - 1].from_counts(fb.position_counts)))
                    elif 0x701 <= cid <= 0x77F:
                        hb = Heartbeat.decode(cid, data)
                        heard.heartbeats.setdefault(cid - 0x700, []).append((now, hb.state.value))
                    elif 0x081 <= cid <= 0x088:
                        e = Emcy.decode(cid, data)
                        heard.emcy.append((now, cid - 0x80, e.code.value))
                except (DecodeError, ValueError):
                    pass
        finally:
            bus.shutdown()
        return heard


# ---- recordings --------------------------------------------------------------------------
def estop_events(rec) -> list:
    return [e for e in rec.events if e.kind == "estop"]


def first_estop(rec):
    ev = estop_events(rec)
    assert ev, f"no estop event; events: {[(e.kind, e.reason) for e in rec.events]}"
    return ev[0]


def _stream_start(rec):
    found = [e for e in rec.events if e.kind == "motion" and e.reason == "stream start"]
    assert found, f"no stream start; events: {[(e.kind, e.reason) for e in rec.events]}"
    return found[-1]


def stream_start_s(rec) -> float:
    """Host time of the (last) stream start."""
    return _stream_start(rec).host_time_s


def stream_slots(rec) -> int:
    """Slots of the (last) stream."""
    return int(_stream_start(rec).fields["slots"])


# ---- poses and goals ----------------------------------------------------------------------
def pose_of(mech, joints) -> np.ndarray:
    from dockctl.host.planning import forward

    return np.asarray(forward(mech, np.asarray(joints, dtype=float)).poses, dtype=float)


def ik(mech, pose) -> np.ndarray:
    from dockctl.host.planning import inverse

    return np.asarray(inverse(mech, np.asarray(pose, dtype=float)[None, :])[0], dtype=float)


def goal_arg(pose) -> str:
    return ",".join(f"{v:.4f}" for v in pose)


def far_goal(mech, joints, reach=(18.0, 8.0, 4.0)) -> np.ndarray:
    """Of the two poses zero ± ``reach`` (x, y, z mm), the one farther from where the joints
    stand: a move of several seconds from anywhere between them."""
    zero = pose_of(mech, np.zeros(8))
    here = pose_of(mech, joints)
    step = np.r_[np.asarray(reach, dtype=float), 0.0, 0.0, 0.0]
    a, b = zero + step, zero - step
    return a if np.linalg.norm(a - here) >= np.linalg.norm(b - here) else b


def joints_now(port: int, window_s: float = 0.3) -> np.ndarray:
    """J1..J8 from the drives' TPDO1 (the drives must be NMT OPERATIONAL)."""
    q = Listener(port).collect(window_s).last_positions()
    assert np.isfinite(q).all(), f"no TPDO1 from some drives: {q}"
    return q


# ---- the dock scenarios shared by the test modules ----------------------------------------
def _stream_period_s() -> float:
    from dockctl.host.executor.config import load_machine_config

    return load_machine_config().stream.period_s


PERIOD_S = _stream_period_s()  # configs/machine.yaml stream.period_s
#: quick stop at 0x6085 = 50 000 counts/s² = 50 mm/s² from at most 20 mm/s: 4 mm
#: (docs/protocol.md §4); plus one grating line
STOP_DISTANCE_MM = 4.0 + 0.02
STILL_MM = 0.011  # one 10 µm grating line (rotary: 0.0004°)
FINAL_MM, FINAL_DEG = 0.05, 0.01  # the required final-pose tolerance, per joint
LINEAR = np.array([j not in (3, 7) for j in range(8)])
#: J1 travel, heard on the bus, that shows the dock's stream is moving the drives: the e-stop /
#: signal / kill of a mid-move test comes right after it (the moves are ~6 s, J1 ~40 mm)
MOVING_MM = 1.0
#: far_goal's reach for the long docks (x, y, z mm): a fastest plan of ~6 s, so a stop
#: triggered once J1 moves, plus a process start-up under load, still lands mid-move
LONG_REACH_MM = (40.0, 12.0, 6.0)


def within(a, b, mm: float, deg: float) -> bool:
    d = np.abs(np.asarray(a) - np.asarray(b))
    return bool(np.all(d[LINEAR] <= mm) and np.all(d[~LINEAR] <= deg))


def prepare(axes, out, name: str) -> list[str]:
    """Drives up and out of any e-stop (``dockctl reset`` unless fresh); returns ``--home`` if
    this virtual-axes process has not been homed yet."""
    axes.ensure()
    if axes.touched:
        r = run_dockctl(["reset", *bus_args(axes.port)], out, f"{name}-reset", 30)
        assert r.rc == 0, r.stderr + r.diagnosis
    axes.touched = True
    return [] if axes.homed else ["--home"]


def start_long_dock(axes, mech, out, name: str, preexec_fn=None):
    """Start a dock of several seconds in process B; returns (proc, recording, goal) once B
    prints "docking:" (the stream starts right after)."""
    home = prepare(axes, out, name)
    here = joints_now(axes.port) if not home else np.zeros(8)
    goal = far_goal(mech, here, LONG_REACH_MM)
    rec = out / f"{name}.mcap"
    b = dockctl(["dock", *home, "--goal", goal_arg(goal), *PLAN_FAST, *bus_args(axes.port),
                 "--record", str(rec)], out, f"{name}-B", preexec_fn)
    b.wait_for_stderr("docking:", 90.0)
    axes.homed = True
    return b, rec, goal


def wait_until_moving(axes, b: Proc, timeout_s: float = 30.0) -> float:
    """Block until the drives' own feedback (TPDO1 heard on the bus) shows J1 MOVING_MM away
    from where it was first heard: the stream is driving the axes, whatever the load did to
    the start-up. Fails if B ends first. Returns the monotonic time."""
    bus = open_bus(axes.port)
    first = None
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = bus.recv(0.1)
            if msg is None or msg.arbitration_id != 0x181:
                if msg is None and b.poll() is not None:
                    pytest.fail(f"{b.name} ended (exit {b.popen.returncode}) before J1 moved "
                                f"{b.diagnosis()}; stderr:\n{b.stderr}")
                continue
            try:
                fb = FeedbackPdo.decode(msg.arbitration_id, bytes(msg.data))
            except (DecodeError, ValueError):
                continue
            j1 = SCALINGS[0].from_counts(fb.position_counts)
            first = j1 if first is None else first
            if abs(j1 - first) >= MOVING_MM:
                return time.monotonic()
    finally:
        bus.shutdown()
    pytest.fail(f"J1 did not move {MOVING_MM} mm within {timeout_s} s of \"docking:\" "
                f"{b.diagnosis()}; stderr:\n{b.stderr}")


def stopped_after_reset(axes, out, name: str):
    """``dockctl reset`` (NMT start: TPDO1 flows again), then the joints twice 0.5 s apart."""
    r = run_dockctl(["reset", *bus_args(axes.port)], out, f"{name}-after-reset", 30)
    assert r.rc == 0, r.stderr + r.diagnosis
    q1 = joints_now(axes.port)
    time.sleep(0.5)
    q2 = joints_now(axes.port)
    return q1, q2


def assert_mid_move_stop(rec, goal_joints, q_final, what: str) -> None:
    """The stop came while streaming, the joints stand still short of the goal, within a quick
    stop's distance of the last feedback B recorded (no motion after the e-stop)."""
    t0 = stream_start_s(rec)
    slots = stream_slots(rec)
    trip = first_estop(rec)
    assert 0.0 < trip.host_time_s - t0 < slots * PERIOD_S, f"{what}: not during the stream"
    fb = rec.feedback
    streaming = fb.host_time_s >= t0
    assert streaming.sum() > 50, f"{what}: hardly any feedback recorded during the stream"
    start = fb.positions[streaming][0]
    moved = np.abs(fb.positions[-1] - start)
    assert moved[0] > 0.5, f"{what}: J1 did not move before the stop ({moved[0]:.3f} mm)"
    left = np.abs(goal_joints - q_final)
    assert left[0] > 1.0, f"{what}: J1 reached its goal: the stop was not mid-move"
    after = np.abs(q_final - fb.positions[-1])
    assert np.all(after[LINEAR] <= STOP_DISTANCE_MM), (
        f"{what}: joints moved {after} mm after the last recorded feedback")
    later = fb.positions[fb.host_time_s > trip.host_time_s + 0.5]
    if len(later):
        assert np.ptp(later, axis=0)[LINEAR].max() <= STILL_MM, f"{what}: feedback still moving"
