"""Study benchmark: wall time of a study slice with 1 and 2 Dask workers, and the Dask overhead
per task against a bare plan of the same cell.

Run: ``.venv/bin/python benchmarks/bench_study.py`` (the paper slice: paper scenario on the
paper-model mechanism, LC-SSA and SSA, seeding on and off, seeds 0-1, the paper's budget: 8
tasks). Options: ``--seeds A-B``, ``--population N``, ``--iterations N``, ``--workers 1,2``,
``--bare`` (also time every cell as a bare ``plan`` in this process, one BLAS thread).

Reported: per worker count, the study's wall time (LocalCluster start included), the sum of
the tasks' own wall times (``task_wall_s``, measured inside the worker around the plan and its
summary) and of their CPU seconds (``task_cpu_s``: on a shared machine the CPU a task needs
and the share of the cores it got differ); with ``--bare``, each cell's bare wall time and the per-task overhead
``task_wall_s - bare`` plus the scheduling overhead ``(wall x workers - sum task_wall) / tasks``.
The load (``os.getloadavg``) is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dockctl.host.study.study_file import load_study, parse_seeds, with_overrides  # noqa: E402
from dockctl.host.study.results import RESULTS_FILE, read_rows  # noqa: E402
from dockctl.host.study.runner import run_study  # noqa: E402
from dockctl.host.study.task import plan_cell, summarise  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--study", default=str(ROOT / "configs" / "studies" / "paper.yaml"))
    ap.add_argument("--seeds", default="0-1")
    ap.add_argument("--population", type=int)
    ap.add_argument("--iterations", type=int)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--bare", action="store_true")
    args = ap.parse_args()
    study = with_overrides(load_study(args.study), parse_seeds(args.seeds), args.population,
                           args.iterations)
    cells = study.cells()
    print(f"load before {os.getloadavg()}; {len(cells)} tasks")
    task_walls: dict[str, tuple[float, float]] = {}
    for n in (int(w) for w in args.workers.split(",")):
        out = Path(tempfile.mkdtemp(prefix="bench-study-"))
        try:
            run = run_study(cells, out, n_workers=n)
            rows = read_rows(out / RESULTS_FILE)
        finally:
            shutil.rmtree(out, ignore_errors=True)
        total = sum(r["task_wall_s"] or 0.0 for r in rows)
        cpu = sum(r.get("task_cpu_s") or 0.0 for r in rows)
        for r in rows:
            task_walls[r["task"]] = (r["task_wall_s"] or float("nan"),
                                     r.get("task_cpu_s") or float("nan"))
        sched = (run.wall_s * n - total) / len(cells)
        print(f"workers {n}: wall {run.wall_s:.1f} s, sum of task walls {total:.1f} s, sum of "
              f"task CPU {cpu:.1f} s, "
              f"{run.failed} failed; (wall x workers - sum task walls) / tasks = {sched:.2f} s; "
              f"load {os.getloadavg()}")
    if args.bare:
        from threadpoolctl import threadpool_limits

        for c in cells:
            t0, c0 = time.perf_counter(), os.times()
            with threadpool_limits(limits=1):
                summarise(plan_cell(c))
            bare, c1 = time.perf_counter() - t0, os.times()
            bare_cpu = (c1.user - c0.user) + (c1.system - c0.system)
            wall, cpu = task_walls.get(c.task_id, (float("nan"), float("nan")))
            print(f"{c.algorithm} seeding {c.seeding} seed {c.seed}: bare {bare:.2f} s (CPU "
                  f"{bare_cpu:.2f} s), task {wall:.2f} s (CPU {cpu:.2f} s) (last worker count)")
    print(f"load after {os.getloadavg()}")


if __name__ == "__main__":
    main()
