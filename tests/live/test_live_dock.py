"""``dockctl dock --live``: a real WebSocket client watches an embedded dock in another process
(serverInfo, the channel advertisements and live messages while it moves)."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

from test_live_server import Viewer, _free_port

from dockctl.host.recording import read_recording

DRIVES = Path(__file__).resolve().parents[1] / "executor" / "drives-near-zero.yaml"


def _connect(port: int, timeout_s: float) -> Viewer:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                pass
            return Viewer(port)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def test_a_viewer_sees_an_embedded_dock_live(tmp_path: Path) -> None:
    port = _free_port()
    rec = tmp_path / "dock.mcap"
    dock = subprocess.Popen(
        [sys.executable, "-m", "dockctl.host", "dock", "--goal", "479,143.5,1215.5,0,0.05,0.2",
         "--select", "fastest", "--population", "16", "--iterations", "8",
         "--drive-config", str(DRIVES), "--record", str(rec), "--live", f"127.0.0.1:{port}",
         "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        viewer = _connect(port, 60.0)
        viewer.pump(lambda: viewer.server_info is not None and "/joints/feedback" in
                    viewer.channels, 30.0)
        assert viewer.server_info is not None and viewer.server_info["name"]
        assert {"/joints/feedback", "/events", "/scene"} <= set(viewer.channels)
        subs = viewer.subscribe("/joints/feedback", "/events")
        viewer.pump(lambda: len(viewer.received.get(subs["/joints/feedback"], [])) > 20, 90.0)
        live = len(viewer.received.get(subs["/joints/feedback"], []))
        viewer.close()
        out, err = dock.communicate(timeout=180)
    finally:
        if dock.poll() is None:
            dock.kill()
            dock.wait()
    assert dock.returncode == 0, err
    assert live > 20, f"only {live} live feedback messages"
    assert "final pose verified" in [e.reason for e in read_recording(rec).events]
