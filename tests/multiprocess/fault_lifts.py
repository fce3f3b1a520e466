"""How far each lift moved after a stop, from the drives' own answers on frame timestamps.

After an e-stop the drives are in PRE-OPERATIONAL and send no TPDO1, so the lifts' positions
are read by SDO (0x6064, the position actual value) from the test process: once when the
command has ended and once at least ``WINDOW_S`` after the stop (after the latest reference),
each stamped with its answer frame's receive time. The reference is the position the host itself read to verify the lift
still (its last 0x6064 read of that lift after its e-stop frame, in the recording), or, where
the host verified nothing (no stop, or no host left), the first read of the test.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from dockctl.host.recording.channels import Direction
from fault_rig import ESTOP_FRAME, POSITION_ACTUAL_VALUE, sdo_upload_i32
from fault_rows import LIFTS
from mp_rig import SCALINGS, open_bus

WINDOW_S = 2.0  # how long after the stop a lift is watched


@dataclass(frozen=True)
class LiftMotion:
    """One lift after the stop (mm; None where the drive did not answer)."""

    joint: int
    moved_mm: float | None  # largest distance from the reference over the window
    window_s: float | None  # reference to the last read, frame stamps
    reference: str  # "host" (the host's verified position) or "test" (the first read)


def _host_reads(rec) -> dict[int, tuple[float, float]]:
    """Per lift, the last 0x6064 the host read after its e-stop frame: (mm, frame stamp)."""
    if rec is None:
        return {}
    frames = rec.can_frames
    trips = [f.bus_time_s for f in frames if f.direction is Direction.TX
             and (f.arbitration_id, bytes(f.data)) == ESTOP_FRAME]
    if not trips:
        return {}
    out = {}
    for f in frames:
        d, node = bytes(f.data), f.arbitration_id - 0x580
        if (f.bus_time_s > trips[0] and node in LIFTS and len(d) == 8 and d[0] == 0x43
                and d[1] | d[2] << 8 == POSITION_ACTUAL_VALUE):
            counts = int.from_bytes(d[4:8], "little", signed=True)
            out[node] = (SCALINGS[node - 1].from_counts(counts), f.bus_time_s)
    return out


def _read_lifts(bus) -> dict[int, tuple[float, float]]:
    out = {}
    for node in LIFTS:
        got = sdo_upload_i32(bus, node, POSITION_ACTUAL_VALUE)
        got = got or sdo_upload_i32(bus, node, POSITION_ACTUAL_VALUE)  # one retry under load
        if got is not None:
            out[node] = (SCALINGS[node - 1].from_counts(got[0]), got[1])
    return out


def lift_motion(port: int, rec) -> list[LiftMotion]:
    """Each lift's motion over ``WINDOW_S`` after the stop the recording holds (or from now)."""
    host = _host_reads(rec)
    bus = open_bus(port)
    try:
        first = _read_lifts(bus)
        stamps = [t for _, t in host.values()] or [t for _, t in first.values()] or [time.time()]
        wait_s = max(stamps) + WINDOW_S - time.time()
        if wait_s > 0:
            time.sleep(wait_s)
        last = _read_lifts(bus)
    finally:
        bus.shutdown()
    out = []
    for node in LIFTS:
        ref = host.get(node) or first.get(node)
        reads = [r for r in (first.get(node), last.get(node)) if r is not None]
        if ref is None or not reads:
            out.append(LiftMotion(node, None, None, "host" if node in host else "test"))
            continue
        moved = max(abs(mm - ref[0]) for mm, _ in reads)
        out.append(LiftMotion(node, round(moved, 3), round(reads[-1][1] - ref[1], 2),
                              "host" if node in host else "test"))
    return out
