"""Benchmark the recording path of one second of docking: bytes, CPU, and the cost of the
Foxglove-native channels and of ``--live`` with one viewer.

Run: ``.venv/bin/python benchmarks/bench_dock_recording.py [--seconds S]`` (note ``uptime``).
One dock second as the executor writes it while streaming at 250 Hz: 250 setpoints, 250
feedbacks, 8 RPDO2 tx + 8 TPDO1 rx frames per cycle, SYNC and heartbeats, pose and scene at
10 Hz, stream health at 10 Hz, one event. Runs unpaced and reports CPU seconds of this process
per dock second (the Rust threads of the live server included) and file bytes per dock second:

- ``flat``: only the flat ``dockctl.*`` channels (the foxglove-sdk messages neither encoded nor
  written: what the recorder cost before them; the scene then as protobuf too);
- ``full``: every channel, as recorded now;
- ``full + live``: with the live server and one WebSocket viewer in a child process
  subscribed to every channel.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import can

from dockctl.host.recording import EventKind, RecordingMetadata, native
from dockctl.host.recording import channels as ch
from dockctl.host.recording import writer as writer_module
from dockctl.host.recording.channels import Direction
from dockctl.host.recording.live import open_live_recording

POS = [1.25, -3.5, 12.0, 0.5, 1.25, -3.5, 12.0, 0.5]
TX = [can.Message(arbitration_id=0x300 + n, data=bytes(8), is_extended_id=False)
      for n in range(1, 9)]
RX = [can.Message(arbitration_id=0x180 + n, data=bytes(8), is_extended_id=False)
      for n in range(1, 9)]
SYNC = can.Message(arbitration_id=0x80, data=b"", is_extended_id=False)
HB = can.Message(arbitration_id=0x77F, data=b"\x05", is_extended_id=False)
SUPPORTS = [(-672.0, 143.0, 1215.0), (1628.0, 143.0, 1215.0)]

VIEWER = r'''
import json, sys, time
from websockets.sync.client import connect
ws = connect(sys.argv[1], subprotocols=["foxglove.sdk.v1"], open_timeout=10)
channels = {}
deadline = time.monotonic() + 5
while time.monotonic() < deadline and len(channels) < int(sys.argv[2]):
    try:
        frame = ws.recv(timeout=0.2)
    except TimeoutError:
        continue
    if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
        channels.update({c["topic"]: c["id"] for c in json.loads(frame)["channels"]})
ws.send(json.dumps({"op": "subscribe", "subscriptions": [
    {"id": i + 1, "channelId": cid} for i, cid in enumerate(channels.values())]}))
print("subscribed", len(channels), flush=True)
n = 0
while True:
    try:
        ws.recv(timeout=30)
        n += 1
    except Exception:
        break
'''


def _dock_second(rec, second: int) -> None:
    for k in range(250):
        i = second * 250 + k
        m = i * 0.004
        rec.setpoint(m, m + 0.3, POS)
        for msg in TX:
            rec.can_frame(msg, Direction.TX, m)
        for msg in RX:
            rec.can_frame(msg, Direction.RX, m)
        rec.feedback(m, m, POS, [0x1237] * 8)
        if k % 25 == 0:
            rec.can_frame(SYNC, Direction.TX, m)
            rec.pose(m, [478.0, 143.0, 1215.0, 0.1, 0.2, 0.3], 0.01)
            rec.scene([478.0, 143.0, 1215.0, 0.1, 0.2, 0.3], SUPPORTS, [480.0, 144, 1216, 0, 0, 0])
            rec.stream_health(m, m, 0.001, 0.3, i + 75, i)
        if k % 12 == 0:
            rec.can_frame(HB, Direction.TX, m)
    rec.event(EventKind.INFO, "one dock second", latency_ms=1.0)


@contextlib.contextmanager
def _flat_only():
    """The foxglove-sdk messages neither encoded nor written."""
    fox = {t for t, s in ch.channel_schemas().items() if s.message_encoding == "protobuf"}
    saved = (writer_module.Recorder._write, native.joint_states, native.log_message,
             writer_module.frame_transforms)
    original_write = saved[0]

    def write(self, channel_id, data, **kw):
        if self._topic_of[channel_id] in fox - {ch.TOPIC_SCENE}:
            return
        original_write(self, channel_id, data, **kw)

    class _Null:
        def encode(self) -> bytes:
            return b""

    writer_module.Recorder._write = write
    native.joint_states = lambda *a: b""
    native.log_message = lambda *a: b""
    writer_module.frame_transforms = lambda *a: _Null()
    try:
        yield
    finally:
        (writer_module.Recorder._write, native.joint_states, native.log_message,
         writer_module.frame_transforms) = saved


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run(directory: Path, name: str, seconds: int, live: bool) -> dict[str, float]:
    path = directory / f"{name}.mcap"
    spec = f"127.0.0.1:{_free_port()}" if live else None
    rec = open_live_recording(path, RecordingMetadata(verb="dock"), spec)
    viewer = None
    if live:
        url = rec._sinks[0].url
        viewer = subprocess.Popen([sys.executable, "-c", VIEWER, url, str(len(rec._specs))],
                                  stdout=subprocess.PIPE, text=True)
        assert viewer.stdout is not None and viewer.stdout.readline().startswith("subscribed")
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for s in range(seconds):
        _dock_second(rec, s)
    rec.close()
    cpu_s, wall_s = time.process_time() - cpu0, time.perf_counter() - wall0
    if viewer is not None:
        viewer.terminate()
        viewer.wait(timeout=10)
    return {"cpu_s_per_dock_s": cpu_s / seconds, "wall_s_per_dock_s": wall_s / seconds,
            "bytes_per_dock_s": path.stat().st_size / seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=int, default=20, help="dock seconds per run")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        with _flat_only():
            results["flat"] = run(d, "flat", args.seconds, live=False)
        results["full"] = run(d, "full", args.seconds, live=False)
        results["full + live"] = run(d, "live", args.seconds, live=True)
    for name, r in results.items():
        print(f"{name:<12} CPU {1e3 * r['cpu_s_per_dock_s']:7.1f} ms per dock s  "
              f"wall {1e3 * r['wall_s_per_dock_s']:7.1f} ms  "
              f"{r['bytes_per_dock_s'] / 1e3:7.1f} kB per dock s")
    print(json.dumps(results))
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
