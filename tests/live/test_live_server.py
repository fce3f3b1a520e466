"""The live view: foxglove-sdk's WebSocket server mirrors the recording to a real client
(python ``websockets``, subprotocol ``foxglove.sdk.v1``); a stalled viewer never delays the
caller; a port in use is one line and exit 4."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
from pathlib import Path

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

import dockctl.host.cli
from dockctl.host.cli import main
from dockctl.host.errors import BusError
from dockctl.host.recording import EventKind, RecordingMetadata, read_recording
from dockctl.host.recording.live import open_live_recording, parse_live

SUBPROTOCOL = "foxglove.sdk.v1"


@pytest.fixture(autouse=True)
def _replay_only(monkeypatch) -> None:
    monkeypatch.setattr(dockctl.host.cli, "COMMAND_MODULES", ("dockctl.host.cli.replay",))
    monkeypatch.setattr(dockctl.host.cli, "entry_points", lambda group: [])


class Viewer:
    """A minimal Foxglove WebSocket client: serverInfo, advertise, subscribe, messageData."""

    def __init__(self, port: int) -> None:
        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=10,
                          close_timeout=1)
        self.server_info: dict | None = None
        self.channels: dict[str, dict] = {}
        self.received: dict[int, list[bytes]] = {}
        self._subs: dict[int, str] = {}

    def pump(self, until, timeout_s: float = 10.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not until() and time.monotonic() < deadline:
            try:
                frame = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except ConnectionClosed:  # the server is done (replay --live ends)
                return
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "serverInfo":
                    self.server_info = op
                elif op["op"] == "advertise":
                    self.channels.update({c["topic"]: c for c in op["channels"]})
            elif frame[0] == 0x01:  # messageData: op, subscription id u32, log time u64, data
                sub_id, _log_ns = struct.unpack_from("<IQ", frame, 1)
                self.received.setdefault(sub_id, []).append(frame[13:])

    def subscribe(self, *topics: str) -> dict[str, int]:
        subs = []
        for topic in topics:
            sub_id = len(self._subs) + 1
            self._subs[sub_id] = topic
            subs.append({"id": sub_id, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        return {t: i for i, t in self._subs.items()}

    def close(self) -> None:
        self.ws.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_client_gets_server_info_channels_and_live_messages(tmp_path: Path) -> None:
    rec = open_live_recording(tmp_path / "live.mcap", RecordingMetadata(verb="dock"),
                              f"127.0.0.1:{_free_port()}")
    server = rec._sinks[0]
    assert server.host == "127.0.0.1"
    viewer = Viewer(server.port)
    try:
        viewer.pump(lambda: viewer.server_info and "/joints/setpoint" in viewer.channels)
        assert viewer.server_info["name"] == "dockctl"
        assert {"/joints/setpoint", "/joints/feedback", "/events", "/log", "/scene", "/tf",
                "/joints/setpoint/states"} <= set(viewer.channels)
        assert viewer.channels["/log"]["schemaName"] == "foxglove.Log"
        assert viewer.channels["/joints/setpoint"]["encoding"] == "json"
        ids = viewer.subscribe("/joints/setpoint", "/log")
        time.sleep(0.3)  # the subscription reaches the server
        rec.plan({"duration_s": 1.0})  # a channel opened later is advertised too
        for k in range(50):
            rec.setpoint(k * 0.004, 10.0 + k * 0.004, [float(k)] * 8)
        rec.event(EventKind.ESTOP, "operator e-stop")
        viewer.pump(lambda: len(viewer.received.get(ids["/joints/setpoint"], [])) >= 50
                    and ids["/log"] in viewer.received and "/plan" in viewer.channels)
        got = [json.loads(m) for m in viewer.received[ids["/joints/setpoint"]]]
        assert [m["J1_mm"] for m in got] == [float(k) for k in range(50)]
        assert b"operator e-stop" in viewer.received[ids["/log"]][0]
        assert "/plan" in viewer.channels
    finally:
        viewer.close()
        rec.close()
    assert len(read_recording(tmp_path / "live.mcap").setpoints) == 50  # recorded as usual


def test_a_stalled_viewer_never_delays_the_caller(tmp_path: Path) -> None:
    """A client that subscribes to everything and then reads nothing: the recorder's calls
    cost the same as with no viewer (the server queues at most its backlog, then drops)."""

    def write(rec, n: int = 6000) -> float:
        worst = 0.0
        for k in range(n):
            t = time.perf_counter()
            rec.setpoint(k * 0.004, k * 0.004, [float(k)] * 8)
            rec.feedback(k * 0.004, k * 0.004, [float(k)] * 8, [0x1237] * 8)
            worst = max(worst, time.perf_counter() - t)
        return worst

    alone = open_live_recording(tmp_path / "a.mcap", RecordingMetadata(verb="dock"), None)
    t0 = time.perf_counter()
    base_worst_s = write(alone)
    base_s = time.perf_counter() - t0
    alone.close()
    rec = open_live_recording(tmp_path / "b.mcap", RecordingMetadata(verb="dock"),
                              f"127.0.0.1:{_free_port()}")
    viewer = Viewer(rec._sinks[0].port)
    try:
        viewer.pump(lambda: "/joints/feedback/states" in viewer.channels)
        viewer.subscribe(*viewer.channels)
        time.sleep(0.3)
        t0 = time.perf_counter()
        worst_s = write(rec)  # the viewer never reads again
        stalled_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        rec.close()
        close_s = time.perf_counter() - t0
    finally:
        rec.close()
        viewer.close()
    assert close_s < 5.0, f"closing with a stalled viewer took {close_s:.1f} s"
    # the worst single call: no worse than a chunk flush under this machine's load without one
    assert worst_s < 3.0 * base_worst_s + 0.1, (worst_s, base_worst_s)
    assert stalled_s < 3.0 * base_s + 0.5, (stalled_s, base_s)


def test_port_in_use_is_a_bus_error(tmp_path: Path) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(BusError) as info:
            open_live_recording(tmp_path / "x.mcap", RecordingMetadata(verb="dock"),
                                f"127.0.0.1:{port}")
        assert info.value.exit_code == 4 and "cannot listen" in str(info.value)
    assert not (tmp_path / "x.mcap").exists()  # the server starts before the file


def test_parse_live_defaults_to_loopback() -> None:
    assert parse_live("127.0.0.1:8765") == ("127.0.0.1", 8765)
    assert parse_live(":9000") == ("127.0.0.1", 9000)
    assert parse_live("9000") == ("127.0.0.1", 9000)
    assert parse_live("[::1]:9001") == ("::1", 9001)


def _write_demo(path: Path, n: int = 100) -> None:
    from dockctl.host.recording import open_recording

    with open_recording(path, RecordingMetadata(verb="dock")) as rec:
        for k in range(n):
            rec.setpoint(k * 0.004, k * 0.004, [float(k)] * 8)
        rec.event(EventKind.MOTION, "motion finished")


def test_replay_live_serves_the_file_to_a_viewer(tmp_path: Path, capsys) -> None:
    path = tmp_path / "run.mcap"
    _write_demo(path)
    port = _free_port()
    codes: list[int] = []
    th = threading.Thread(target=lambda: codes.append(main(
        ["replay", str(path), "--live", f"127.0.0.1:{port}", "--rate", "4", "--json"])))
    th.start()
    viewer = None
    try:
        deadline = time.monotonic() + 10
        while viewer is None and time.monotonic() < deadline:
            try:
                viewer = Viewer(port)
            except OSError:
                time.sleep(0.1)
        assert viewer is not None
        viewer.pump(lambda: "/events" in viewer.channels)
        ids = viewer.subscribe("/joints/setpoint", "/events")
        viewer.pump(lambda: ids["/events"] in viewer.received)
        assert len(viewer.received[ids["/joints/setpoint"]]) == 100
    finally:
        th.join(timeout=30)
        if viewer is not None:
            viewer.close()
    assert codes == [0]
    out = json.loads(capsys.readouterr().out)
    assert out["live"]["viewer"] and out["live"]["messages_sent"] >= 101


def test_replay_live_on_a_busy_port_is_one_line_exit_4(tmp_path: Path, capsys) -> None:
    path = tmp_path / "run.mcap"
    _write_demo(path, 5)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        code = main(["replay", str(path), "--live", f"127.0.0.1:{busy.getsockname()[1]}"])
    assert code == 4
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot listen" in err[0]
