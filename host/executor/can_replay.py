"""``dockctl replay FILE --can``: the recorded tx frames sent onto a bus again, like
``can.player``, with their original timing scaled by the rate (host time of the recording)."""

from __future__ import annotations

import time
from typing import Any

import can
from dockctl.host.errors import BusError, InputError
from dockctl.host.recording import Direction, Recording
from dockctl.host.recording.analysis import window_mask
from dockctl.host.transport.bus import BusConfig, open_bus


def _open_bus(config: BusConfig) -> can.BusABC:
    """Open the bus named on the command line (or python-can's configuration).

    Raises:
        InputError: no bus named (--can replays onto a real or shared bus).
        BusError: the bus cannot be opened.
    """
    if config.embedded:
        raise InputError("--can needs a bus: --interface/--channel (or python-can's "
                         "configuration)")
    return open_bus(config)


def replay_can(rec: Recording, config: BusConfig, rate: float, start_s: float | None,
               end_s: float | None) -> dict[str, Any]:
    """Send the recorded tx frames in the window with their timing scaled by ``rate``.

    Returns:
        ``{"frames_sent": n, "duration_s": wall time}``.

    Raises:
        BusError: the bus cannot be opened or a send fails.
    """
    frames = [f for f in rec.can_frames if f.direction is Direction.TX]
    if start_s is not None or end_s is not None:
        import numpy as np

        times = np.array([f.log_time_ns for f in frames], dtype=np.int64)
        mask = window_mask(times, rec, start_s, end_s)
        frames = [f for f, keep in zip(frames, mask, strict=True) if keep]
    bus = _open_bus(config)
    sent = 0
    t_start = time.perf_counter()
    try:
        if frames:
            h0 = frames[0].host_time_s
            for frame in frames:
                due = t_start + (frame.host_time_s - h0) / rate
                delay = due - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                bus.send(frame.to_message())
                sent += 1
    except can.CanError as err:
        raise BusError(f"sending frame {sent + 1} of {len(frames)} failed: {err}") from err
    finally:
        bus.shutdown()
    return {"frames_sent": sent, "duration_s": time.perf_counter() - t_start, "rate": rate}
