"""Robust virtual drives: no step from a de-energised motor, any received frame survives,
a crash of the drive loop is never a silent bus."""

from __future__ import annotations

import os
import random
import subprocess
import sys
import threading
import time

import can
import pytest
from va_rig import Rig

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import OpMode, State, state_from_statusword
from dockctl.protocol.emcy import EmcyCode
from dockctl.protocol.frames import NmtCommandSpecifier
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind
from dockctl.virtual_axes import LOCAL_UDP_GROUP, DriveLoopCrashed, EmbeddedBackend

PP = OpMode.PROFILE_POSITION


def state_of(rig: Rig, node: int) -> State:
    return state_from_statusword(rig.sdo_read(node, od.STATUSWORD))


# ------------------------------------------------------------------ no step while de-energised
def test_a_fault_from_an_encoder_glitch_holds_the_axis_still(rig: Rig) -> None:
    """The glitch puts the drive in FAULT; its sensor now disagrees with the step count, but a
    de-energised motor makes no step: the carriage stays exactly where it stopped."""
    rig.enable(1, PP)
    rig.sdo_write(1, od.FAULT_INJECTION, od.FI_ENCODER_GLITCH_COUNTS, 90_000, signed=True)
    rig.step(200)  # fault reaction, then FAULT
    assert state_of(rig, 1) is State.FAULT
    before = rig.drives.true_position("J1")
    rig.step(3000)
    assert rig.drives.true_position("J1") == before


def test_a_disabled_drive_with_a_glitch_never_moves(rig: Rig) -> None:
    before = rig.drives.true_positions()
    for node in range(1, 9):
        rig.sdo_write(node, od.FAULT_INJECTION, od.FI_ENCODER_GLITCH_COUNTS, -50_000, signed=True)
    rig.step(2000)
    assert rig.drives.true_positions() == before


# ------------------------------------------------------------------ any received frame survives
def _listened_ids(node: int) -> dict[int, int]:
    """COB-ID -> correct length of every frame a drive in OPERATIONAL acts on."""
    return {
        0x000: 2,
        0x080: 1,
        0x77F: 1,
        0x200 + node: 3,
        0x300 + node: 7,
        0x400 + node: 8,
        0x600 + node: 8,
    }


def test_wrong_dlc_on_every_drive_cob_id_is_counted_and_dropped(rig: Rig) -> None:
    rig.nmt(NmtCommandSpecifier.START)
    rig.step(5)
    rig.take()
    drive = rig.drives.drive(1)
    sent = 0
    for can_id, length in _listened_ids(1).items():
        for wrong in range(9):
            if wrong == length or (can_id == 0x080 and wrong == 0):
                continue  # SYNC: 0 or 1 bytes are both legal
            rig.send(can_id, bytes([0x80] * wrong))  # 0x80...: an e-stop, were it 2 bytes
            sent += 1
        rig.step(1)
    assert drive.malformed_frames == sent
    emcys = [f for f in rig.take() if 0x81 <= f[0] <= 0x88]
    assert not emcys  # nothing was acted on: no e-stop, no fault
    assert drive.nmt_state.name == "OPERATIONAL"
    assert state_of(rig, 1) is State.SWITCH_ON_DISABLED
    assert rig.drives.stats().frames_malformed >= sent


def test_random_frames_on_every_id_never_stop_the_drives(rig: Rig) -> None:
    """20 000 frames of random id, length and content on the manual clock: the drives keep
    running and answer afterwards (what the frames commanded, e.g. a reset, may happen)."""
    rng = random.Random(7)
    rig.nmt(NmtCommandSpecifier.START)
    for _ in range(2000):
        for _ in range(10):
            can_id = rng.choice((rng.randrange(0x800), rng.choice((0x000, 0x080, 0x77F))))
            if can_id < 0x780:
                can_id = can_id & 0x780 | rng.randint(1, 8) if can_id > 0x80 else can_id
            rig.send(can_id, rng.randbytes(rng.randint(0, 8)))
        rig.step(1)
    rig.take()
    rig.nmt(NmtCommandSpecifier.RESET_NODE)
    rig.step(5)
    boots = {f[0] for f in rig.take() if 0x701 <= f[0] <= 0x708 and f[1] == b"\x00"}
    assert boots == {0x700 + n for n in range(1, 9)}
    assert rig.sdo_read(5, od.DEVICE_TYPE) == od.DEVICE_TYPE_CIA402_STEPPER


