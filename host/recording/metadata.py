"""What a recording says about its run (MCAP metadata), and where recordings go by default."""

from __future__ import annotations

import dataclasses
import datetime as dt
import os
import shlex
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dockctl.host import __version__
from dockctl.host.configuration.files import resolved_configs
from dockctl.host.recording.channels import FORMAT_VERSION
from dockctl.host.recording.encode import dumps
from dockctl.host.recording.errors import RecordingError

DEFAULT_DIRECTORY = Path("recordings")


@dataclasses.dataclass(frozen=True)
class RecordingMetadata:
    """What the MCAP metadata records say about the run.

    Attributes:
        verb: the command that made the recording ("home", "jog", "dock", "replay").
        config: the effective configuration (a mapping or a dataclass), stored as record
            ``config`` with one JSON-encoded value per top-level key.
        command_line: argv of the command; defaults to ``sys.argv``.
        version: dockctl version; defaults to ``dockctl.host.__version__``.
        notes: further key/values for the ``dockctl`` record (e.g. scenario name, backend).
    """

    verb: str
    config: Any = None
    command_line: tuple[str, ...] = dataclasses.field(default_factory=lambda: tuple(sys.argv))
    version: str = __version__
    notes: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def records(self, started: dt.datetime) -> dict[str, dict[str, str]]:
        """The MCAP metadata records (name → string map) for this run."""
        dockctl = {
            "version": self.version,
            "format_version": str(FORMAT_VERSION),
            "verb": self.verb,
            "command_line": shlex.join(self.command_line),
            "started_utc": started.isoformat(timespec="milliseconds").replace("+00:00", "Z"),
            "pid": str(os.getpid()),
        }
        for key, value in self.notes.items():
            dockctl[str(key)] = value if isinstance(value, str) else dumps(value).decode()
        config = self.config
        if dataclasses.is_dataclass(config) and not isinstance(config, type):
            config = dataclasses.asdict(config)
        if config is None:
            config = {}
        if not isinstance(config, Mapping):
            raise TypeError(f"config must be a mapping or a dataclass, not {type(config).__name__}")
        cfg = {str(k): dumps(v).decode() for k, v in config.items()}
        return {"dockctl": dockctl, "config": cfg, "configs": configs_record()}


def configs_record() -> dict[str, str]:
    """MCAP metadata ``configs``: each config file read so far, ``name -> "path (source)"``."""
    return {c.name: f"{c.path} ({c.source.value})" for c in resolved_configs()}


def default_recording_path(
    verb: str, directory: str | Path = DEFAULT_DIRECTORY, now: dt.datetime | None = None
) -> Path:
    """The default recording path ``<directory>/<UTC timestamp>-<verb>.mcap``.

    Args:
        verb: the command ("home", "jog", "dock", ...); must be a plain word.
        directory: where recordings go; default ``recordings``.
        now: the time to use (UTC); default the current time.

    Returns:
        e.g. ``recordings/20261214T021245Z-dock.mcap``; ``-2``, ``-3``... is appended when a
        file of that name already exists (two runs in the same second).

    Raises:
        RecordingError: ``verb`` is empty or holds a path separator.
    """
    if not verb or not verb.replace("-", "").replace("_", "").isalnum():
        raise RecordingError(f"recording verb must be a plain word, got {verb!r}")
    now = now or dt.datetime.now(dt.UTC)
    stamp = now.astimezone(dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    base = Path(directory) / f"{stamp}-{verb}.mcap"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{stamp}-{verb}-{n}.mcap")
    return candidate
