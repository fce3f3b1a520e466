"""`python -m dockctl.virtual_axes` in its own process, talked to over udp_multicast on the
interface-local group with a port of this test's own; SIGTERM stops it cleanly."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time

import can
import pytest

from dockctl.protocol import ESTOP, decode
from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import OpMode, State, state_from_statusword
from dockctl.protocol.emcy import EmcyCode
from dockctl.protocol.frames import NmtCommand, NmtCommandSpecifier
from dockctl.protocol.pdo import ControlPdo
from dockctl.protocol.sdo import SdoRequest, SdoRequestKind, SdoResponse
from dockctl.virtual_axes import LOCAL_UDP_GROUP

pytestmark = pytest.mark.multiprocess
OWN_IDS = (
    {0x000, 0x080, 0x77F}
    | {0x600 + n for n in range(1, 9)}
    | {base + n for base in (0x200, 0x300, 0x400) for n in range(1, 9)}
)


def recv_until(bus: can.BusABC, predicate, timeout_s: float) -> can.Message:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = bus.recv(0.05)
        if msg is None or msg.arbitration_id in OWN_IDS:
            continue  # udp_multicast hands us our own frames back
        if predicate(msg):
            return msg
    raise AssertionError("timed out waiting for a frame")


@pytest.fixture
def remote_axes(tmp_path):
    port = random.Random(os.getpid() * 7919 + time.time_ns()).randint(20000, 60000)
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
            str(tmp_path / "stats.json"),
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    bus = can.Bus(interface="udp_multicast", channel=LOCAL_UDP_GROUP, port=port)
    try:
        yield proc, bus, tmp_path / "stats.json"
    finally:
        bus.shutdown()
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_remote_drives_answer_and_stop_cleanly(remote_axes) -> None:
    proc, bus, stats_path = remote_axes
    # the drives boot (or are already up: then their heartbeats come every 100 ms)
    recv_until(bus, lambda m: m.arbitration_id == 0x703, 15.0)
    request = SdoRequest(3, SdoRequestKind.UPLOAD, od.DEVICE_TYPE, 0)
    bus.send(
        can.Message(
            arbitration_id=request.encode()[0], data=request.encode()[1], is_extended_id=False
        )
    )
    reply = recv_until(bus, lambda m: m.arbitration_id == 0x583, 2.0)
    response = SdoResponse.decode(reply.arbitration_id, bytes(reply.data))
    assert int.from_bytes(response.data, "little") == od.DEVICE_TYPE_CIA402_STEPPER

    def send(message) -> None:
        can_id, data = message.encode()
        bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))

    send(NmtCommand(NmtCommandSpecifier.START, 3))
    for word in (0x06, 0x07, 0x0F):
        send(ControlPdo(3, word, OpMode.PROFILE_POSITION))
    status = recv_until(
        bus,
        lambda m: (
            m.arbitration_id == 0x283
            and state_from_statusword(decode(0x283, bytes(m.data)).statusword)
            is State.OPERATION_ENABLED
        ),
        2.0,
    )
    assert status is not None
    send(ESTOP)
    emcy = recv_until(bus, lambda m: m.arbitration_id == 0x83, 2.0)
    assert decode(0x83, bytes(emcy.data)).code is EmcyCode.NETWORK_ESTOP
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=10)
    assert proc.returncode == 0, stderr
    assert "virtual-axes: stopped" in stderr
    stats = json.loads(stats_path.read_text())
    assert stats["own_frames_dropped"] > 0  # udp_multicast handed the drives their own frames
    assert stats["send_errors"] == 0 and stats["clock_resyncs"] == 0


def test_dockctl_plugin_runs_until_sigint() -> None:
    """`dockctl virtual-axes` (the entry-point plugin) starts, then stops cleanly on SIGINT."""
    dockctl = os.path.join(os.path.dirname(sys.executable), "dockctl")
    proc = subprocess.Popen(
        [dockctl, "virtual-axes", "--interface", "virtual", "--channel", "sigint-test"],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stderr.readline()
        assert "8 drives on" in line, line
        proc.send_signal(signal.SIGINT)
        _, rest = proc.communicate(timeout=10)
        assert proc.returncode == 0, rest
        assert "virtual-axes: stopped" in rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_refuses_a_non_local_group_and_a_missing_port() -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "dockctl.virtual_axes",
            "--interface",
            "udp_multicast",
            "--channel",
            "ff15:7079:7468:6f6e:6465:6d6f:6d63:6173",
            "--port",
            "45000",
        ],
        capture_output=True,
        check=False,
        text=True,
        timeout=20,
    )
    assert result.returncode == 2 and "interface-local" in result.stderr
    result = subprocess.run(
        [sys.executable, "-m", "dockctl.virtual_axes", "--interface", "udp_multicast"],
        capture_output=True,
        check=False,
        text=True,
        timeout=20,
    )
    assert result.returncode == 2 and "explicit port" in result.stderr
