"""Benchmark the MCAP recorder: messages/s and per-call cost, lock vs a writer thread + queue.

Run: ``.venv/bin/python benchmarks/bench_recording.py [--messages N]`` (note ``uptime``: the
machine's 2 cores are shared). The mix per 250 Hz cycle is what the executor writes: 1 setpoint,
8 tx RPDO frames + 1 SYNC, 8 rx TPDO frames, 1 feedback, 1 pose (20 messages).
"""

from __future__ import annotations

import argparse
import os
import queue
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import can
from mcap.writer import CompressionType, Writer

from dockctl.host.recording import Direction, RecordingMetadata, open_recording

POS = [1.25, -3.5, 12.0, 0.5, 1.25, -3.5, 12.0, 0.5]
SW = [0x1237] * 8
TX = [
    can.Message(arbitration_id=0x200 + n, data=bytes(8), is_extended_id=False) for n in range(1, 9)
]
SYNC = can.Message(arbitration_id=0x80, data=b"", is_extended_id=False)
RX = [
    can.Message(arbitration_id=0x180 + n, data=bytes(8), is_extended_id=False) for n in range(1, 9)
]
CYCLE_MESSAGES = 20


def _cycle_stream(rec, i: int) -> None:
    t = time.monotonic()
    rec.setpoint(i * 0.004, t + 0.2, POS)
    for msg in TX:
        rec.can_frame(msg, Direction.TX, t)
    rec.can_frame(SYNC, Direction.TX, t)


def _cycle_rx(rec, i: int) -> None:
    t = time.monotonic()
    for msg in RX:
        rec.can_frame(msg, Direction.RX, t)
    rec.feedback(i * 0.004, t, POS, SW)
    rec.pose(t, [478.0, 143.0, 1215.0, 0.0, 0.0, 0.0], 0.01)


def _open(directory: Path, name: str):
    return open_recording(directory / name, RecordingMetadata(verb="bench", config={}))