@pytest.mark.slow
def test_a_3000_frames_per_s_random_flood_for_5_s_leaves_the_loop_running(
    virtual_channel: str,
) -> None:
    """Real-time loop thread; a flooder sends 3000 random frames/s for 5 s beside it."""
    from dockctl.virtual_axes import DriveSet

    drives = DriveSet({"interface": "virtual", "channel": virtual_channel}).start()
    flood = can.Bus(interface="virtual", channel=virtual_channel, receive_own_messages=False)
    listen = can.Bus(interface="virtual", channel=virtual_channel, receive_own_messages=False)
    rng = random.Random(11)
    try:
        start = time.monotonic()
        sent = 0
        while (elapsed := time.monotonic() - start) < 5.0:
            for _ in range(max(0, int(elapsed * 3000) - sent)):
                data = rng.randbytes(rng.randint(0, 8))
                frame = can.Message(
                    arbitration_id=rng.randrange(0x800), data=data, is_extended_id=False
                )
                flood.send(frame)
                sent += 1
            time.sleep(0.002)
        while sent < 15_000:  # the last burst
            empty = can.Message(arbitration_id=rng.randrange(0x800), is_extended_id=False)
            flood.send(empty)
            sent += 1
        drives.check_alive()
        while listen.recv(0.0) is not None:
            pass
        heard: set[int] = set()
        deadline = time.monotonic() + 2.0  # 100 ms heartbeats; slack for a loaded machine
        while time.monotonic() < deadline and len(heard) < 8:
            msg = listen.recv(0.05)
            if msg is not None and 0x701 <= msg.arbitration_id <= 0x708:
                heard.add(msg.arbitration_id)
        assert heard == {0x700 + n for n in range(1, 9)}  # every drive still beats
        ticks = drives.stats().drive_ticks
        time.sleep(0.3)
        stats = drives.stats()
        assert stats.drive_ticks > ticks  # the clock still runs
        assert stats.frames_malformed > 0
    finally:
        flood.shutdown()
        listen.shutdown()
        drives.stop()


# ------------------------------------------------------------------ a crash is never silent
def test_embedded_backend_raises_after_its_drive_loop_crashed() -> None:
    backend = EmbeddedBackend()
    backend.start()
    try:
        backend.faults.crash("J2")
        assert backend.drive_set is not None
        assert backend.drive_set.loop.crash_event.wait(2.0)
        with pytest.raises(DriveLoopCrashed, match="drive loop crashed"):
            backend.true_position("J1")
        with pytest.raises(DriveLoopCrashed):
            backend.faults.pause_heartbeat("J1")
        with pytest.raises(DriveLoopCrashed):
            _ = backend.bus_kwargs
    finally:
        backend.stop()


@pytest.mark.multiprocess
def test_the_drive_process_exits_non_zero_when_its_loop_crashes() -> None:
    port = random.Random(os.getpid() * 31 + time.time_ns()).randint(20000, 60000)
    proc = subprocess.Popen(
        [sys.executable, "-m", "dockctl.virtual_axes", "--interface", "udp_multicast",
         "--channel", LOCAL_UDP_GROUP, "--port", str(port)],
        stderr=subprocess.PIPE,
        text=True,
    )
    bus = can.Bus(interface="udp_multicast", channel=LOCAL_UDP_GROUP, port=port)
    try:
        assert "8 drives on" in proc.stderr.readline()
        request = SdoRequest(1, SdoRequestKind.DOWNLOAD, od.FAULT_INJECTION, od.FI_CRASH, b"\x01")
        can_id, data = request.encode()
        stop = threading.Event()

        def resend() -> None:  # until the process is gone (the first may beat its receive)
            while not stop.wait(0.2):
                bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))

        sender = threading.Thread(target=resend, daemon=True)
        sender.start()
        try:
            _, stderr = proc.communicate(timeout=15)
        finally:
            stop.set()
            sender.join(2.0)
        assert proc.returncode == 1, stderr
        assert "drive loop crashed" in stderr and "InjectedCrash" in stderr
    finally:
        bus.shutdown()
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_emcy_log_is_unchanged_by_malformed_frames(rig: Rig) -> None:
    """A drive in OPERATION ENABLED ignores a 1-byte NMT frame (not an e-stop)."""
    rig.enable(2, PP)
    rig.send(0x000, b"\x80")
    rig.step(3)
    assert not [e for e in rig.drives.drive(2).emcy_log if e[1] is EmcyCode.NETWORK_ESTOP]
    assert state_of(rig, 2) is State.OPERATION_ENABLED
