"""Bus time: when frames arrived, as the frames themselves say.

python-can stamps every received :class:`can.Message` with the time it arrived (the kernel's
receive time for SocketCAN and udp_multicast, the send time on the in-process ``virtual``
interface), on the wall clock (``time.time()``). A Python receive thread that falls behind
handles a frame late, but the frame's timestamp still says when it came. Every watchdog and
latency in the host is measured on these stamps (docs/architecture.md, "Time bases"):

* **bus time** (``newest_frame_s``): the newest frame timestamp handled so far; a drive's
  heartbeat age is ``newest_frame_s - its last heartbeat stamp``, so a backlog that delays every
  frame alike delays no verdict;
* **receive backlog**: ``wall time when handled - frame timestamp``, measured on every frame;
  the host stops with that reason when it grows too large, before the drives run dry;
* **silence**: no frame handled at all for a while, told apart from a backlog by whether the
  receive thread is still handling (old) frames.

All times here are wall-clock seconds (``time.time()``), the time base of frame timestamps.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass

#: A receive thread that handled a frame this recently is busy, not starved of frames.
BUSY_WINDOW_S = 0.05
#: Backlog samples kept for the percentiles (about 10 s of feedback at 8 x 100 Hz).
BACKLOG_SAMPLES = 8192


def wall_time_s() -> float:
    """Now, on the time base of frame timestamps."""
    return time.time()


@dataclass(frozen=True)
class BacklogStats:
    """Receive backlog over the frames handled so far, s."""

    frames: int
    p50_s: float
    p99_s: float
    max_s: float


class BusClock:
    """Bus time and the receive backlog, fed by the receive thread with every frame.

    Thread-safe: the receive thread calls :meth:`on_frame`; any thread reads.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.newest_frame_s = math.nan
        self.last_handled_s = math.nan
        self.last_backlog_s = 0.0
        self.max_backlog_s = 0.0
        self.frames = 0
        self._samples: deque[float] = deque(maxlen=BACKLOG_SAMPLES)
        self._mono_minus_wall_s = time.monotonic() - time.time()

    def host_time_s(self, frame_s: float) -> float:
        """A frame timestamp on the host's monotonic clock (the recording's ``host_time_s``)."""
        return frame_s + self._mono_minus_wall_s

    def frame_time_s(self, host_time_s: float) -> float:
        """The inverse of :meth:`host_time_s`."""
        return host_time_s - self._mono_minus_wall_s

    def on_frame(self, frame_s: float, handled_s: float | None = None) -> float:
        """Note one received frame; returns its timestamp (the handling time if it had none)."""
        handled_s = wall_time_s() if handled_s is None else handled_s
        if not frame_s or not math.isfinite(frame_s):
            frame_s = handled_s  # an interface that does not stamp: the best we know
        backlog = max(0.0, handled_s - frame_s)
        with self._lock:
            if not frame_s <= self.newest_frame_s:  # also when newest is still NaN
                self.newest_frame_s = frame_s
            self.last_handled_s = handled_s
            self.last_backlog_s = backlog
            self.max_backlog_s = max(self.max_backlog_s, backlog)
            self.frames += 1
            self._samples.append(backlog)
        return frame_s

    def age_s(self, frame_s: float | None) -> float:
        """How old a frame is in bus time (inf for a frame never received)."""
        if frame_s is None or math.isnan(self.newest_frame_s):
            return math.inf
        return max(0.0, self.newest_frame_s - frame_s)

    def silence_s(self, now_s: float | None = None) -> float:
        """Wall time since the newest frame was stamped (the bus or the host stood still)."""
        now_s = wall_time_s() if now_s is None else now_s
        if math.isnan(self.newest_frame_s):
            return math.inf
        return max(0.0, now_s - self.newest_frame_s)

    def busy(self, now_s: float | None = None) -> bool:
        """Whether the receive thread handled a frame within :data:`BUSY_WINDOW_S`."""
        now_s = wall_time_s() if now_s is None else now_s
        return not math.isnan(self.last_handled_s) and now_s - self.last_handled_s <= BUSY_WINDOW_S

    def backlog_s(self, now_s: float | None = None) -> float:
        """The current receive backlog: how far behind the bus the receive thread is.

        While frames are being handled it is the last frame's lag; if the receive thread has
        handled nothing recently, the lag grows with the silence only if the thread is stuck
        (it cannot be told from a silent bus, so the silence is not counted here).
        """
        return self.last_backlog_s if self.busy(now_s) else 0.0

    def stats(self) -> BacklogStats:
        with self._lock:
            samples = sorted(self._samples)
        if not samples:
            return BacklogStats(0, 0.0, 0.0, 0.0)
        n = len(samples)
        return BacklogStats(self.frames, samples[n // 2], samples[min(n - 1, int(0.99 * n))],
                            self.max_backlog_s)
