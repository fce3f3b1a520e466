"""One sequential pass over an MCAP file, salvaging everything before the first damage.

mcap's ``StreamReader`` (the non-seeking reader) reads record by record: a finalised file ends
with its footer, a truncated one (SIGKILL, power cut, full disk) in the middle of a record.
Chunk CRCs are checked, so a damaged chunk is never half-read.
"""

from __future__ import annotations

import struct
from collections.abc import Collection
from pathlib import Path
from typing import Any, BinaryIO

from dockctl.host.recording.chunks import chunk_records
from dockctl.host.recording.errors import RecordingError
from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata
from mcap.stream_reader import StreamReader

try:  # chunk decompression errors are not McapErrors
    from zstandard import ZstdError
except ImportError:  # pragma: no cover
    ZstdError = ValueError  # type: ignore[assignment,misc]

_RECORD_SIZE_LIMIT_BYTES = 256 * 2**20
_DAMAGE = (McapError, struct.error, ValueError, EOFError, RuntimeError, ZstdError)


class RecordScan:
    """One pass over an MCAP file's records: messages by topic, metadata, where it broke off.

    Args:
        topics: the topics whose messages are kept (``rows``); others are only counted.
        wanted: of those, the ones to keep (a caller may skip ``/can/frames``).
        size: the file's size in bytes (for the salvage message).
    """

    def __init__(self, topics: Collection[str], wanted: Collection[str], size: int) -> None:
        self.wanted, self.size = set(wanted), size
        self.rows: dict[str, list[tuple[int, Any]]] = {t: [] for t in topics}
        self.counts: dict[str, int] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.channels: dict[int, str] = {}
        self.encodings: dict[str, str] = {}
        self.header_seen = self.footer_seen = False
        self.reason: str | None = None
        self.good_offset = 0
        self.first_ns: int | None = None
        self.last_ns: int | None = None

    def take(self, messages: list[tuple[int, int, bytes]]) -> None:
        for channel_id, t, data in messages:
            topic = self.channels.get(channel_id)
            if topic is None:
                continue
            self.counts[topic] = self.counts.get(topic, 0) + 1
            self.first_ns = t if self.first_ns is None or t < self.first_ns else self.first_ns
            self.last_ns = t if self.last_ns is None or t > self.last_ns else self.last_ns
            if topic in self.wanted and topic in self.rows:
                self.rows[topic].append((t, data))

    def record(self, record: Any) -> None:
        if isinstance(record, Chunk):
            chunk_channels, messages = chunk_records(record)
            self.channels.update((c.id, c.topic) for c in chunk_channels)
            self.encodings.update((c.topic, c.message_encoding) for c in chunk_channels)
            self.take(messages)
        elif isinstance(record, Message):
            self.take([(record.channel_id, record.log_time, record.data)])
        elif isinstance(record, Channel):
            self.channels[record.id] = record.topic
            self.encodings[record.topic] = record.message_encoding
        elif isinstance(record, Header):
            self.header_seen = True
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Footer):
            self.footer_seen = True

    def read(self, stream: BinaryIO, path: Path) -> None:
        """Every record up to the end or the first damage (``reason`` says which).

        Raises:
            RecordingError: damaged before the header: not an MCAP file.
        """
        reader = StreamReader(
            stream, emit_chunks=True, validate_crcs=True, record_size_limit=_RECORD_SIZE_LIMIT_BYTES
        )
        good, size = 0, self.size
        try:
            for record in reader.records:
                self.record(record)
                good = self.good_offset = stream.tell()
        except InvalidMagic as err:
            if not self.header_seen:
                raise RecordingError(f"{path} is not an MCAP file") from err
            self.reason = "bad trailing magic"
        except _DAMAGE as err:
            if not self.header_seen:
                raise RecordingError(f"{path} is not an MCAP file (no readable header)") from err
            if good >= size:
                self.reason = f"no footer: the writer did not finish (file ends at byte {size})"
            elif stream.tell() >= size:
                self.reason = f"the file ends inside a record after byte {good} of {size}"
            else:
                self.reason = (f"damaged record after byte {good} of {size} "
                               f"({type(err).__name__})")
        if not self.footer_seen and self.reason is None:
            self.reason = f"no footer after byte {good} of {size}"
