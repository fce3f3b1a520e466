"""One bus, one thread, one timer: the loop that hosts all drives of a process.

The loop owns the python-can bus. It waits for a frame or the next wake-up (whichever comes
first), hands every received frame to the drives that listen to its COB-ID, and runs every drive
tick that is due. The drive clock is simulated from the host's monotonic clock but advanced in
whole ticks (``tick_hz``), so motion depends only on the frames and the tick count, not on how
late the thread woke: a late wake-up runs the ticks it missed back to back. Frames that arrived
while the thread was away are handled first, and ``pending_ticks`` tells the drives how many
ticks are due but not yet run, so they stamp a frame with the tick it arrived by (a starved
thread must not turn a heartbeat or a setpoint that came in time into a loss or an underrun).

Frames the process sent itself come back on ``udp_multicast``; the loop drops every received
frame whose COB-ID one of its drives transmits on (drives never listen to such IDs).

A frame of the wrong length is counted by the drive it was meant for and dropped. If the loop
thread nevertheless dies (a bug), it records the exception in ``crashed`` and sets
``crash_event``: the process hosting it must end (``dockctl virtual-axes`` exits 1), and the
embedded backend raises ``DriveLoopCrashed`` from its next call, never a silent bus.

For tests the loop can also run without a thread (``clock="manual"``): ``step(ticks)`` then
processes the pending frames and advances exactly ``ticks`` drive ticks.
"""

from __future__ import annotations

import copy
import heapq
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import can

from dockctl.virtual_axes.errors import DriveLoopCrashed, NotRunningError

logger = logging.getLogger(__name__)

Handler = Callable[[int, bytes, float], None]

#: A wake-up later than this many ticks (5 s at 1 kHz: the process was stopped, not merely
#: starved) resynchronises the clock instead of catching up; shorter stalls are caught up so
#: the drive clock stays with the host's.
MAX_CATCH_UP_TICKS = 5000


class _DriveFrame(can.Message):
    """A frame the drives send: a ``can.Message`` that copies cheaply.

    python-can's ``VirtualBus.send`` deep-copies every message once per receiver, and
    ``Message.__deepcopy__`` copies the ``bytearray`` payload through ``copy._reconstruct``
    (about 20 µs of the 25 µs a frame cost here, measured with benchmarks/bench_tick.py). This
    copy is the same ``can.Message`` field for field, its payload rebuilt from ``bytes``.
    """

    __slots__ = ()

    def __deepcopy__(self, memo: dict | None) -> can.Message:
        return can.Message(
            timestamp=self.timestamp,
            arbitration_id=self.arbitration_id,
            is_extended_id=self.is_extended_id,
            is_remote_frame=self.is_remote_frame,
            is_error_frame=self.is_error_frame,
            channel=None if self.channel is None else copy.deepcopy(self.channel, memo),
            dlc=self.dlc,
            data=bytes(self.data),
            is_fd=self.is_fd,
            is_rx=self.is_rx,
            bitrate_switch=self.bitrate_switch,
            error_state_indicator=self.error_state_indicator,
        )


class Hosted(Protocol):
    """What the loop needs of a drive."""

    node_id: int
    routes_changed: bool
    malformed_frames: int

    def routes(self) -> dict[int, Handler]: ...
    def transmit_ids(self) -> set[int]: ...
    def tick(self, drive_ticks: int) -> None: ...


@dataclass(frozen=True)
class LoopStats:
    """Counters of the drive loop since ``start``.

    Attributes:
        drive_ticks: ticks run.
        wakeups: times the loop ran due ticks.
        frames_received, frames_sent, own_frames_dropped: frame counters.
        frames_malformed: received frames of a wrong length, dropped by the drives.
        send_errors: frames python-can refused to send.
        clock_resyncs: wake-ups so late that the clock jumped instead of catching up.
        lateness_s: lateness of each wake-up's first due tick (last 100 000 wake-ups).
        cpu_s: CPU time used by the loop thread.
        wall_s: wall time since start.
    """

    drive_ticks: int
    wakeups: int
    frames_received: int
    frames_sent: int
    own_frames_dropped: int
    frames_malformed: int
    send_errors: int
    clock_resyncs: int
    lateness_s: tuple[float, ...]
    cpu_s: float
    wall_s: float


