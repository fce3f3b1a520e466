"""NullRecorder mirrors Recorder's public API; /scene and /stream/health outside streams."""

from __future__ import annotations

import inspect
from pathlib import Path

from fox_decode import read_all

from dockctl.host.recording import EventKind, NullRecorder, Recorder, RecordingMetadata
from dockctl.host.recording import open_recording


def _public(cls) -> dict[str, inspect.Signature]:
    return {n: inspect.signature(f) for n, f in inspect.getmembers(cls, inspect.isfunction)
            if not n.startswith("_")}


def test_null_recorder_has_every_public_method_with_the_same_signature() -> None:
    ours, null = _public(Recorder), _public(NullRecorder)
    assert set(ours) <= set(null)
    for name, sig in ours.items():
        assert list(sig.parameters) == list(null[name].parameters), name


def test_null_recorder_accepts_every_call() -> None:
    with NullRecorder() as rec:
        rec.plan({"a": 1})
        rec.setpoint(0.0, 0.0, [0.0] * 8)
        rec.feedback(0.0, 0.0, [0.0] * 8, [0] * 8)
        rec.pose(0.0, [0.0] * 6, 0.0)
        rec.event(EventKind.INFO, "x", latency_ms=1.0)
        rec.scene([0.0] * 6, [(0, 0, 0), (1, 0, 0)])
        rec.stream_health(0.0, 0.0, 0.0, 0.0, 0, 0)
        rec.flush()
    assert rec.close().messages == 0


def test_scene_any_time_and_health_channel(tmp_path: Path) -> None:
    path = tmp_path / "home.mcap"
    with open_recording(path, RecordingMetadata(verb="home")) as rec:
        rec.event(EventKind.HOMING, "homing J3, J7")
        for k in range(3):  # while homing: no stream, no setpoints
            rec.scene([478.0, 143.0, 1215.0 + k, 0, 0, 0], [(-672, 143, 1215), (1628, 143, 1215)])
        rec.stream_health(5.0, 0.1, 0.002, 0.3, 100, 25)
    bodies = read_all(path)
    assert [t for t, _, _ in bodies].count("/scene") == 3
    assert [t for t, _, _ in bodies].count("/tf") == 3
    (health,) = [b for t, _, b in bodies if t == "/stream/health"]
    assert health == {"host_time_s": 5.0, "motion_time_s": 0.1, "receive_backlog_s": 0.002,
                      "stream_margin_s": 0.3, "sent_slot": 100, "drive_slot": 25}