def bench_bare_mcap(directory: Path, n: int) -> float:
    """mcap's own add_message with the same chunking, no dockctl code (messages/s)."""
    with open(directory / "bare.mcap", "wb") as f:
        w = Writer(f, chunk_size=64 * 1024, compression=CompressionType.ZSTD)
        w.start()
        sid = w.register_schema("s", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        data = b'{"host_time_s":1.0,"J1_mm":1.25,"J2_mm":-3.5,"J3_mm":12.0,"J4_deg":0.5}' * 2
        t0 = time.perf_counter()
        for _ in range(n):
            w.add_message(cid, time.time_ns(), data, 0)
        w.finish()
        return n / (time.perf_counter() - t0)


def bench_one_thread(directory: Path, cycles: int) -> float:
    """All calls from one thread, with the lock (messages/s)."""
    rec = _open(directory, "one.mcap")
    t0 = time.perf_counter()
    for i in range(cycles):
        _cycle_stream(rec, i)
        _cycle_rx(rec, i)
    rec.close()
    return cycles * CYCLE_MESSAGES / (time.perf_counter() - t0)


def bench_two_threads(directory: Path, cycles: int) -> float:
    """Streaming thread and receive thread writing at once, with the lock (messages/s)."""
    rec = _open(directory, "two.mcap")

    def rx() -> None:
        for i in range(cycles):
            _cycle_rx(rec, i)

    th = threading.Thread(target=rx)
    t0 = time.perf_counter()
    th.start()
    for i in range(cycles):
        _cycle_stream(rec, i)
    th.join()
    rec.close()
    return cycles * CYCLE_MESSAGES / (time.perf_counter() - t0)


def bench_call_cost(directory: Path, n: int) -> dict[str, float]:
    """Per-call time of setpoint() and can_frame() with the lock, µs (p50, p99)."""
    rec = _open(directory, "cost.mcap")
    sp, cf = [], []
    clock = time.perf_counter_ns
    for i in range(n):
        a = clock()
        rec.setpoint(i * 0.004, 1.0, POS)
        b = clock()
        rec.can_frame(TX[0], Direction.TX, 1.0)
        c = clock()
        sp.append(b - a)
        cf.append(c - b)
    rec.close()

    def q(v: list[int], p: float) -> float:
        return statistics.quantiles(v, n=100)[int(p) - 1] / 1000.0

    return {
        "setpoint_p50_us": q(sp, 50),
        "setpoint_p99_us": q(sp, 99),
        "can_frame_p50_us": q(cf, 50),
        "can_frame_p99_us": q(cf, 99),
    }


class _QueueRecorder:
    """The alternative design: callers enqueue, one thread formats and writes."""

    def __init__(self, rec) -> None:
        self._rec = rec
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self._t = threading.Thread(target=self._run)
        self._t.start()

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is None:
                return
            getattr(self._rec, item[0])(*item[1])

    def setpoint(self, *a) -> None:
        self._q.put(("setpoint", a))

    def feedback(self, *a) -> None:
        self._q.put(("feedback", a))

    def pose(self, *a) -> None:
        self._q.put(("pose", a))

    def can_frame(self, *a) -> None:
        self._q.put(("can_frame", a))

    def close(self) -> None:
        self._q.put(None)
        self._t.join()
        self._rec.close()


def bench_queue(directory: Path, cycles: int) -> dict[str, float]:
    """Writer thread + queue: caller-side cost per message and end-to-end messages/s."""
    rec = _QueueRecorder(_open(directory, "queue.mcap"))
    t0 = time.perf_counter()
    for i in range(cycles):
        _cycle_stream(rec, i)
        _cycle_rx(rec, i)
    t_enqueue = time.perf_counter() - t0
    rec.close()
    t_total = time.perf_counter() - t0
    n = cycles * CYCLE_MESSAGES
    return {"caller_us_per_msg": t_enqueue / n * 1e6, "end_to_end_msgs_s": n / t_total}


class _NoRecorder:
    """Stands in for the recorder to measure the pacing loops' own cost."""

    def setpoint(self, *a) -> None: ...
    def feedback(self, *a) -> None: ...
    def pose(self, *a) -> None: ...
    def can_frame(self, *a) -> None: ...
    def close(self) -> None: ...


def _paced(rec, seconds: float, rate_hz: float) -> float:
    """Streaming + receive thread at ``rate_hz`` for ``seconds``; CPU s per wall s."""
    period_s = 1.0 / rate_hz
    cycles = int(seconds * rate_hz)

    def loop(fn) -> None:
        start = time.monotonic()
        for i in range(cycles):
            fn(rec, i)
            delay = start + (i + 1) * period_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    cpu0, wall0 = time.process_time(), time.monotonic()
    th = threading.Thread(target=loop, args=(_cycle_rx,))
    th.start()
    loop(_cycle_stream)
    th.join()
    rec.close()
    return (time.process_time() - cpu0) / (time.monotonic() - wall0)


def bench_paced(directory: Path, seconds: float = 3.0, rate_hz: float = 250.0) -> float:
    """CPU share of one core the recorder adds at the executor's real rate (20 msgs/cycle)."""
    base = _paced(_NoRecorder(), seconds, rate_hz)
    with_rec = _paced(_open(directory, "paced.mcap"), seconds, rate_hz)
    return with_rec - base


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=200_000, help="messages per run")
    args = parser.parse_args()
    cycles = args.messages // CYCLE_MESSAGES
    print(f"load average before: {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        print(f"bare mcap add_message:          {bench_bare_mcap(d, args.messages):9.0f} msgs/s")
        print(f"recorder, 1 thread, lock:       {bench_one_thread(d, cycles):9.0f} msgs/s")
        print(f"recorder, 2 threads, lock:      {bench_two_threads(d, cycles):9.0f} msgs/s")
        cost = bench_call_cost(d, min(args.messages // 2, 50_000))
        print(
            "per call with lock:             " + ", ".join(f"{k} {v:.1f}" for k, v in cost.items())
        )
        qres = bench_queue(d, cycles)
        print(
            f"queue + writer thread:          {qres['end_to_end_msgs_s']:9.0f} msgs/s end to end, "
            f"caller {qres['caller_us_per_msg']:.1f} µs/msg"
        )
        share = bench_paced(d)
        print(
            f"paced 250 Hz x 20 msgs (5k msgs/s), 2 threads: recorder adds "
            f"{100 * share:.1f} % of a core"
        )
        size = (d / "one.mcap").stat().st_size
        print(f"file size, 1-thread run:        {size / args.messages:9.1f} bytes/msg")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