class DriveLoop:
    """Runs hosted drives on one python-can bus.

    Args:
        bus: an open python-can bus; the loop owns it from ``start`` on (and shuts it down).
        tick_hz: drive tick rate.
        wake_period_s: period of the timer wake-ups.
        clock: ``"thread"`` (real time, one thread) or ``"manual"`` (``step`` drives time).
    """

    def __init__(
        self, bus: can.BusABC, tick_hz: int, wake_period_s: float, clock: str = "thread"
    ) -> None:
        if clock not in ("thread", "manual"):
            raise ValueError(f"clock={clock!r}: expected 'thread' or 'manual'")
        self.bus = bus
        self.tick_hz = tick_hz
        self.tick_s = 1.0 / tick_hz
        self.wake_ticks = max(1, round(wake_period_s * tick_hz))
        self.clock = clock
        self.drives: list[Hosted] = []
        self._routes: dict[int, tuple[Handler, ...]] = {}
        self._own_ids: frozenset[int] = frozenset()
        self._delayed: list[tuple[float, int, int, bytes]] = []
        self._delay_seq = 0
        self.receive_filter: Callable[[int, bytes], float | None] | None = None
        self.drive_ticks = 0
        #: while frames are dispatched: drive ticks that are due but not yet run (a late
        #: wake-up); drives stamp arrivals with drive_ticks + pending_ticks
        self.pending_ticks = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.RLock()  # drive state: loop thread vs. the Python fault API
        self._frames_received = 0
        self._frames_sent = 0
        self._own_dropped = 0
        self._send_errors = 0
        self._resyncs = 0
        self._wakeups = 0
        self._lateness: list[float] = []
        self._wall_start = 0.0
        self._running = False
        #: the exception that ended the loop thread (None while it runs or after a clean stop)
        self.crashed: BaseException | None = None
        self.crash_event = threading.Event()

    # ------------------------------------------------------------------------ wiring
    def add(self, drive: Hosted) -> None:
        self.drives.append(drive)
        self._rebuild_routes()

    @property
    def lock(self) -> threading.RLock:
        """Hold this to touch drive state from another thread (the fault API does)."""
        return self._lock

    def _rebuild_routes(self) -> None:
        routes: dict[int, list[Handler]] = {}
        own: set[int] = set()
        for drive in self.drives:
            drive.routes_changed = False
            for can_id, handler in drive.routes().items():
                routes.setdefault(can_id, []).append(handler)
            own |= drive.transmit_ids()
        self._routes = {k: tuple(v) for k, v in routes.items()}
        self._own_ids = frozenset(own)

    def send(self, can_id: int, data: bytes) -> None:
        """Put one classical CAN frame on the bus (called by the drives, in the loop)."""
        try:
            self.bus.send(_DriveFrame(arbitration_id=can_id, data=data, is_extended_id=False))
            self._frames_sent += 1
        except (can.CanError, OSError) as err:
            self._send_errors += 1
            logger.warning("send of 0x%03X failed: %s", can_id, err)

    # ------------------------------------------------------------------------ frames
    def _dispatch(self, can_id: int, data: bytes, timestamp: float) -> None:
        handlers = self._routes.get(can_id)
        if handlers is None:
            if can_id in self._own_ids:
                self._own_dropped += 1
            return
        self._frames_received += 1
        for handler in handlers:
            handler(can_id, data, timestamp)
        if any(d.routes_changed for d in self.drives):
            self._rebuild_routes()

    def _accept(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return
        can_id = msg.arbitration_id
        data = bytes(msg.data)
        if self.receive_filter is not None:
            delay_s = self.receive_filter(can_id, data)
            if delay_s is None:
                return  # dropped by fault injection
            if delay_s > 0.0:
                self._delay_seq += 1
                heapq.heappush(
                    self._delayed, (self._now() + delay_s, self._delay_seq, can_id, data)
                )
                return
        self._dispatch(can_id, data, msg.timestamp)

    def _now(self) -> float:
        """Seconds on the clock that delays are measured in: monotonic, or drive time for the
        manual clock (so a delayed frame in a test arrives after that many drive ticks)."""
        if self.clock == "manual":
            return self.drive_ticks * self.tick_s
        return time.monotonic()

    def _release_delayed(self, now: float) -> None:
        while self._delayed and self._delayed[0][0] <= now:
            _, _, can_id, data = heapq.heappop(self._delayed)
            self._dispatch(can_id, data, now)

    def _drain(self) -> None:
        recv = self.bus.recv
        while True:
            msg = recv(0.0)
            if msg is None:
                return
            self._accept(msg)

    # ------------------------------------------------------------------------ ticks
    def _run_ticks(self, count: int) -> None:
        drives = self.drives
        for _ in range(count):
            self.drive_ticks += 1
            ticks = self.drive_ticks
            for drive in drives:
                drive.tick(ticks)
        for drive in drives:
            if drive.routes_changed:
                self._rebuild_routes()
                break

    def step(self, ticks: int = 1) -> None:
        """Manual clock: process pending frames, then advance ``ticks`` drive ticks, one by one
        with the frames that arrive in between."""
        if self.clock != "manual":
            raise RuntimeError("step() is only for clock='manual'")
        with self._lock:
            for _ in range(ticks):
                self._drain()
                self._release_delayed(self._now())
                self._run_ticks(1)
            self._drain()

    # ------------------------------------------------------------------------ thread
    def start(self) -> None:
        """Start the loop thread (``clock='thread'``) or just mark the loop running."""
        self._running = True
        self._wall_start = time.monotonic()
        if self.clock == "manual":
            return
        self._thread = threading.Thread(target=self._run, name="virtual-axes-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread (joined) and shut the bus down. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            if self._thread.is_alive():
                logger.error("drive loop thread did not stop")
            self._thread = None
        if self._running:
            self._running = False
            self.bus.shutdown()

    def _run(self) -> None:
        start = time.monotonic()
        tick_s = self.tick_s
        recv = self.bus.recv
        lateness = self._lateness
        try:
            while not self._stop.is_set():
                with self._lock:
                    now = time.monotonic()
                    behind = int((now - start) / tick_s) - self.drive_ticks
                    if behind > MAX_CATCH_UP_TICKS:
                        self._resyncs += 1
                        logger.warning("drive loop %d ticks behind: clock resynchronised", behind)
                        start += (behind - 1) * tick_s
                        behind = 1
                    # frames that arrived while the thread was away go first, stamped with the
                    # tick they arrived by: a late wake-up must not turn a setpoint or a
                    # heartbeat that came in time into an underrun or a heartbeat loss
                    self.pending_ticks = max(0, behind)
                    self._drain()
                    if self._delayed:
                        self._release_delayed(now)
                    self.pending_ticks = 0
                    if behind > 0:
                        lateness.append(now - (start + (self.drive_ticks + 1) * tick_s))
                        if len(lateness) > 100_000:
                            del lateness[:50_000]
                        self._wakeups += 1
                        self._run_ticks(behind)
                next_wake = start + (self.drive_ticks + self.wake_ticks) * tick_s
                timeout = next_wake - time.monotonic()
                if timeout > 0.0:
                    msg = recv(timeout)
                    if msg is not None:
                        with self._lock:
                            # the thread may have been starved inside recv: stamp by the clock
                            late = int((time.monotonic() - start) / tick_s) - self.drive_ticks
                            self.pending_ticks = max(0, late)
                            self._accept(msg)
                            self._drain()
                            self.pending_ticks = 0
        except Exception as err:  # the loop must not die silently: its owner must end
            self.crashed = err
            logger.critical("drive loop crashed: the drives are silent", exc_info=True)
            self.crash_event.set()

    def check_alive(self) -> None:
        """Raise if the loop thread died.

        Raises:
            DriveLoopCrashed: the loop thread ended with an exception (named in the message).
        """
        err = self.crashed
        if err is not None:
            raise DriveLoopCrashed(
                f"the virtual drive loop crashed ({type(err).__name__}: {err}); "
                "the drives are no longer on the bus"
            ) from err

    def stats(self) -> LoopStats:
        """A snapshot of the loop's counters (CPU time of the loop thread from /proc)."""
        if self._wall_start == 0.0:
            raise NotRunningError("the drive loop was never started")
        return LoopStats(
            drive_ticks=self.drive_ticks,
            wakeups=self._wakeups,
            frames_received=self._frames_received,
            frames_sent=self._frames_sent,
            own_frames_dropped=self._own_dropped,
            frames_malformed=sum(d.malformed_frames for d in self.drives),
            send_errors=self._send_errors,
            clock_resyncs=self._resyncs,
            lateness_s=tuple(self._lateness),
            cpu_s=self._thread_cpu_s(),
            wall_s=time.monotonic() - self._wall_start,
        )

    def _thread_cpu_s(self) -> float:
        thread = self._thread
        if thread is None or thread.native_id is None:
            return float("nan")
        try:
            with open(f"/proc/self/task/{thread.native_id}/stat", encoding="ascii") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError, ValueError):
            return float("nan")
