"""Why a plan runs slower inside a Dask worker than in a plain process: one cell, several ways.

Run: ``nice -n 15 .venv/bin/python benchmarks/bench_study_worker.py`` (the paper study's first
cell, LC-SSA seed 0 seeding on, population 300 and 40 iterations; ``--iterations N``,
``--rounds N``, ``--modes a,b,...``).

Each mode plans the same cell ``--rounds`` times, modes interleaved round by round so that a
change of machine load hits them alike, and prints per run the wall time and the process's
user and system CPU seconds over the plan (``os.times``) and its minor page faults:

- ``bare``: a fresh ``python`` process, this environment (``plan_cell`` + ``summarise``, one
  BLAS thread, what ``bench_study.py --bare`` times);
- ``bare-trim``: the same with ``MALLOC_TRIM_THRESHOLD_=65536``, the value Dask's nanny puts
  into every worker's environment (``distributed.nanny.pre-spawn-environ``);
- ``worker-dask``: a LocalCluster worker (1 worker, 1 thread) with Dask's pre-spawn environment
  as shipped;
- ``worker``: the study's own LocalCluster (``runner._client``), which leaves the malloc trim
  threshold alone and turns the worker's statistical profiler off;
- ``worker-profile``: the study's cluster with the profiler on again (the trim fix alone).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dockctl.host.study.study_file import load_study, parse_seeds, with_overrides  # noqa: E402

TRIM = {"MALLOC_TRIM_THRESHOLD_": "65536"}


def timed_plan(cell_dict: dict) -> dict:
    """Plan one cell with one BLAS thread; wall, user and system seconds of this process."""
    from threadpoolctl import threadpool_limits

    from dockctl.host.study.cell import Cell
    from dockctl.host.study.task import plan_cell, summarise

    cell = Cell.from_dict(cell_dict)
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t0, c0 = time.perf_counter(), os.times()
    with threadpool_limits(limits=1):
        summarise(plan_cell(cell))
    c1 = os.times()
    return {"wall_s": time.perf_counter() - t0, "user_s": c1.user - c0.user,
            "sys_s": c1.system - c0.system, "pid": os.getpid(),
            "minor_faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0,
            "trim": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            "profile": _profiler_on()}


def _profiler_on() -> bool | None:
    try:
        import dask
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):
        return None  # not in a worker
    return bool(dask.config.get("distributed.worker.profile.enabled"))


def _bare(cell: dict, env_extra: dict) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    env.update(env_extra)
    here = str(Path(__file__).parent)
    code = (f"import json, sys; sys.path.insert(0, {here!r}); from bench_study_worker import "
            "timed_plan; print(json.dumps(timed_plan(json.loads(sys.argv[1]))))")
    out = subprocess.run([sys.executable, "-c", code, json.dumps(cell)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _worker(cell: dict, mode: str) -> dict:
    import dask
    from distributed import Client, LocalCluster

    from dockctl.host.study import runner

    saved = dict(os.environ)
    if mode == "worker":
        client, cluster = runner._client(None, 1)
    else:  # Dask's own settings, or the study's trim fix with the profiler left on
        settings = ({} if mode == "worker-dask"
                    else {f"{runner.PRE_SPAWN_ENV}.MALLOC_TRIM_THRESHOLD_": None})
        with dask.config.set(settings):
            cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    # the nanny writes its pre-spawn environment into this process's os.environ too
    os.environ.clear()
    os.environ.update(saved)
    try:
        return client.submit(timed_plan, cell, pure=False).result()
    finally:
        client.close()
        cluster.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--modes", default="bare,bare-trim,worker-dask,worker,worker-profile")
    args = ap.parse_args()
    study = with_overrides(load_study(ROOT / "configs" / "studies" / "paper.yaml"),
                           parse_seeds("0-0"), None, args.iterations)
    cell = study.cells()[0].as_dict()
    print(f"cell: {cell['algorithm']} seed {cell['seed']} seeding {cell['seeding']}, population "
          f"{cell['population']}, {cell['iterations']} iterations; load {os.getloadavg()}")
    for r in range(args.rounds):
        for mode in args.modes.split(","):
            res = (_bare(cell, TRIM if mode == "bare-trim" else {}) if mode.startswith("bare")
                   else _worker(cell, mode))
            print(f"round {r} {mode:17s} wall {res['wall_s']:6.2f} s  user {res['user_s']:6.2f} s"
                  f"  sys {res['sys_s']:6.2f} s  minor faults {res['minor_faults']:8d}  (MALLOC_TRIM_THRESHOLD_={res['trim']}, profiler "
                  f"{res['profile']}); load "
                  f"{os.getloadavg()[0]:.2f}", flush=True)


if __name__ == "__main__":
    main()
