"""Benchmark of the virtual drives: eight axes streaming interpolated setpoints.

For each setpoint rate (default 100, 250, 500 Hz) and each placement (``inproc``: drives in
this process on python-can ``virtual``; ``xproc``: ``python -m dockctl.virtual_axes`` in its own
process over ``udp_multicast`` on the interface-local group), a raw-frame master enables the
eight drives in mode 7, pre-fills the lookahead, sends one start SYNC, streams a sine per axis
for ``--duration-s`` and the END setpoint, with SYNC every 100 ms and the host heartbeat every
50 ms. Reported per run:

- ``drive_cpu_share``: CPU time of the drive loop thread (inproc) or of the drive process
  (xproc) over wall time (1.0 = one core);
- ``tick_late_p50_ms`` / ``p99``: lateness of the drive loop's wake-ups against the drive
  clock (the motion itself is integrated in whole ticks and does not depend on it);
- ``feedback_lost``: TPDO1 frames missing (gaps in the period counter), ``setpoints_lost``:
  EMCY sequence errors, ``underruns``: EMCY 0xFF01;
- ``feedback_latency_p50_ms`` / ``p99``: host receive time of slot k's feedback minus the
  slot's motion time ``t0 + k·T`` as the host reckons it (bus + scheduling latency);
- ``motion_lag_ms``: how far the measured position trails the setpoints in time (the motor's
  following lag plus sensor quantisation), from the cruise parts of the sine;
- ``max_tracking_error_counts``: largest |feedback − setpoint| of the same slot;
- ``host_heartbeat_max_gap_ms``: the master's own worst gap between heartbeats (over 250 ms the
  drives rightly stop on host heartbeat loss, EMCY 0x8130);
- ``estop_latency_p50_ms`` / ``max``: from sending the e-stop frame ``000#8000`` to the
  eighth EMCY 0x9000 (all eight drives enabled), ten times after the stream.

Run: ``.venv/bin/python benchmarks/bench_axes.py [--rates 100,250,500] [--duration-s 10]
[--modes inproc,xproc] [--json out.json]``. Note ``uptime``: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import can

ROOT = Path(__file__).resolve().parents[1]

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import OpMode
from dockctl.protocol.emcy import EmcyCode
from dockctl.protocol.frames import NmtCommand, NmtCommandSpecifier, Sync
from dockctl.protocol.pdo import ControlPdo, SetpointFlags, SetpointPdo
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind
from dockctl.protocol.joints import JOINTS
from dockctl.protocol.timing import DEFAULT_LOOKAHEAD_S, InterpolationPeriod, period_writes
from dockctl.virtual_axes.drive_set import (
    LOCAL_UDP_GROUP,
    DriveSet,
    enlarge_receive_buffer,
)

NODES = tuple(j.node_id for j in JOINTS)
_FB = struct.Struct("<iHH")
MASTER_IDS = {0x000, 0x080, 0x77F} | {b + n for b in (0x200, 0x300, 0x400, 0x600) for n in NODES}


class Master:
    """A raw-frame CANopen master for the stream (one sender thread, one receiver thread)."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.feedback: dict[int, list[tuple[float, int, int]]] = {n: [] for n in NODES}
        self.emcy: list[tuple[int, int, int, float]] = []  # (node, code, slot, host time)
        self.sdo_replies: dict[int, bytes] = {}
        #: 0x60C2 as the drives hold it (the EDS default at power-up)
        self.period = InterpolationPeriod(10, -3)
        self._stop = threading.Event()
        self._rx = threading.Thread(target=self._receive, name="bench-rx", daemon=True)
        self._rx.start()

    def send(self, can_id: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))

    def send_message(self, message) -> None:
        self.send(*message.encode())

    def _receive(self) -> None:
        feedback = self.feedback
        while not self._stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is None:
                continue
            can_id = msg.arbitration_id
            if can_id in MASTER_IDS:
                continue  # our own frame (udp_multicast)
            base, node = can_id & 0x780, can_id & 0x7F
            if base == 0x180 and node in feedback:
                position, _statusword, counter = _FB.unpack(msg.data)
                feedback[node].append((time.monotonic(), counter, position))
            elif base == 0x080 and node:
                code, _, _, slot, _ = struct.unpack("<HBHHB", msg.data)
                self.emcy.append((node, code, slot, time.monotonic()))
            elif base == 0x580:
                self.sdo_replies[node] = bytes(msg.data)

    def sdo_write(self, node: int, index: int, subindex: int, data: bytes) -> None:
        self.sdo_replies.pop(node, None)
        request = SdoRequest(node, SdoRequestKind.DOWNLOAD, index, subindex, data)
        self.send_message(request)
        deadline = time.monotonic() + 2.0
        while node not in self.sdo_replies:
            if time.monotonic() > deadline:
                raise RuntimeError(f"no SDO answer from node {node}")
            time.sleep(0.001)
        if self.sdo_replies[node][0] != 0x60:
            raise RuntimeError(f"SDO write refused by node {node}: {self.sdo_replies[node].hex()}")

    def close(self) -> None:
        self._stop.set()
        self._rx.join(2.0)


