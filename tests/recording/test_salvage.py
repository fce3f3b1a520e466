"""Truncated and killed recordings: everything but the open chunk is salvaged."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dockctl.host.errors import InputError
from dockctl.host.recording import read_recording

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def small_chunks(synthetic) -> Path:
    # 2 KiB chunks: a 2 s run spreads over many chunks, so truncation keeps most of it
    return synthetic("full.mcap", duration_s=2.0, chunk_size_bytes=2048)


def _truncated(src: Path, dst: Path, size: int) -> Path:
    dst.write_bytes(src.read_bytes()[:size])
    return dst


def test_truncated_at_several_offsets_keeps_a_prefix(small_chunks: Path, tmp_path: Path) -> None:
    full = read_recording(small_chunks)
    assert not full.salvaged
    size = small_chunks.stat().st_size
    previous = -1
    for fraction in (0.02, 0.1, 0.33, 0.5, 0.75, 0.9, 0.99):
        cut = int(size * fraction)
        rec = read_recording(_truncated(small_chunks, tmp_path / f"cut{fraction}.mcap", cut))
        assert rec.salvaged, fraction
        assert rec.salvage_reason and rec.bytes_read <= cut
        assert rec.metadata["dockctl"]["verb"] == "dock"  # metadata is written first
        n = len(rec.setpoints)
        assert np.array_equal(rec.setpoints.motion_time_s, full.setpoints.motion_time_s[:n])
        assert np.array_equal(rec.feedback.positions, full.feedback.positions[: len(rec.feedback)])
        assert rec.messages_read >= previous
        previous = rec.messages_read
        if fraction >= 0.5:  # compressed chunks are not uniform in size: a loose bound
            assert rec.messages_read >= 0.35 * full.messages_read, fraction
        if fraction <= 0.5:
            assert rec.messages_read < full.messages_read, fraction


def test_missing_only_the_summary_loses_nothing(small_chunks: Path, tmp_path: Path) -> None:
    full = read_recording(small_chunks)
    data = small_chunks.read_bytes()
    # the DataEnd record (opcode 0x0F, length 4, CRC 0) closes the data section; cut before it
    end_of_data = data.rfind(b"\x0f\x04\x00\x00\x00\x00\x00\x00\x00")
    assert end_of_data > 0
    rec = read_recording(_truncated(small_chunks, tmp_path / "nodataend.mcap", end_of_data))
    assert rec.salvaged and rec.messages_read == full.messages_read
    assert rec.salvage_reason.startswith("no footer")


def _middle_of_a_chunk(path: Path) -> int:
    """A byte in the middle of the middle chunk (not in a message index, which has no CRC)."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    spans = []
    with open(path, "rb") as f:
        start = f.tell()
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                spans.append((start, f.tell()))
            start = f.tell()
    a, b = spans[len(spans) // 2]
    return (a + b) // 2


def test_a_damaged_chunk_stops_reading_there(small_chunks: Path, tmp_path: Path) -> None:
    full = read_recording(small_chunks)
    data = bytearray(small_chunks.read_bytes())
    data[_middle_of_a_chunk(small_chunks)] ^= 0xFF  # inside a chunk's CRC-checked records
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    rec = read_recording(damaged)
    assert rec.salvaged and 0 < rec.messages_read < full.messages_read
    n = len(rec.setpoints)
    assert np.array_equal(rec.setpoints.positions, full.setpoints.positions[:n])


@pytest.mark.parametrize("content", [b"", b"\x89MC", b"not an mcap file at all\n" * 10])
def test_not_an_mcap_is_one_line_input_error(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        read_recording(path)
    assert "\n" not in str(info.value) and "MCAP" in str(info.value)


def test_missing_file_is_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="No such file"):
        read_recording(tmp_path / "nope.mcap")
    with pytest.raises(InputError):
        read_recording(tmp_path)  # a directory


_WRITER = """
import sys, time
from dockctl.host.recording import EventKind, RecordingMetadata, open_recording
rec = open_recording(sys.argv[1], RecordingMetadata(verb="dock", config={"x": 1}))
rec.event(EventKind.MOTION, "motion started")
k = 0
print("ready", flush=True)
while True:
    t = time.monotonic()
    rec.setpoint(k * 0.004, t, [float(k)] * 8)
    rec.feedback(k * 0.004, t, [float(k)] * 8, [0x1237] * 8)
    k += 1
    time.sleep(0.002)
"""


def test_sigkill_while_writing_loses_at_most_the_last_second(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(path)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        time.sleep(2.5)
        killed_at_s = time.monotonic()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    rec = read_recording(path)
    assert rec.salvaged
    assert rec.events[0].reason == "motion started" and rec.config == {"x": 1}
    n = len(rec.setpoints)
    assert n > 100
    assert np.array_equal(rec.setpoints.positions[:, 0], np.arange(n))  # a gap-free prefix
    lost_s = killed_at_s - rec.setpoints.host_time_s[-1]
    assert 0.0 <= lost_s <= 1.0, f"lost the last {lost_s:.3f} s"
    assert len(rec.feedback) in (n - 1, n, n + 1)


@pytest.mark.parametrize("layout", ["uncompressed", "lz4", "unchunked"])
def test_files_from_other_mcap_writers_are_read(tmp_path: Path, layout: str) -> None:
    import json

    from mcap.writer import CompressionType, Writer

    from dockctl.host.recording.channels import SETPOINT_SCHEMA

    path = tmp_path / f"{layout}.mcap"
    compression = {"lz4": CompressionType.LZ4}.get(layout, CompressionType.NONE)
    with open(path, "wb") as f:
        w = Writer(f, compression=compression, use_chunking=layout != "unchunked", chunk_size=512)
        w.start()
        sid = w.register_schema(
            "dockctl.JointSetpoint", "jsonschema", json.dumps(SETPOINT_SCHEMA).encode()
        )
        cid = w.register_channel("/joints/setpoint", "json", sid)
        fields = ["J1_mm", "J2_mm", "J3_mm", "J4_deg", "J5_mm", "J6_mm", "J7_mm", "J8_deg"]
        for k in range(50):
            body = {"motion_time_s": k * 0.01, "host_time_s": k * 0.01, **dict.fromkeys(fields, k)}
            w.add_message(cid, 1_000 + k, json.dumps(body).encode(), 1_000 + k)
        w.finish()
    rec = read_recording(path)
    assert not rec.salvaged and len(rec.setpoints) == 50
    assert np.array_equal(rec.setpoints.positions[:, 3], np.arange(50))
    assert rec.start_time_ns == 1_000 and rec.end_time_ns == 1_049
