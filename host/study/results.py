"""DIR/results.jsonl: one JSON object per line, one line per finished task, appended atomically.

Each row is written with a single ``os.write`` on an ``O_APPEND`` descriptor and fsynced, so a
crash leaves at most one torn last line, which the reader skips (no newline, or not JSON). A
row: ``task`` (the cell's id), ``status`` (``ok`` or ``failed``), ``cell``, ``error`` (one line,
or null), ``task_wall_s``, ``worker``, ``finished_utc`` and, when ok, ``result``. A dock row
whose ``final_pose_error`` spells a former pose key (``alpha_deg``) is refused with one line
naming the key now (docs/kinematics.md).
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

from dockctl.host.errors import InputError
from dockctl.host.planning.pose import refuse_renamed_pose_keys

logger = logging.getLogger(__name__)

RESULTS_FILE = "results.jsonl"


def append_row(path: Path, row: dict) -> None:
    """Append one row atomically (one write, then fsync)."""
    data = (json.dumps(row, separators=(",", ":"), allow_nan=False) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        written = os.write(fd, data)
        if written != len(data):
            raise OSError(f"short write to {path}: {written} of {len(data)} bytes")
        os.fsync(fd)
    finally:
        os.close(fd)


def read_rows(path: Path) -> list[dict]:
    """Every complete row of ``path`` (none if it does not exist); a torn or garbled line is
    skipped with a warning. The last row of a task wins."""
    try:
        text = path.read_bytes().decode("utf-8", errors="replace")
    except FileNotFoundError:
        return []
    except OSError as err:
        raise InputError(f"{path}: cannot read: {err.strerror or err}") from err
    rows: dict[str, dict] = {}
    lines = text.split("\n")
    for n, line in enumerate(lines[:-1], 1):  # the part after the last newline is torn
        try:
            row = json.loads(line)
            rows[row["task"]] = row
        except (ValueError, KeyError, TypeError):
            logger.warning("%s:%d: skipping a garbled row", path, n)
            continue
        _refuse_renamed_pose_keys(row, f"{path}:{n}")
    if lines[-1].strip():
        logger.warning("%s: skipping a torn last row", path)
    return list(rows.values())


def _refuse_renamed_pose_keys(row: dict, where: str) -> None:
    """A dock row written before the one pose vocabulary (``final_pose_error.alpha_deg``):
    refused naming the key now, before a study resumes or reports on it."""
    result = row.get("result")
    error = result.get("final_pose_error") if isinstance(result, dict) else None
    if isinstance(error, dict):
        refuse_renamed_pose_keys(error, f"{where}: task {row['task']}: final_pose_error")


def drop_torn_tail(path: Path) -> None:
    """Cut a torn last line (no newline) off ``path`` so the next append starts a fresh line."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        logger.warning("%s: dropping a torn last row (%d bytes)", path, len(data) - cut)
        with path.open("r+b") as f:
            f.truncate(cut)
