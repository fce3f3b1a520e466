"""Live view: the recording's channels served over Foxglove's WebSocket protocol.

``LiveServer`` is foxglove-sdk's WebSocket server (subprotocol ``foxglove.sdk.v1``) in a
``foxglove.Context`` of its own, attached to a ``Recorder`` as a sink: every channel the file
declares is advertised with the same schema, every message written to the file is also logged
to the server. The server runs in foxglove-sdk's own (Rust) threads; ``Channel.log`` only queues
the message per client (at most ``message_backlog_size``, the oldest dropped first), so a slow
or vanished viewer never delays the caller (measured in ``benchmarks/bench_recording.py``).

CLI helpers: ``add_live_argument(parser)`` adds ``--live [HOST:PORT]`` (default
127.0.0.1:8765; binding another address only when asked) and ``open_live_recording`` starts the
server before the file is created, so a port in use stops the command (exit 4) before anything
is written or moved.
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from pathlib import Path
from typing import Any

import foxglove
from dockctl.host.errors import BusError, InputError
from dockctl.host.recording.channels import ChannelSpec
from dockctl.host.recording.metadata import RecordingMetadata
from dockctl.host.recording.writer import Recorder, open_recording
from foxglove.websocket import ServerListener
from mcap.reader import make_reader

logger = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
DEFAULT_BACKLOG = 1024


class _Subscriptions(ServerListener):
    """foxglove-sdk server listener: notes a subscription so a replay can wait for a viewer."""

    def __init__(self) -> None:
        self.subscribed = threading.Event()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.subscribed.set()


class LiveServer:
    """A Foxglove WebSocket server mirroring one recording.

    Args:
        host: address to bind (default 127.0.0.1; never 0.0.0.0 unless asked).
        port: TCP port (0: any free port, see ``port``).
        message_backlog_size: messages queued per client before the oldest are dropped.

    Raises:
        BusError: the address cannot be bound (port in use): exit 4.
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 message_backlog_size: int = DEFAULT_BACKLOG) -> None:
        self._context = foxglove.Context()
        self._listener = _Subscriptions()
        self._channels: dict[str, foxglove.Channel] = {}
        self._lock = threading.Lock()
        try:
            self._server = foxglove.start_server(
                name="dockctl", host=host, port=port, context=self._context,
                server_listener=self._listener, message_backlog_size=message_backlog_size,
            )
        except RuntimeError as err:
            raise BusError(f"--live {host}:{port}: cannot listen ({err})") from err
        self.host = host
        self.port = int(self._server.port)
        self._stopping: threading.Thread | None = None
        logger.info("live view on ws://%s:%s", host, self.port)

    @property
    def url(self) -> str:
        """``ws://host:port`` for Foxglove's *Open connection*."""
        return f"ws://{self.host}:{self.port}"

    def add_channel(self, spec: ChannelSpec) -> None:
        """Advertise one channel (called by ``Recorder.attach`` and for late channels)."""
        schema = foxglove.Schema(name=spec.schema_name, encoding=spec.schema_encoding,
                                 data=spec.schema_data)
        with self._lock:
            if spec.topic not in self._channels:
                self._channels[spec.topic] = foxglove.Channel(
                    spec.topic, schema=schema, message_encoding=spec.message_encoding,
                    context=self._context,
                )

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Queue one message for the connected clients (never blocks)."""
        channel = self._channels.get(topic)
        if channel is not None:
            channel.log(data, log_time=log_time_ns)

    def wait_for_viewer(self, timeout_s: float) -> bool:
        """Wait until a client subscribes to a channel; True if one did."""
        return self._listener.subscribed.wait(timeout_s)

    def close(self) -> None:
        """Stop the server without waiting for it (idempotent).

        foxglove-sdk's ``stop()`` waits for every client to close gracefully: with a stalled
        viewer that took 37 s (``tests/live``), so it runs in a daemon thread and the caller
        (a dock's ``finally``) goes on at once.
        """
        if self._stopping is None:
            self._stopping = threading.Thread(target=self._server.stop, name="live-stop",
                                              daemon=True)
            self._stopping.start()

    def join(self, timeout_s: float | None = None) -> None:
        """Wait until the server has stopped (tests, or a process about to exit cleanly)."""
        if self._stopping is not None:
            self._stopping.join(timeout_s)


def parse_live(text: str) -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT``, ``PORT`` or ``HOST`` → (host, port).

    Raises:
        InputError: not a port number 0..65535.
    """
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = (text, str(DEFAULT_PORT)) if not text.isdigit() else ("", text)
    try:
        port = int(port_text)
    except ValueError:
        raise InputError(f"--live {text}: expected HOST:PORT") from None
    if not 0 <= port <= 65535:
        raise InputError(f"--live {text}: port must be 0..65535")
    return host.strip("[]") or DEFAULT_HOST, port


def add_live_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--live [HOST:PORT]`` (default 127.0.0.1:8765) to a sub-command."""
    parser.add_argument(
        "--live", nargs="?", const=f"{DEFAULT_HOST}:{DEFAULT_PORT}", default=None,
        metavar="HOST:PORT",
        help=f"serve the recording live to Foxglove over WebSocket (default "
        f"{DEFAULT_HOST}:{DEFAULT_PORT}; another address only when given)",
    )


def start_live(live: str | None) -> LiveServer | None:
    """The ``LiveServer`` of a ``--live`` value (None: no live view).

    Raises:
        InputError: a malformed HOST:PORT (exit 2).
        BusError: the port is in use (exit 4).
    """
    if live is None:
        return None
    host, port = parse_live(live)
    return LiveServer(host, port)


def open_live_recording(path: str | Path, metadata: RecordingMetadata, live: str | None,
                        **kwargs: Any) -> Recorder:
    """``open_recording`` with the live server of ``--live`` attached (started first).

    The server is closed with the recorder. Raises what ``start_live`` and ``open_recording``
    raise; nothing is created when the server cannot start.
    """
    server = start_live(live)
    try:
        recorder = open_recording(path, metadata, **kwargs)
    except BaseException:
        if server is not None:
            server.close()
        raise
    if server is not None:
        recorder.attach(server)
    return recorder


def advertise_file(path: str | Path, server: LiveServer) -> int:
    """Advertise every channel a finalised file lists in its summary (before ``play``, so a
    viewer can subscribe before the first message). Returns the number of channels."""
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    if summary is None:  # a salvaged file: channels are advertised as ``play`` meets them
        return 0
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        if schema is not None:
            server.add_channel(ChannelSpec(channel.topic, schema.name, schema.encoding,
                                           schema.data, channel.message_encoding))
    return len(summary.channels)


def play(path: str | Path, server: LiveServer, rate: float = 1.0) -> int:
    """Serve a recorded file's channels and messages at their recorded pace (÷ ``rate``).

    Returns:
        Messages sent.
    """
    sent = 0
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        t0_ns: int | None = None
        start = time.perf_counter()
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if schema is None:
                continue
            server.add_channel(ChannelSpec(channel.topic, schema.name, schema.encoding,
                                           schema.data, channel.message_encoding))
            t0_ns = message.log_time if t0_ns is None else t0_ns
            delay = start + (message.log_time - t0_ns) / 1e9 / rate - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            server.log(channel.topic, message.data, message.log_time)
            sent += 1
    return sent
