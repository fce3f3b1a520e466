"""Fault injection from the test process, and the times of a fault read from a recording.

Faults reach the virtual drives the way an integration engineer's tool would send them: an SDO
download to the drive's fault-injection object 0x2020 (docs/protocol.md §13), a signal to a
process, or frames on the bus from a process of their own (``flood.py``). Every time here is a
frame timestamp (wall clock, the time base python-can stamps received frames with), read from
the dock's own recording: the drive's SDO acknowledgement of the injection, the host's e-stop
frame, and the position feedback (TPDO1, or SDO reads of 0x6064) by which the host verified each
drive still.
"""

from __future__ import annotations

import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import can
from dockctl.host.recording.channels import Direction
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind
from mp_rig import HERE, ROOT, open_bus

FAULT_INJECTION = 0x2020
POSITION_ACTUAL_VALUE = 0x6064
#: the e-stop frame (docs/protocol.md: NMT enter PRE-OPERATIONAL, all nodes)
ESTOP_FRAME = (0x000, bytes([0x80, 0x00]))


@dataclass(frozen=True)
class Injection:
    """A 0x2020 sub-index and the value that switches its fault on (0 switches it off)."""

    sub: int
    value: int
    size: int  # bytes of the object (docs/protocol.md object table)


STALL = Injection(4, 1, 1)
ENCODER_GLITCH = Injection(5, 3000, 4)  # 3 mm (1000 counts/mm), once
LIMIT_SWITCH = Injection(6, 2, 1)  # the positive limit switch
HEARTBEAT_PAUSED = Injection(3, 1, 1)
RPDO_DROPPED = Injection(1, 1, 1)
RPDO_DELAYED = Injection(2, 200, 2)  # ms, every setpoint frame
MUTE = Injection(7, 1, 1)


def sdo_download(port: int, node: int, index: int, sub: int, value: int, size: int,
                 timeout_s: float = 1.0) -> bool:
    """Expedited SDO download from this process; True if the drive acknowledged it."""
    data = int(value).to_bytes(size, "little", signed=value < 0)
    cid, payload = SdoRequest(node, SdoRequestKind.DOWNLOAD, index, sub, data).encode()
    bus = open_bus(port)
    try:
        bus.send(can.Message(arbitration_id=cid, data=payload, is_extended_id=False))
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            msg = bus.recv(left)
            if (msg is not None and msg.arbitration_id == 0x580 + node
                    and bytes(msg.data[:4]) == bytes([0x60, index & 0xFF, index >> 8, sub])):
                return True
        return False
    finally:
        bus.shutdown()


def inject(port: int, node: int, fault: Injection, on: bool = True) -> bool:
    return sdo_download(port, node, FAULT_INJECTION, fault.sub, fault.value if on else 0,
                        fault.size)


def clear_all(port: int, nodes=range(1, 9)) -> None:
    """Every clearable 0x2020 fault off on ``nodes`` (a muted drive cannot hear it)."""
    for node in nodes:
        for fault in (STALL, LIMIT_SWITCH, HEARTBEAT_PAUSED, RPDO_DROPPED, RPDO_DELAYED):
            inject(port, node, fault, on=False)


def sdo_upload_i32(bus: can.BusABC, node: int, index: int, sub: int = 0,
                   timeout_s: float = 1.0) -> tuple[int, float] | None:
    """Expedited SDO upload of a 32-bit value on an open bus: (value, the answer's frame
    timestamp), or None if the drive did not answer."""
    cid, payload = SdoRequest(node, SdoRequestKind.UPLOAD, index, sub).encode()
    bus.send(can.Message(arbitration_id=cid, data=payload, is_extended_id=False))
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        msg = bus.recv(left)
        d = bytes(msg.data) if msg is not None else b""
        if (msg is not None and msg.arbitration_id == 0x580 + node and len(d) == 8
                and d[0] & 0xF0 == 0x40 and d[1:4] == bytes([index & 0xFF, index >> 8, sub])):
            return int.from_bytes(d[4:8], "little", signed=True), msg.timestamp
    return None


def start_hostile(port: int, mode: str, node: int, out: Path):
    """``hostile.py`` in a process of its own (a second transmitter on the bus)."""
    log = open(out / f"hostile-{mode}.out", "w")  # noqa: SIM115
    return subprocess.Popen(
        [sys.executable, str(HERE / "hostile.py"), "--port", str(port), "--mode", mode,
         "--node", str(node)],
        cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def start_flood(port: int, mode: str, rate_hz: float, seconds: float, out: Path):
    """``flood.py`` in a process of its own (another program on the bus)."""
    log = open(out / f"flood-{mode}.out", "w")  # noqa: SIM115
    return subprocess.Popen(
        [sys.executable, str(HERE / "flood.py"), "--port", str(port), "--mode", mode,
         "--rate-hz", str(rate_hz), "--seconds", str(seconds)],
        cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


# ---- times from a recording ------------------------------------------------------------------
@dataclass(frozen=True)
class FaultTimes:
    """Frame-timestamp times of one faulted run (s, wall clock; None where not in the file)."""

    injected_s: float | None  # the drive's SDO acknowledgement of the injection
    tripped_s: float | None  # the host's e-stop frame
    still_s: float | None  # the last change of any drive's position after the e-stop


def _is_ack(frame, node: int | None, sub: int | None) -> bool:
    d = frame.data
    return (0x581 <= frame.arbitration_id <= 0x588 and len(d) == 8 and d[0] == 0x60
            and d[1] | d[2] << 8 == FAULT_INJECTION
            and (sub is None or d[3] == sub)
            and (node is None or frame.arbitration_id == 0x580 + node))


def fault_times(rec, node: int | None = None, sub: int | None = None) -> FaultTimes:
    frames = rec.can_frames
    acks = [f.bus_time_s for f in frames if f.direction is Direction.RX and _is_ack(f, node, sub)]
    injected = acks[0] if acks else None
    trips = [f.bus_time_s for f in frames if f.direction is Direction.TX
             and (f.arbitration_id, bytes(f.data)) == ESTOP_FRAME]
    tripped = trips[0] if trips else None
    still = None
    if tripped is not None:
        last: dict[int, tuple[int, float]] = {}  # node -> (counts, time it first read so)
        for f in frames:
            d = f.data
            if f.bus_time_s <= tripped or f.direction is not Direction.RX or len(d) != 8:
                continue
            if (0x581 <= f.arbitration_id <= 0x588 and d[0] == 0x43
                    and d[1] | d[2] << 8 == POSITION_ACTUAL_VALUE):
                n, counts = f.arbitration_id - 0x580, int.from_bytes(d[4:8], "little", signed=True)
            elif 0x181 <= f.arbitration_id <= 0x188:  # TPDO1 (the host watches it after a stop)
                n, counts = f.arbitration_id - 0x180, int.from_bytes(d[0:4], "little", signed=True)
            else:
                continue
            if n not in last or abs(counts - last[n][0]) > 1:
                last[n] = (counts, f.bus_time_s)
        if last:
            still = max(t for _, t in last.values())
    return FaultTimes(injected, tripped, still)


def ms(a: float | None, b: float | None) -> float | None:
    """(b - a) in ms, None if either is missing."""
    return None if a is None or b is None else round((b - a) * 1000.0, 1)
