"""Recordings in dockctl's own layout with crafted setpoints (as a hand-edited or foreign tool's
file would be), for the tests of ``replay --execute``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dockctl.host.recording import EventKind, RecordingMetadata, open_recording

PERIOD_S = 0.01
START_NS = 1_797_000_000_000_000_000  # UTC log time of the first message


def quintic_x(distance_mm: float, duration_s: float, start=None) -> np.ndarray:
    """(N, 8) setpoints: J1 and J5 (the segment's x) from ``start`` by ``distance_mm``,
    rest to rest on a quintic (peak speed 1.875 · distance / duration)."""
    start = np.zeros(8) if start is None else np.asarray(start, dtype=float)
    n = round(duration_s / PERIOD_S)
    s = np.linspace(0.0, 1.0, n + 1)
    s = s ** 3 * (10 - 15 * s + 6 * s ** 2)
    q = np.tile(start, (n + 1, 1))
    q[:, 0] += distance_mm * s
    q[:, 4] += distance_mm * s
    return q


class _LogClock:
    """Log time that follows motion time (as a recorder running in real time would)."""

    def __init__(self) -> None:
        self.now_ns = START_NS

    def __call__(self) -> int:
        return self.now_ns


def write_setpoints(path: Path, setpoints: np.ndarray, verb: str = "dock") -> Path:
    """A closed recording whose one stream is ``setpoints`` (motion time k · 10 ms)."""
    clock = _LogClock()
    meta = RecordingMetadata(verb=verb, command_line=("dockctl", verb))
    with open_recording(path, meta, log_clock_ns=clock) as rec:
        rec.event(EventKind.MOTION, "stream start", slots=len(setpoints), period_s=PERIOD_S)
        for k, row in enumerate(setpoints):
            clock.now_ns = START_NS + round(k * PERIOD_S * 1e9)
            rec.setpoint(k * PERIOD_S, 1000.0 + k * PERIOD_S, row.tolist())
        rec.event(EventKind.MOTION, "stream done")
    return path


def truncate(path: Path, keep: float = 0.6) -> Path:
    """The file cut after ``keep`` of its bytes (a writer that died mid-recording)."""
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    return path
