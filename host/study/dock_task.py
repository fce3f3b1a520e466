"""What one dock task does on a worker: one embedded dock of one Table 5 experiment.

The dock runs as ``python -m dockctl.host dock --scenario ... --record FILE --json`` in a child
process of the worker, not in the worker itself:

- a dock is real-time (the host heartbeat, the 10 ms setpoint stream and, embedded, the eight
  virtual drives' threads); in the worker it would share the GIL with the worker's event loop,
  heartbeats and profiler, and docs/testing.md measured what one busy thread does to such
  wake-ups. The child raises its own priority (``host/executor/priority.py``) like any dock;
- it is exactly the command a user runs, so the recording, its metadata and the summary are the
  CLI's own, and the exit code says refused (2), aborted (3) or no bus (4);
- a dock that dies takes only its child with it, never the worker.

At most one dock runs at a time on a host, whatever the cluster: each dock task holds an
exclusive ``fcntl`` lock on ``$TMPDIR/dockctl-study-dock.lock`` while its child runs (the Dask
``realtime`` resource keeps a worker to one dock; the lock keeps a host to one). An experiment
its mechanism cannot reach is refused before any child starts.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from dockctl.host.study.docks import DockCell, reachability

RECORDINGS_DIR = "recordings"
LOCK_FILE = "dockctl-study-dock.lock"
DOCK_TIMEOUT_S = 3600.0
EXIT_NAMES = {2: "refused", 3: "aborted", 4: "no bus"}


class DockFailed(RuntimeError):
    """The dock child ended without a summary (its last stderr line says why)."""


@contextmanager
def host_dock_lock():
    """Hold this host's dock lock (blocking until no other dock task runs here)."""
    path = Path(tempfile.gettempdir()) / LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def dock_command(cell: DockCell, recording: Path) -> list[str]:
    """The ``dockctl dock`` command line of one dock task (``python -m dockctl.host``)."""
    args = ["dock", "--scenario", cell.scenario]
    if cell.mechanism:
        args += ["--mechanism", cell.mechanism]
    if cell.drive_config:
        args += ["--drive-config", cell.drive_config]
    if cell.machine:
        args += ["--machine", cell.machine]
    args += ["--algorithm", cell.algorithm, "--population", str(cell.population),
             "--iterations", str(cell.iterations), "--seed", str(cell.seed), "--t-max-s",
             f"{cell.t_max_s:g}", "--select", cell.select, "--record", str(recording), "--json"]
    return args


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1].removeprefix("dockctl dock: ") if lines else ""


def run_dock_cell(cell_dict: dict, out_dir: str) -> dict:
    """The Dask task: dock one repeat of one experiment; returns the row's parts.

    Returns:
        ``status`` ``refused`` with the reason (nothing ran), or ``ok`` with ``result``: the
        dock summary (``total_time_s`` is the dock time, ``planned_time_s``,
        ``max_following_error`` per joint, ``final_pose_error``, ...) and ``recording``;
        ``task_wall_s`` and ``dock_started_unix_s`` time the child (the lock held).

    Raises:
        DockFailed: the dock was aborted or could not start (the runner records it failed).
    """
    cell = DockCell.from_dict(cell_dict)
    where = f"{socket.gethostname()}:{os.getpid()}"
    why = reachability(cell)
    if why is not None:
        return {"status": "refused", "error": why, "task_wall_s": 0.0, "worker": where}
    rec_dir = Path(out_dir) / RECORDINGS_DIR
    rec_dir.mkdir(parents=True, exist_ok=True)
    recording = rec_dir / f"{cell.task_id}.mcap"
    recording.unlink(missing_ok=True)  # a dock killed with its study: this run replaces it
    with host_dock_lock():
        started_unix_s = time.time()
        start = time.perf_counter()
        command = [sys.executable, "-m", "dockctl.host", *dock_command(cell, recording)]
        # a session of its own: the dock raises its session's autogroup with its nice
        # (host/executor/priority.py), which must not raise the study's workers with it
        proc = subprocess.run(command, capture_output=True, text=True, timeout=DOCK_TIMEOUT_S,
                              check=False, stdin=subprocess.DEVNULL, start_new_session=True)
        wall = time.perf_counter() - start
    if proc.returncode != 0:
        what = EXIT_NAMES.get(proc.returncode, f"exit code {proc.returncode}")
        raise DockFailed(f"exit {proc.returncode} ({what}): "
                         f"{_last_line(proc.stderr) or 'no message'}")
    try:
        summary = json.loads(_last_line(proc.stdout))
    except ValueError as err:
        raise DockFailed(f"dock printed no JSON summary: {_last_line(proc.stdout)!r}") from err
    return {"status": "ok", "result": summary, "task_wall_s": wall, "worker": where,
            "dock_started_unix_s": started_unix_s, "scenario_name": Path(cell.scenario).stem}