def _configure_and_enable(master: Master, period_us: int) -> None:
    """Each joint's scaling and the stream period by SDO (as the host does), NMT start, then
    every drive enabled in interpolated position mode."""
    ip = master.period
    master.send_message(NmtCommand(NmtCommandSpecifier.ENTER_PRE_OPERATIONAL, 0))
    time.sleep(0.05)
    for j in JOINTS:  # the drives power up with the EDS scaling: the host writes each joint's
        for (index, sub), value in j.scaling.objects().items():
            master.sdo_write(j.node_id, index, sub, struct.pack("<I", value))
    for node in NODES:
        # from the power-up 10 x 10^-3 s, through supported periods only (docs/protocol.md §4)
        encoding = {od.INTERPOLATION_TIME_UNITS: ip.units, od.INTERPOLATION_TIME_INDEX: ip.index}
        for sub, value in period_writes(ip.units, ip.index, period_us):
            master.sdo_write(node, od.INTERPOLATION_TIME_PERIOD, sub, struct.pack("<b", value)
                             if sub == od.INTERPOLATION_TIME_INDEX else bytes([value]))
            encoding[sub] = value
        master.sdo_write(
            node,
            od.TPDO_COMM_BASE,
            od.PDO_COMM_EVENT_TIMER,
            struct.pack("<H", max(1, period_us // 1000)),
        )
    master.period = InterpolationPeriod(encoding[od.INTERPOLATION_TIME_UNITS],
                                        encoding[od.INTERPOLATION_TIME_INDEX])
    master.send_message(NmtCommand(NmtCommandSpecifier.START, 0))
    time.sleep(0.05)
    for node in NODES:
        master.send_message(ControlPdo(node, 0x80, OpMode.INTERPOLATED_POSITION))
        for word in (0x00, 0x06, 0x07, 0x0F):
            master.send_message(ControlPdo(node, word, OpMode.INTERPOLATED_POSITION))


def stream(master: Master, rate_hz: int, duration_s: float,
           lookahead_s: float = DEFAULT_LOOKAHEAD_S) -> dict:
    """Configure (as the host does: the joint's scaling, then the stream period), enable,
    stream and evaluate one run."""
    period_us = round(1e6 / rate_hz)
    _configure_and_enable(master, period_us)
    time.sleep(0.1)
    start = {n: master.feedback[n][-1][2] for n in NODES}
    for n in NODES:
        master.feedback[n].clear()
    master.emcy.clear()
    period_s = period_us / 1e6
    count = int(duration_s / period_s)
    lookahead = math.ceil(lookahead_s / period_s)
    # 5 mm on a linear joint, 1° on a rotary one, in the joint's configured counts
    amplitude = {j.node_id: round((1.0 if j.unit == "deg" else 5.0) * j.scaling.counts_per_unit)
                 for j in JOINTS}

    def plan(node: int, k: int) -> int:
        t = min(k, count) * period_s
        ramp = min(1.0, t / 1.0, (count * period_s - t) / 1.0)  # 1 s fade in/out
        return start[node] + round(amplitude[node] * ramp * math.sin(2 * math.pi * t / 4.0 + node))

    def send_slot(k: int) -> None:
        flags = SetpointFlags.END if k == count else SetpointFlags.NONE
        for node in NODES:
            master.send_message(SetpointPdo(node, plan(node, k), k % 65536, flags))

    for k in range(lookahead):
        send_slot(k)
        time.sleep(0.001)  # 8 frames per ms: about what a 1 Mbit/s bus carries
    for node in NODES:
        master.send_message(ControlPdo(node, 0x1F, OpMode.INTERPOLATED_POSITION))
    time.sleep(0.02)
    master.send_message(Sync(1))
    t0 = time.monotonic()
    next_sync, sync_counter, next_beat = t0 + 0.1, 1, t0
    last_beat, beat_gap = t0, 0.0
    for k in range(lookahead, count + 1):
        due = t0 + (k - lookahead) * period_s
        now = time.monotonic()
        if now >= next_beat:
            master.send(0x77F, b"\x05")
            beat_gap = max(beat_gap, now - last_beat)
            last_beat, next_beat = now, now + 0.05
        if now >= next_sync:
            sync_counter = sync_counter % 240 + 1
            master.send_message(Sync(sync_counter))
            next_sync += 0.1
        if due > now:
            time.sleep(due - now)
        send_slot(k)
    end = t0 + count * period_s + 0.3
    while time.monotonic() < end:
        master.send(0x77F, b"\x05")
        time.sleep(0.05)
    result = evaluate(master, t0, period_s, count, plan, end)
    result["host_heartbeat_max_gap_ms"] = 1e3 * beat_gap
    result.update(estop_latency(master))
    return result


def estop_latency(master: Master, repeats: int = 10) -> dict:
    """E-stop frame (000#8000) to the eighth EMCY 0x9000, with all eight drives enabled."""
    latencies = []
    for _ in range(repeats):
        master.send_message(NmtCommand(NmtCommandSpecifier.START, 0))
        for node in NODES:
            for word in (0x80, 0x00, 0x06, 0x07, 0x0F):
                master.send_message(ControlPdo(node, word, OpMode.PROFILE_POSITION))
        time.sleep(0.1)
        master.emcy.clear()
        sent = time.monotonic()
        master.send(0x000, b"\x80\x00")
        deadline = sent + 1.0
        while time.monotonic() < deadline:
            answers = {n for n, code, _, _ in master.emcy if code == EmcyCode.NETWORK_ESTOP.value}
            if len(answers) == len(NODES):
                latencies.append(max(t for n, c, _, t in master.emcy if c == 0x9000) - sent)
                break
            time.sleep(0.0005)
    latencies.sort()
    return {
        "estop_latency_p50_ms": 1e3 * latencies[len(latencies) // 2] if latencies else None,
        "estop_latency_max_ms": 1e3 * latencies[-1] if latencies else None,
        "estop_missed": repeats - len(latencies),
    }


def evaluate(master: Master, t0: float, period_s: float, count: int, plan, end: float) -> dict:
    lost = 0
    latencies: list[float] = []
    errors: list[int] = []
    lags: list[float] = []
    for node, frames in master.feedback.items():
        # the stream's frames: from the first with counter 0 after the start SYNC was sent
        first = next(
            (i for i, f in enumerate(frames) if f[0] >= t0 - 0.002 and f[1] == 0), len(frames)
        )
        frames = frames[first:]
        counters = [c for _, c, _ in frames if c <= count]
        if counters:
            expected = counters[-1] - counters[0] + 1
            lost += expected - len(set(counters)) + counters[0]  # also the first ones missing
        for host_t, counter, position in frames:
            if counter > count:
                continue
            latencies.append(host_t - (t0 + counter * period_s))
            target = plan(node, counter)
            errors.append(abs(position - target))
            velocity = (plan(node, counter + 1) - plan(node, counter - 1)) / (2 * period_s)
            if abs(velocity) > 2000 and 0 < counter < count:
                lags.append((target - position) / velocity)
    latencies.sort()
    lags.sort()

    def pct(values: list[float], q: float) -> float:
        return 1e3 * values[min(len(values) - 1, int(q * len(values)))] if values else math.nan

    codes = [code for _, code, _, host_t in master.emcy if host_t <= end]
    return {
        "feedback_frames": sum(len(f) for f in master.feedback.values()),
        "feedback_lost": lost,
        "setpoints_lost": codes.count(EmcyCode.SETPOINT_SEQUENCE.value),
        "underruns": codes.count(EmcyCode.SETPOINT_UNDERRUN.value),
        "other_emcy": sorted({hex(c) for c in codes} - {"0x0", hex(0xFF01), hex(0xFF02)}),
        "feedback_latency_p50_ms": pct(latencies, 0.5),
        "feedback_latency_p99_ms": pct(latencies, 0.99),
        "motion_lag_ms": pct(lags, 0.5),
        "max_tracking_error_counts": max(errors) if errors else None,
    }


def process_cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat", encoding="ascii") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_inproc(rate_hz: int, duration_s: float) -> dict:
    channel = f"bench-{uuid.uuid4().hex[:8]}"
    drives = DriveSet({"interface": "virtual", "channel": channel})
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    drives.start()
    master = Master(bus)
    try:
        time.sleep(0.2)
        before = drives.stats()
        result = stream(master, rate_hz, duration_s)
        after = drives.stats()
    finally:
        master.close()
        drives.stop()
        bus.shutdown()
    late = sorted(after.lateness_s[len(before.lateness_s) :])
    result.update(
        {
            "drive_cpu_share": (after.cpu_s - before.cpu_s) / (after.wall_s - before.wall_s),
            "tick_late_p50_ms": 1e3 * late[len(late) // 2] if late else math.nan,
            "tick_late_p99_ms": 1e3 * late[int(0.99 * len(late))] if late else math.nan,
            "tick_late_max_ms": 1e3 * late[-1] if late else math.nan,
            "clock_resyncs": after.clock_resyncs,
        }
    )
    return result


def run_xproc(rate_hz: int, duration_s: float) -> dict:
    port = random.Random(time.time_ns()).randint(20000, 60000)
    stats_path = Path(tempfile.mkdtemp()) / "stats.json"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "dockctl.virtual_axes",
            "--interface",
            "udp_multicast",
            "--channel",
            LOCAL_UDP_GROUP,
            "--port",
            str(port),
            "--stats-json",
            str(stats_path),
        ],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    bus = can.Bus(interface="udp_multicast", channel=LOCAL_UDP_GROUP, port=port)
    enlarge_receive_buffer(bus)
    master = Master(bus)
    try:
        deadline = time.monotonic() + 20
        while not master.sdo_replies and time.monotonic() < deadline:
            master.send_message(SdoRequest(1, SdoRequestKind.UPLOAD, od.DEVICE_TYPE, 0))
            time.sleep(0.2)
        cpu0, wall0 = process_cpu_s(proc.pid), time.monotonic()
        result = stream(master, rate_hz, duration_s)
        cpu1, wall1 = process_cpu_s(proc.pid), time.monotonic()
    finally:
        master.close()
        bus.shutdown()
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=10)
    loop = json.loads(stats_path.read_text()) if stats_path.exists() else {}
    result.update(
        {
            "drive_cpu_share": (cpu1 - cpu0) / (wall1 - wall0),
            "tick_late_p50_ms": loop.get("lateness_p50_ms"),
            "tick_late_p99_ms": loop.get("lateness_p99_ms"),
            "tick_late_max_ms": loop.get("lateness_max_ms"),
            "clock_resyncs": loop.get("clock_resyncs"),
        }
    )
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", default="100,250,500")
    parser.add_argument("--duration-s", type=float, default=10.0)
    parser.add_argument("--modes", default="inproc,xproc")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    sys.setswitchinterval(0.0005)  # the master's threads must not wait 5 ms for the GIL
    results = []
    print(f"uptime: {os.getloadavg()}", flush=True)
    for mode in args.modes.split(","):
        for rate in (int(r) for r in args.rates.split(",")):
            run = run_inproc if mode == "inproc" else run_xproc
            result = {"mode": mode, "rate_hz": rate, "load_before": os.getloadavg()[0]}
            result.update(run(rate, args.duration_s))
            results.append(result)
            print(json.dumps(result), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
