"""Per-tick CPU cost of the eight virtual drives, on the manual clock.

Eight drives (``DriveSet``, ``clock="manual"``) and a raw-frame master on one python-can
``virtual`` channel. For each scenario the drives are brought into a state, then
``DriveSet.step(1)`` is timed (``time.thread_time``: CPU of this thread only) over
``--ticks`` drive ticks, in blocks of 100 ticks; the master's own sending and receiving is
outside the timed blocks. Reported per scenario: CPU µs per drive tick for all eight drives
(median and best block: on a shared machine the best block is the least disturbed one), frames
the drives sent per tick.

Scenarios:

- ``preop_idle``: after boot-up, PRE-OPERATIONAL (heartbeats only);
- ``op_idle``: OPERATIONAL, SWITCH ON DISABLED (TPDO1 every 4 ms, TPDO2 every 100 ms);
- ``op_holding``: OPERATION ENABLED in profile position, standing still;
- ``stream_100hz``: mode 7, 0x60C2 = 10 ms, TPDO1 every 10 ms, one setpoint per axis every
  10 ms (a slow sine), SYNC every 100 ms, host heartbeat every 50 ms;
- ``homing``: mode 6, method 19 (home switch) at a search speed slow enough that the search
  runs through the whole measurement.

``--opcodes`` instead counts the Python bytecode instructions executed per drive tick
(``sys.settrace`` with opcode events, over 400 ticks): slow, but the same on a quiet and on
a loaded machine, so two versions of the code compare exactly (C functions such as
``struct.pack`` count as one call instruction).

``--trace FILE`` instead runs every scenario once, collecting after every tick, and writes
every frame the drives sent as ``scenario tick cob-id data`` lines: the wire output of the
drives, to compare byte for byte between two versions of the code (``diff``).

Run: ``.venv/bin/python benchmarks/bench_tick.py [--ticks 5000] [--scenarios a,b]
[--profile SCENARIO] [--opcodes] [--trace FILE] [--json out.json]``. Note ``uptime``: the machine is shared.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import math
import os
import pstats
import struct
import sys
import time
import uuid
from collections.abc import Callable

import can

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import OpMode
from dockctl.protocol.frames import NmtCommand, NmtCommandSpecifier, Sync
from dockctl.protocol.pdo import ControlPdo, SetpointPdo
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind
from dockctl.protocol.timing import period_writes
from dockctl.virtual_axes.drive_set import DriveSet

NODES = tuple(range(1, 9))
BLOCK_TICKS = 100  # a whole number of every period in the scenarios (4, 10, 50, 100 ticks)


class Rig:
    """Eight drives on the manual clock and a raw master end of the same virtual channel."""

    def __init__(self, trace: list[str] | None = None, name: str = "") -> None:
        channel = f"bench-tick-{uuid.uuid4().hex[:8]}"
        self.drives = DriveSet({"interface": "virtual", "channel": channel}, clock="manual")
        self.bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.drives.start()
        self.trace = trace
        self.name = name
        self.frames = 0
        self.on_tick: Callable[[int], None] = lambda tick: None

    def send(self, can_id: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))

    def send_message(self, message) -> None:
        self.send(*message.encode())

    def collect(self) -> list[can.Message]:
        got = []
        while (msg := self.bus.recv(0.0)) is not None:
            got.append(msg)
        self.frames += len(got)
        if self.trace is not None:
            tick = self.drives.loop.drive_ticks
            for msg in got:
                self.trace.append(f"{self.name} {tick} {msg.arbitration_id:03X} {msg.data.hex()}")
        return got

    def step(self, ticks: int = 1) -> None:
        for _ in range(ticks):
            self.on_tick(self.drives.loop.drive_ticks)
            self.drives.step(1)
            self.collect()

    def sdo_write(self, node: int, index: int, subindex: int, data: bytes) -> None:
        self.send_message(SdoRequest(node, SdoRequestKind.DOWNLOAD, index, subindex, data))
        self.step(1)

    def nmt(self, command: NmtCommandSpecifier) -> None:
        self.send_message(NmtCommand(command, 0))
        self.step(1)

    def control(self, words: tuple[int, ...], mode: OpMode) -> None:
        for word in words:
            for node in NODES:
                self.send_message(ControlPdo(node, word, mode))
            self.step(1)

    def close(self) -> None:
        self.drives.stop()
        self.bus.shutdown()


# ------------------------------------------------------------------------------ scenarios
def setup_preop_idle(rig: Rig) -> None:
    rig.step(10)


def setup_op_idle(rig: Rig) -> None:
    rig.nmt(NmtCommandSpecifier.START)
    rig.step(10)


def setup_op_holding(rig: Rig) -> None:
    rig.nmt(NmtCommandSpecifier.START)
    rig.control((0x06, 0x07, 0x0F), OpMode.PROFILE_POSITION)
    rig.step(50)


def setup_stream_100hz(rig: Rig) -> None:
    period_us = 10_000
    for node in NODES:  # the power-up 10 x 10^-3 s: nothing to write at 10 ms
        for sub, value in period_writes(10, -3, period_us):
            rig.sdo_write(node, od.INTERPOLATION_TIME_PERIOD, sub, bytes([value]))
        rig.sdo_write(node, od.TPDO_COMM_BASE, od.PDO_COMM_EVENT_TIMER, struct.pack("<H", 10))
    rig.nmt(NmtCommandSpecifier.START)
    rig.control((0x06, 0x07, 0x0F), OpMode.INTERPOLATED_POSITION)
    drives = rig.drives
    start = {n: drives.drive(n).position_actual for n in NODES}
    amplitude = {n: (2500 if n in (4, 8) else 5000) for n in NODES}
    lookahead = 30
    slot_ticks = period_us // 1000

    def setpoints(k: int) -> None:
        for node in NODES:
            position = start[node] + round(amplitude[node] * math.sin(2 * math.pi * k / 400))
            rig.send_message(SetpointPdo(node, position, k % 65536))

    for k in range(lookahead):
        setpoints(k)
    rig.control((0x1F,), OpMode.INTERPOLATED_POSITION)
    rig.send_message(Sync(1))
    t0 = drives.loop.drive_ticks + 1
    sync_counter = [1]

    def on_tick(tick: int) -> None:
        since = tick - t0
        if since % slot_ticks == 0:
            setpoints(since // slot_ticks + lookahead)
        if since % 100 == 0 and since > 0:
            sync_counter[0] = sync_counter[0] % 240 + 1
            rig.send_message(Sync(sync_counter[0]))
        if since % 50 == 0:
            rig.send(0x77F, b"\x05")

    rig.on_tick = on_tick
    rig.step(200)


def setup_homing(rig: Rig) -> None:
    for node in NODES:
        rig.sdo_write(node, od.HOMING_METHOD, 0, struct.pack("<b", 19))
        rig.sdo_write(node, od.HOMING_SPEEDS, od.HOMING_SPEED_SEARCH_SWITCH,
                      struct.pack("<I", 200))
        rig.sdo_write(node, od.HOMING_SPEEDS, od.HOMING_SPEED_SEARCH_ZERO, struct.pack("<I", 100))
        rig.sdo_write(node, od.HOMING_ACCELERATION, 0, struct.pack("<I", 20_000))
    rig.nmt(NmtCommandSpecifier.START)
    rig.control((0x06, 0x07, 0x0F, 0x1F), OpMode.HOMING)
    rig.step(50)


SCENARIOS: dict[str, Callable[[Rig], None]] = {
    "preop_idle": setup_preop_idle,
    "op_idle": setup_op_idle,
    "op_holding": setup_op_holding,
    "stream_100hz": setup_stream_100hz,
    "homing": setup_homing,
}


# ------------------------------------------------------------------------------ measuring
def measure(name: str, ticks: int, profile: bool = False) -> dict:
    """CPU µs per drive tick of ``DriveSet.step(1)`` in one scenario."""
    rig = Rig(name=name)
    try:
        SCENARIOS[name](rig)
        rig.frames = 0
        blocks: list[float] = []
        profiler = cProfile.Profile() if profile else None
        step = rig.drives.step
        on_tick = rig.on_tick
        loop = rig.drives.loop
        for _ in range(max(1, ticks // BLOCK_TICKS)):
            spent = 0.0
            for _ in range(BLOCK_TICKS):
                on_tick(loop.drive_ticks)  # the master's frames: not timed
                if profiler is not None:
                    profiler.enable()
                begin = time.thread_time()
                step(1)
                spent += time.thread_time() - begin
                if profiler is not None:
                    profiler.disable()
            rig.collect()
            blocks.append(spent / BLOCK_TICKS)
        measured = len(blocks) * BLOCK_TICKS
        if profiler is not None:
            pstats.Stats(profiler).sort_stats("tottime").print_stats(25)
        blocks.sort()
        return {
            "scenario": name,
            "ticks": measured,
            "us_per_tick_median": 1e6 * blocks[len(blocks) // 2],
            "us_per_tick_best": 1e6 * blocks[0],
            "frames_per_tick": rig.frames / measured,
        }
    finally:
        rig.close()


def count_opcodes(name: str, ticks: int = 400) -> float:
    """Python bytecode instructions executed per ``DriveSet.step(1)`` in one scenario."""
    rig = Rig(name=name)
    count = 0

    def local(frame, event, arg):
        nonlocal count
        if event == "opcode":
            count += 1
        return local

    def global_trace(frame, event, arg):
        frame.f_trace_opcodes = True
        return local

    try:
        SCENARIOS[name](rig)
        step = rig.drives.step
        loop = rig.drives.loop
        for _ in range(ticks):
            rig.on_tick(loop.drive_ticks)  # the master's frames: not counted
            sys.settrace(global_trace)
            step(1)
            sys.settrace(None)
            if loop.drive_ticks % BLOCK_TICKS == 0:
                rig.collect()
        return count / ticks
    finally:
        sys.settrace(None)
        rig.close()


def write_trace(path: str, ticks: int) -> int:
    """Every frame of every scenario, with its drive tick, one line each."""
    lines: list[str] = []
    for name, setup in SCENARIOS.items():
        rig = Rig(trace=lines, name=name)
        try:
            setup(rig)
            rig.step(ticks)
        finally:
            rig.close()
    with open(path, "w", encoding="ascii") as f:
        f.write("\n".join(lines) + "\n")
    return len(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ticks", type=int, default=5000, help="timed drive ticks per scenario")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--profile", default="", help="cProfile this scenario (top 25)")
    parser.add_argument("--opcodes", action="store_true", help="count bytecodes per tick")
    parser.add_argument("--trace", default="", help="write every frame to this file instead")
    parser.add_argument("--json", default="", help="write the results here")
    args = parser.parse_args()
    if args.trace:
        count = write_trace(args.trace, args.ticks)
        print(f"{count} frames written to {args.trace}")
        return
    if args.profile:
        measure(args.profile, args.ticks, profile=True)
        return
    names = [n for n in args.scenarios.split(",") if n]
    unknown = sorted(set(names) - set(SCENARIOS))
    if unknown:
        raise SystemExit(f"unknown scenario(s) {unknown}; known: {', '.join(SCENARIOS)}")
    if args.opcodes:
        print(f"{'scenario':<14} {'bytecodes/tick':>15}")
        for name in names:
            print(f"{name:<14} {count_opcodes(name):>15.0f}")
        return
    print(f"load before: {os.getloadavg()}")
    results = []
    print(f"{'scenario':<14} {'us/tick median':>15} {'best':>8} {'frames/tick':>12}")
    for name in names:
        r = measure(name, args.ticks)
        results.append(r)
        print(
            f"{name:<14} {r['us_per_tick_median']:>15.1f} {r['us_per_tick_best']:>8.1f} "
            f"{r['frames_per_tick']:>12.2f}"
        )
    print(f"load after: {os.getloadavg()}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"load": os.getloadavg(), "results": results}, f, indent=2)


if __name__ == "__main__":
    main()
