"""Motion integrates from whole drive ticks: the same frames give the same motion, and host
jitter shorter than the buffered lookahead changes nothing in what moved."""

from __future__ import annotations

import math
import random
import struct
import time
import uuid

import can
from va_rig import make_rig

from dockctl.protocol.cia402 import OpMode
from dockctl.protocol.frames import NmtCommand, NmtCommandSpecifier, Sync
from dockctl.protocol.pdo import ControlPdo, SetpointFlags, SetpointPdo
from dockctl.virtual_axes.drive_set import DriveSet

NODES = (1, 4)  # a linear and a rotary joint
SLOTS = 100  # 1 s at 100 Hz (0x60C2 default 10 ms)
TICKS_PER_SLOT = 10
PERIOD_S = 0.010


def plan(start: int, node: int, k: int) -> int:
    amplitude = 3000 if node == 1 else 1500
    return start + round(amplitude * (1 - math.cos(math.pi * k / SLOTS)) / 2)


def manual_run(channel: str) -> tuple[list[tuple[int, bytes]], dict[str, float]]:
    rig = make_rig(channel)
    try:
        for node in NODES:
            rig.enable(node, OpMode.INTERPOLATED_POSITION)
        start = {n: rig.drives.drive(n).position_actual for n in NODES}
        for k in range(20):
            for n in NODES:
                rig.send_message(SetpointPdo(n, plan(start[n], n, k), k))
        for n in NODES:
            rig.control(n, 0x1F, OpMode.INTERPOLATED_POSITION)
        rig.take()
        rig.send_message(Sync(1))
        for k in range(20, SLOTS + 1):
            rig.step(TICKS_PER_SLOT)
            for n in NODES:
                flags = SetpointFlags.END if k == SLOTS else SetpointFlags.NONE
                rig.send_message(SetpointPdo(n, plan(start[n], n, k), k, flags))
        rig.step(20 * TICKS_PER_SLOT)
        frames = [f for f in rig.take() if f[0] in (0x181, 0x184)]
        return frames, rig.drives.true_positions()
    finally:
        rig.drives.stop()
        rig.bus.shutdown()


def test_same_frames_same_motion_byte_for_byte() -> None:
    a = manual_run(f"det-{uuid.uuid4().hex[:8]}")
    b = manual_run(f"det-{uuid.uuid4().hex[:8]}")
    assert a == b
    assert len(a[0]) > 1.8 * SLOTS


def threaded_run(jitter_s: float, seed: int) -> dict[int, dict[int, int]]:
    """Stream on the real-time drive thread with a host that sleeps up to ``jitter_s``
    (lookahead 0.4 s); returns position actual by period counter per node."""
    channel = f"det-{uuid.uuid4().hex[:8]}"
    rng = random.Random(seed)
    with DriveSet({"interface": "virtual", "channel": channel}):
        bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        try:

            def send(message) -> None:
                can_id, data = message.encode()
                bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))

            send(NmtCommand(NmtCommandSpecifier.START, 0))
            for n in NODES:
                for word in (0x06, 0x07, 0x0F):
                    send(ControlPdo(n, word, OpMode.INTERPOLATED_POSITION))
            start: dict[int, int] = {}
            deadline = time.monotonic() + 2.0
            while len(start) < len(NODES) and time.monotonic() < deadline:
                msg = bus.recv(0.05)
                if msg is not None and msg.arbitration_id in (0x181, 0x184):
                    start[msg.arbitration_id & 0x7F] = struct.unpack_from("<i", msg.data)[0]
            lookahead = 40  # 0.4 s
            for k in range(lookahead):
                for n in NODES:
                    send(SetpointPdo(n, plan(start[n], n, k), k))
            for n in NODES:
                send(ControlPdo(n, 0x1F, OpMode.INTERPOLATED_POSITION))
            time.sleep(0.01)
            while bus.recv(0.0) is not None:
                pass
            send(Sync(1))
            t0 = time.monotonic()
            feedback: dict[int, dict[int, int]] = {n: {} for n in NODES}
            for k in range(lookahead, SLOTS + 1):
                due = t0 + (k - lookahead) * PERIOD_S + rng.uniform(0.0, jitter_s)
                while (now := time.monotonic()) < due:
                    msg = bus.recv(max(0.0, due - now))
                    if msg is not None and msg.arbitration_id in (0x181, 0x184):
                        pos, _, counter = struct.unpack("<iHH", msg.data)
                        feedback[msg.arbitration_id & 0x7F][counter] = (
                            pos - start[msg.arbitration_id & 0x7F]
                        )
                for n in NODES:
                    flags = SetpointFlags.END if k == SLOTS else SetpointFlags.NONE
                    send(SetpointPdo(n, plan(start[n], n, k), k, flags))
            end = time.monotonic() + 0.4 + lookahead * PERIOD_S
            while (now := time.monotonic()) < end:
                msg = bus.recv(end - now)
                if msg is not None and msg.arbitration_id in (0x181, 0x184):
                    pos, _, counter = struct.unpack("<iHH", msg.data)
                    feedback[msg.arbitration_id & 0x7F][counter] = (
                        pos - start[msg.arbitration_id & 0x7F]
                    )
            return feedback
        finally:
            bus.shutdown()


def test_host_jitter_within_the_lookahead_changes_nothing() -> None:
    calm = threaded_run(0.0, 1)
    jittery = threaded_run(0.15, 2)  # up to 150 ms late, lookahead 400 ms
    for n in NODES:
        common = sorted(set(calm[n]) & set(jittery[n]) & set(range(SLOTS + 1)))
        assert len(common) > 0.9 * SLOTS
        # relative to where each run started, the same slot shows the same motion
        # (one feedback line: the start positions are quantised independently)
        assert max(abs(calm[n][c] - jittery[n][c]) for c in common) <= 10


def test_a_starved_drive_thread_loses_no_host_heartbeat_and_no_setpoint() -> None:
    """Hold the drive loop off for 400 ms (as a loaded machine may) while the host goes on
    sending its heartbeat: the drives catch up and report no heartbeat loss."""
    channel = f"det-{uuid.uuid4().hex[:8]}"
    with DriveSet({"interface": "virtual", "channel": channel}) as drives:
        bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        try:
            bus.send(can.Message(arbitration_id=0x000, data=b"\x01\x00", is_extended_id=False))
            for word in (0x06, 0x07, 0x0F):
                can_id, data = ControlPdo(2, word, OpMode.PROFILE_POSITION).encode()
                bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
            beat = can.Message(arbitration_id=0x77F, data=b"\x05", is_extended_id=False)
            for _ in range(4):
                bus.send(beat)
                time.sleep(0.05)
            with drives.loop.lock:  # the drive thread cannot run
                for _ in range(8):
                    bus.send(beat)
                    time.sleep(0.05)
            for _ in range(4):
                bus.send(beat)
                time.sleep(0.05)
            drive = drives.drive(2)
            assert drive.sm.state.name == "OPERATION_ENABLED"
            assert [e for e in drive.emcy_log if e[1].value == 0x8130] == []
            assert drives.stats().drive_ticks > 0.5 * 1000
        finally:
            bus.shutdown()
