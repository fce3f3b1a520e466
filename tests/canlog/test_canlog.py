"""CAN logs: ``replay --export`` read back with python-can's own readers, byte-identical and
timed from the recording; the ``.mcap`` can.io plugin with can.player and can.logger."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

import dockctl.host.cli
from dockctl.host.cli import main
from dockctl.host.recording import Direction, RecordingMetadata, open_recording, read_recording

GROUP = "ff11:7079:7468:6f6e:6465:6d6f:6d63:6173"  # interface-local: never leaves this host
PORT = 43271  # this module's own port (docs/testing.md)
FRAMES = [
    (0x77F, b"\x05", False, Direction.TX),
    (0x201, bytes(range(8)), False, Direction.TX),
    (0x181, b"\x37\x12\x10\x27\x00\x00", False, Direction.RX),
    (0x1ABCDEF, b"\xff", True, Direction.RX),
    (0x000, b"\x80\x00", False, Direction.TX),
    (0x701, b"", False, Direction.RX),
]
SPACING_S = 0.010


@pytest.fixture(autouse=True)
def _replay_only(monkeypatch) -> None:
    monkeypatch.setattr(dockctl.host.cli, "COMMAND_MODULES", ("dockctl.host.cli.replay",))
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])


@pytest.fixture
def recorded(tmp_path: Path) -> Path:
    path = tmp_path / "run.mcap"
    with open_recording(path, RecordingMetadata(verb="dock")) as rec:
        for k, (can_id, data, ext, direction) in enumerate(FRAMES * 5):
            msg = can.Message(arbitration_id=can_id, data=data, is_extended_id=ext)
            rec.can_frame(msg, direction, host_time_s=100.0 + k * SPACING_S)
    return path


def _key(msg: can.Message) -> tuple:
    return (msg.arbitration_id, msg.is_extended_id, bytes(msg.data), msg.dlc)


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".trc", ".csv", ".log"])
def test_export_reads_back_byte_identical(recorded: Path, tmp_path: Path, suffix: str,
                                          capsys) -> None:
    out = tmp_path / f"out{suffix}"
    assert main(["replay", str(recorded), "--export", str(out)]) == 0
    assert f"exported {len(FRAMES) * 5} frames to {out}" in capsys.readouterr().out
    back = list(can.LogReader(out))
    assert [_key(m) for m in back] == [_key(m) for m in (
        can.Message(arbitration_id=i, data=d, is_extended_id=e) for i, d, e, _ in FRAMES * 5)]
    rec = read_recording(recorded)
    t0 = rec.can_frames[0].log_time_ns / 1e9
    tol = 2e-3 if suffix == ".trc" else 2e-4  # TRC keeps 0.1 ms steps
    if suffix != ".asc":  # ASC stores time relative to its start line (the reader's origin)
        assert back[0].timestamp == pytest.approx(t0, abs=tol)
    for k, msg in enumerate(back):  # spacing from the recording's host clock
        assert msg.timestamp - back[0].timestamp == pytest.approx(k * SPACING_S, abs=tol)
    if suffix in (".asc", ".blf", ".log"):  # formats that carry the direction
        assert [m.is_rx for m in back] == [d is Direction.RX for *_, d in FRAMES * 5]
    assert [p.name for p in tmp_path.iterdir() if "partial" in p.name] == []


def test_export_unknown_format_is_one_line_and_writes_nothing(recorded: Path, tmp_path, capsys):
    out = tmp_path / "out.xyz"
    assert main(["replay", str(recorded), "--export", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown CAN log format '.xyz'" in err[0]
    for fmt in (".blf", ".asc", ".trc", ".csv", ".log"):
        assert fmt in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]
    existing = tmp_path / "x.asc"
    existing.write_text("keep")
    assert main(["replay", str(recorded), "--export", str(existing)]) == 2
    assert existing.read_text() == "keep"


def test_python_can_log_reader_opens_mcap(recorded: Path) -> None:
    back = list(can.LogReader(recorded))  # through the can.io.message_reader entry point
    assert [_key(m) for m in back] == [_key(can.Message(arbitration_id=i, data=d,
                                                        is_extended_id=e))
                                       for i, d, e, _ in FRAMES * 5]


def test_can_player_to_can_logger_across_processes(recorded: Path, tmp_path: Path) -> None:
    """``python -m can.logger -f out.mcap`` hears ``python -m can.player run.mcap`` on the
    interface-local udp_multicast group: the .mcap plugin on both sides."""
    bus = ["-i", "udp_multicast", "-c", GROUP, "--bus-kwargs", f"port={PORT}"]
    out = tmp_path / "heard.mcap"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    logger = subprocess.Popen([sys.executable, "-m", "can.logger", *bus, "-f", str(out)],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
    try:
        deadline = time.monotonic() + 20.0
        while not out.exists() and time.monotonic() < deadline:  # recording opened: listening
            time.sleep(0.05)
        assert out.exists(), "can.logger did not start"
        time.sleep(0.5)
        # options after the nargs="+" --bus-kwargs end it before the file name
        subprocess.run([sys.executable, "-m", "can.player", *bus, "-g", "0.0001", str(recorded)],
                       check=True, capture_output=True, timeout=60, env=env)
        time.sleep(0.5)
    finally:
        logger.send_signal(signal.SIGINT)
        logger.wait(timeout=20)
    heard = read_recording(out)
    assert not heard.salvaged and heard.metadata["dockctl"]["verb"] == "can-logger"
    assert [(f.arbitration_id, f.is_extended_id, f.data) for f in heard.can_frames] == [
        (i, e, d) for i, d, e, _ in FRAMES * 5]
