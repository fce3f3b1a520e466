"""The MCAP recorder: one file per home, jog or dock, written from several threads.

See the package docstring (``host/recording/__init__.py``) for the API contract and
``docs/recording.md`` for the channels. Design:

- One ``threading.Lock`` around the ``mcap`` writer (measured cheaper than a writer thread with
  a queue: see ``benchmarks/bench_recording.py``). Hot calls format their JSON with a
  precompiled ``%`` template (about 2× cheaper than ``json.dumps`` of a dict) outside the lock.
- Crash safety: chunks are closed by size (64 KiB) and, in any case, at least every
  ``flush_interval_s`` (0.5 s) — checked on every write and by a small daemon flusher thread,
  so a SIGKILL loses at most the last interval (plus one flusher period). Events and the plan are
  flushed at once. Data reaches the OS on every flush (no fsync: a SIGKILL keeps the page cache,
  a power cut may not).
- A write that fails (disk full mid-run) latches the recorder into a failed state: later calls
  are no-ops (motion is not disturbed by the recorder) and ``close()`` raises ``RecordingError``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import logging
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from dockctl.host.recording import channels as ch
from dockctl.host.recording.errors import RecordingError
from dockctl.host.recording.messages import ChannelMethods
from dockctl.host.recording.metadata import RecordingMetadata, configs_record
from mcap.writer import CompressionType, Writer

logger = logging.getLogger(__name__)

PROFILE = "dockctl"
DEFAULT_CHUNK_SIZE_BYTES = 64 * 1024
DEFAULT_FLUSH_INTERVAL_S = 0.5


def _compression() -> CompressionType:
    try:
        import zstandard  # noqa: F401
    except ImportError:  # pragma: no cover - zstandard ships with mcap's extras here
        return CompressionType.NONE
    return CompressionType.ZSTD


@dataclasses.dataclass(frozen=True)
class RecordingSummary:
    """What ``Recorder.close()`` reports.

    Attributes:
        path: the file.
        message_counts: messages written per topic.
        size_bytes: file size after finalising.
        error: why the recording is incomplete, or None if it was finalised cleanly.
    """

    path: Path
    message_counts: Mapping[str, int]
    size_bytes: int
    error: str | None = None

    @property
    def messages(self) -> int:
        """Total messages written."""
        return sum(self.message_counts.values())


def open_recording(
    path: str | Path,
    metadata: RecordingMetadata,
    *,
    overwrite: bool = False,
    flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
    chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
    log_clock_ns: Callable[[], int] = time.time_ns,
) -> Recorder:
    """Create the MCAP file now (header, metadata, channels) and return its ``Recorder``.

    Call it before any motion: it fails here, not half-way through a dock.

    Args:
        path: the file; missing parent directories are created.
        metadata: verb, configuration, command line and version for the metadata records.
        overwrite: replace an existing file (default: refuse).
        flush_interval_s: longest time a message may wait in an open chunk (s), 0 < value ≤ 1.
        chunk_size_bytes: chunk size limit (bytes) before a chunk is closed anyway.
        log_clock_ns: source of MCAP log times (UTC ns); only tests replace it.

    Returns:
        An open ``Recorder``.

    Raises:
        RecordingError: the path exists (without ``overwrite``), its directory cannot be
            created, the file cannot be created or written (permissions, disk full, bad path).
    """
    if not 0.0 < flush_interval_s <= 1.0:
        raise RecordingError(f"flush_interval_s must be in (0, 1] s, got {flush_interval_s}")
    path = Path(path)
    try:
        existed = path.exists()
        path.parent.mkdir(parents=True, exist_ok=True)
        stream = open(path, "wb" if overwrite else "xb")  # noqa: SIM115 - closed by Recorder
    except FileExistsError as err:
        raise RecordingError(
            f"recording {path} already exists (choose another --record path)"
        ) from err
    except OSError as err:
        raise RecordingError(f"cannot create recording {path}: {err.strerror or err}") from err
    try:
        recorder = Recorder(
            path, stream, metadata, flush_interval_s, chunk_size_bytes, log_clock_ns
        )
    except (OSError, TypeError) as err:
        with contextlib.suppress(OSError):  # closing flushes the same full buffer again
            stream.close()
        if not existed and path.is_file():
            path.unlink(missing_ok=True)
        reason = err.strerror if isinstance(err, OSError) and err.strerror else err
        raise RecordingError(f"cannot write recording {path}: {reason}") from err
    return recorder


class Recorder(ChannelMethods):
    """Writes one run into an MCAP file; every method is thread-safe.

    Create it with ``open_recording``. Hot calls (``setpoint``, ``feedback``, ``pose``,
    ``can_frame``) cost a few µs; see the package docstring for the fields and time bases.
    """

    def __init__(
        self,
        path: Path,
        stream: Any,
        metadata: RecordingMetadata,
        flush_interval_s: float,
        chunk_size_bytes: int,
        log_clock_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.path = path
        self._clock_ns = log_clock_ns
        self._stream = stream
        self._lock = threading.Lock()
        self._flush_interval_s = flush_interval_s
        self._closed = False
        self._error: str | None = None
        self._summary: RecordingSummary | None = None
        self._counts: dict[int, int] = {}
        self._sequence = 0
        self._dropped_after_close = 0
        started = dt.datetime.now(dt.timezone.utc)
        records = metadata.records(started)  # TypeError on a bad config, before any write
        self._writer = Writer(stream, chunk_size=chunk_size_bytes, compression=_compression())
        if not hasattr(self._writer, "flush"):  # mcap < 1.6 cannot close a chunk on demand
            raise TypeError("the installed mcap has no Writer.flush(); mcap >= 1.6 is needed")
        self._writer.start(profile=PROFILE, library=f"dockctl {metadata.version}")
        for name, record in records.items():
            self._writer.add_metadata(name, record)
        self._configs_written = records["configs"]
        self._ids: dict[str, int] = {}
        self._specs: dict[str, ch.ChannelSpec] = {}
        self._topic_of: dict[int, str] = {}
        self._sinks: tuple[Any, ...] = ()
        for spec in ch.channel_schemas().values():
            self._register_locked(spec)
        stream.flush()  # a full disk or a bad device shows here, before any motion
        self._next_flush_s = time.monotonic() + flush_interval_s
        self._setpoint_id = self._ids[ch.TOPIC_SETPOINT]
        self._feedback_id = self._ids[ch.TOPIC_FEEDBACK]
        self._pose_id = self._ids[ch.TOPIC_POSE]
        self._can_id = self._ids[ch.TOPIC_CAN]
        self._setpoint_states_id = self._ids[ch.TOPIC_SETPOINT_STATES]
        self._feedback_states_id = self._ids[ch.TOPIC_FEEDBACK_STATES]
        self._stop = threading.Event()
        self._flusher = threading.Thread(
            target=self._flush_loop, name=f"recorder-flush-{path.name}", daemon=True
        )
        self._flusher.start()

    # -- context manager ---------------------------------------------------------------------
    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
            return
        try:  # an exception is already on its way out: do not mask it
            self.close()
        except RecordingError as err:
            logger.error("%s", err)

    # -- state -------------------------------------------------------------------------------
    @property
    def closed(self) -> bool:
        """True once ``close()`` was called."""
        return self._closed

    def message_counts(self) -> dict[str, int]:
        """Messages written so far, per topic (a snapshot)."""
        with self._lock:
            return {self._topic_of[c]: n for c, n in self._counts.items()}

    @property
    def error(self) -> str | None:
        """Why writing failed (latched), or None while the recording is healthy."""
        return self._error

    # -- live sinks --------------------------------------------------------------------------
    def attach(self, sink: Any) -> None:
        """Mirror every channel and message to ``sink`` from now on (the live server).

        ``sink.add_channel(spec)`` is called for every channel (now, and for channels opened
        later), ``sink.log(topic, data, log_time_ns)`` for every message, outside the lock.
        A sink must never block: it is called on the caller's thread. ``sink.close()`` is
        called by ``close()``.
        """
        with self._lock:
            for spec in self._specs.values():
                sink.add_channel(spec)
            self._sinks = (*self._sinks, sink)

    def _open_plan_channel(self, spec: ch.ChannelSpec) -> int | None:
        """A channel whose schema comes with its first message (``/plan``, ``/fit``),
        registered then (None once closed/failed)."""
        with self._lock:
            if self._closed or self._error is not None or spec.topic in self._ids:
                return self._ids.get(spec.topic)
            try:
                return self._register_locked(spec)
            except OSError as err:
                self._fail_locked(err)
                return None

    def _register_locked(self, spec: ch.ChannelSpec) -> int:
        schema_id = self._writer.register_schema(
            spec.schema_name, spec.schema_encoding, spec.schema_data
        )
        channel_id = self._writer.register_channel(spec.topic, spec.message_encoding, schema_id)
        self._ids[spec.topic] = channel_id
        self._specs[spec.topic] = spec
        self._topic_of[channel_id] = spec.topic
        for sink in self._sinks:
            sink.add_channel(spec)
        return channel_id

    # -- writing -----------------------------------------------------------------------------
    def _write(
        self, channel_id: int, data: bytes, *, flush: bool = False, log_time_ns: int | None = None
    ) -> None:
        with self._lock:
            if self._closed or self._error is not None:
                self._dropped_after_close += 1
                return
            now_ns = self._clock_ns() if log_time_ns is None else log_time_ns
            self._sequence += 1
            try:
                self._writer.add_message(channel_id, now_ns, data, now_ns, self._sequence)
                self._counts[channel_id] = self._counts.get(channel_id, 0) + 1
                mono = time.monotonic()
                if flush or mono >= self._next_flush_s:
                    self._flush_locked(mono)
            except OSError as err:
                self._fail_locked(err)
            sinks = self._sinks
        if sinks:
            topic = self._topic_of[channel_id]
            for sink in sinks:
                sink.log(topic, data, now_ns)

    def _note_late_configs(self) -> None:
        """Write ``configs`` again if files were read after opening (the reader keeps the last)."""
        configs = configs_record()
        if configs != self._configs_written:
            self._writer.add_metadata("configs", configs)
            self._configs_written = configs

    def _flush_locked(self, mono: float) -> None:
        self._writer.flush()  # closes the open chunk and flushes the file
        self._next_flush_s = mono + self._flush_interval_s

    def _fail_locked(self, err: OSError) -> None:
        self._error = f"write failed: {err.strerror or err}"
        logger.error("recording %s: %s; further messages are dropped", self.path, self._error)

    def _flush_loop(self) -> None:
        period_s = self._flush_interval_s / 2.0
        while not self._stop.wait(period_s):
            with self._lock:
                if self._closed or self._error is not None:
                    return
                mono = time.monotonic()
                if mono >= self._next_flush_s:
                    try:
                        self._flush_locked(mono)
                    except OSError as err:
                        self._fail_locked(err)

    def flush(self) -> None:
        """Close the open chunk and push everything to the OS now."""
        with self._lock:
            if not self._closed and self._error is None:
                try:
                    self._flush_locked(time.monotonic())
                except OSError as err:
                    self._fail_locked(err)

    def close(self) -> RecordingSummary:
        """Finalise the file (summary, indexes, footer) and close it; safe to call twice.

        Call it from ``finally`` (Ctrl-C, e-stop, fault): messages arriving after it are
        dropped silently.

        Returns:
            The ``RecordingSummary``.

        Raises:
            RecordingError: the recording failed earlier (``error``) or cannot be finalised;
                the file is closed anyway and stays readable up to the failure.
        """
        with self._lock:
            if self._summary is not None:
                return self._summary
            self._closed = True
            self._stop.set()
            try:
                if self._error is None:
                    self._note_late_configs()
                    self._writer.finish()
            except OSError as err:
                self._fail_locked(err)
            try:
                self._stream.close()
            except OSError as err:
                if self._error is None:
                    self._fail_locked(err)
            counts = {self._topic_of[c]: n for c, n in self._counts.items()}
            try:
                size = self.path.stat().st_size
            except OSError:
                size = 0
            self._summary = RecordingSummary(self.path, counts, size, self._error)
        for sink in self._sinks:  # the live server lives as long as its recording
            sink.close()
        if self._flusher is not threading.current_thread():
            self._flusher.join(timeout=2.0)
        if self._error is not None:
            raise RecordingError(f"recording {self.path} incomplete: {self._error}")
        return self._summary
