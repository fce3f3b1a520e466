"""Run a study's cells as Dask distributed tasks and record every finished one.

By default an in-process ``LocalCluster`` (scheduler and nannies in this process, one worker
process per core, one thread each, everything bound to 127.0.0.1, no dashboard); with
``scheduler="tcp://HOST:8786"`` the same tasks go to an existing cluster, whose workers need
dockctl installed. Results stream back as tasks finish (``distributed.as_completed``) and each
is appended to DIR/results.jsonl at once (``results.append_row``), so a killed study loses only
the tasks in flight; a re-run skips every task already recorded. A task that raises is
recorded as ``failed`` with its error and the others go on.

Dock tasks (``host/study/dock_task.py``) ask for one unit of the ``realtime`` worker resource:
the LocalCluster's workers offer one each, so no worker runs two docks at once (on a
multi-threaded worker of an existing cluster too, if it was started with
``--resources realtime=1``; a cluster with no such worker is refused before any task is sent).
A refused dock (its experiment unreachable) is recorded as ``refused``.
"""

from __future__ import annotations

import datetime
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from dockctl.host.errors import InputError
from dockctl.host.study.cell import Cell
from dockctl.host.study.dock_task import run_dock_cell
from dockctl.host.study.docks import DockCell
from dockctl.host.study.results import RESULTS_FILE, append_row, drop_torn_tail, read_rows
from dockctl.host.study.task import run_cell

logger = logging.getLogger(__name__)

REALTIME = "realtime"
"""The worker resource a dock task takes one of."""
PRE_SPAWN_ENV = "distributed.nanny.pre-spawn-environ"


ProgressFn = Callable[[int, int, int], None]
"""``progress(done, failed, total)`` after every recorded task."""


@dataclass(frozen=True)
class StudyRun:
    """What one ``run_study`` call did.

    Attributes:
        total: cells in the grid; skipped: already recorded before this run.
        done, failed: recorded by this run.
        wall_s: wall time of this run (cluster start included), s.
        n_workers: workers of the cluster used.
        refused: dock tasks recorded as refused by this run (unreachable experiments).
    """

    total: int
    skipped: int
    done: int
    failed: int
    wall_s: float
    n_workers: int
    refused: int = 0


def _one_line(err: BaseException) -> str:
    text = f"{type(err).__name__}: {err}"
    return text.replace("\r", "\\r").replace("\n", "\\n")


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _client(scheduler: str | None, n_workers: int | None):
    from distributed import Client, LocalCluster

    # distributed sets its loggers to INFO on import; the study's own output is the bar and
    # the summary line
    for name in ("distributed", "distributed.scheduler", "distributed.nanny", "distributed.core"):
        logging.getLogger(name).setLevel(logging.WARNING)
    if scheduler is not None:
        return Client(scheduler, timeout="10s"), None
    import dask

    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in every worker; setting it at all turns
    # off glibc's dynamic mmap threshold, so the planner's large temporary arrays are mmap'ed
    # and page-faulted afresh on every allocation (docs/study.md, Measured): leave it unset.
    # The workers' statistical profiler feeds only the dashboard, which is off: off too.
    with dask.config.set({f"{PRE_SPAWN_ENV}.MALLOC_TRIM_THRESHOLD_": None,
                          "distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR, resources={REALTIME: 1})
    return Client(cluster), cluster


def _submit(client, cell: Cell | DockCell, out_dir: Path):
    if isinstance(cell, DockCell):
        return client.submit(run_dock_cell, cell.as_dict(), str(out_dir.resolve()),
                             key=f"dock-{cell.task_id}", pure=False, resources={REALTIME: 1})
    return client.submit(run_cell, cell.as_dict(), key=f"cell-{cell.task_id}", pure=False)


def _check_realtime(workers: dict, scheduler: str | None) -> None:
    if not any(w.get("resources", {}).get(REALTIME, 0) >= 1 for w in workers.values()):
        raise InputError(f"--scheduler {scheduler}: no worker offers the {REALTIME!r} resource "
                         "that dock tasks need (start workers with --resources realtime=1)")


def run_study(cells: list[Cell | DockCell], out_dir: Path, scheduler: str | None = None,
              n_workers: int | None = None, progress: ProgressFn | None = None,
              retry_failed: bool = False) -> StudyRun:
    """Run every cell not yet in ``out_dir/results.jsonl`` and append its row.

    Args:
        cells: the plan cells and dock tasks (``Study.cells() + Study.dock_cells()``).
        out_dir: the results directory (created).
        scheduler: address of an existing Dask scheduler, or None for a LocalCluster.
        n_workers: LocalCluster workers (default: every core).
        progress: called after each recorded task.
        retry_failed: run the tasks recorded as failed again (their new row wins).
    """
    import time

    from distributed import as_completed

    start = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / RESULTS_FILE
    drop_torn_tail(path)
    recorded = {row["task"] for row in read_rows(path)
                if not (retry_failed and row["status"] == "failed")}
    todo = [c for c in cells if c.task_id not in recorded]
    skipped = len(cells) - len(todo)
    done = failed = refused = 0
    if progress is not None:
        progress(skipped, 0, len(cells))
    if not todo:
        return StudyRun(len(cells), skipped, 0, 0, time.perf_counter() - start, 0)
    client, cluster = _client(scheduler, n_workers)
    try:
        workers = client.scheduler_info(n_workers=-1)["workers"]
        n = len(workers)
        if any(isinstance(c, DockCell) for c in todo):
            _check_realtime(workers, scheduler)
        futures = {_submit(client, c, out_dir): c for c in todo}
        for future in as_completed(futures):
            cell = futures[future]
            row = {"task": cell.task_id, "cell": cell.as_dict(), "finished_utc": _now()}
            if future.status == "finished":
                row.update(status="ok", error=None)
                row.update(future.result())  # a dock task may say "refused"
                refused += row["status"] == "refused"
                done += row["status"] == "ok"
            else:
                err = future.exception()
                row.update(status="failed", error=_one_line(err), task_wall_s=None, worker=None)
                logger.warning("task %s failed: %s", cell.task_id, row["error"])
                failed += 1
            append_row(path, row)
            future.release()
            if progress is not None:
                progress(skipped + done + refused, failed, len(cells))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return StudyRun(len(cells), skipped, done, failed, time.perf_counter() - start, n, refused)
