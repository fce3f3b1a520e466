"""``dockctl study STUDY.yaml --out DIR``: a grid of plans as Dask tasks, results and a report.

Everything is checked before a cluster starts: the study file (strict YAML, unknown keys,
empty grid, unreachable scenario), the overrides and the output directory; bad input is one
line and exit 2. Heavy imports (dask, the planner) happen only when the study runs.
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
from pathlib import Path

from dockctl.host.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``study`` sub-command."""
    p = subparsers.add_parser(
        "study", help="run a replication study (plans on Dask) and write DIR/report.md",
        description="Run every cell of STUDY.yaml as a Dask task (an in-process LocalCluster "
        "on every core, or --scheduler), append one row per task to DIR/results.jsonl, skip "
        "cells already recorded, then write DIR/report.md with its figures.")
    p.add_argument("study", metavar="STUDY.yaml", help="study file (configs/studies/)")
    p.add_argument("--out", metavar="DIR", required=True, help="results directory (resumable)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="an existing Dask scheduler (default: a LocalCluster in this process)")
    p.add_argument("--workers", metavar="N", help="LocalCluster workers (default: every core)")
    p.add_argument("--seeds", metavar="A-B", help="override the study's seeds")
    p.add_argument("--population", metavar="N", help="override every budget's population")
    p.add_argument("--iterations", metavar="N", help="override every budget's iterations")
    p.add_argument("--repeats", metavar="N", help="override the docks' repeats")
    p.add_argument("--plans-only", action="store_true",
                   help="plans only: skip the study's dock tasks")
    p.add_argument("--retry-failed", action="store_true",
                   help="run the tasks recorded as failed again (a dock aborted by the load)")
    p.add_argument("--no-report", action="store_true", help="do not write DIR/report.md")
    p.set_defaults(func=run_study_command)


def _positive(text: str | None, option: str, maximum: int) -> int | None:
    if text is None:
        return None
    try:
        value = int(text)
    except ValueError:
        raise InputError(f"--{option}: expected an integer, got {text!r}") from None
    if not 1 <= value <= maximum:
        raise InputError(f"--{option}: must be in 1..{maximum}, got {value}")
    return value


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")


def run_study_command(args: argparse.Namespace) -> int:
    """Validate, run the missing cells, write the report, print a one-line summary."""
    from dockctl.host.study.study_file import (
        MAX_ITERATIONS,
        MAX_POPULATION,
        load_study,
        parse_seeds,
        with_overrides,
    )

    study = load_study(args.study)
    seeds = parse_seeds(args.seeds, "--seeds") if args.seeds is not None else None
    population = _positive(args.population, "population", MAX_POPULATION)
    if population is not None and population < 4:
        raise InputError(f"--population: must be >= 4, got {population}")
    iterations = _positive(args.iterations, "iterations", MAX_ITERATIONS)
    workers = _positive(args.workers, "workers", 1024)
    repeats = _positive(args.repeats, "repeats", 1000)
    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://")):
        raise InputError(f"--scheduler: expected tcp://HOST:PORT, got {args.scheduler!r}")
    out = Path(args.out)
    _check_out(out)
    study = with_overrides(study, seeds, population, iterations, repeats)
    cells = study.cells() + ([] if args.plans_only else study.dock_cells())
    if not cells:
        raise InputError(f"{args.study}: --plans-only and the study has no plans: nothing to run")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    run = _run_with_progress(cells, out, args.scheduler, workers, args.retry_failed)
    report = None
    if not args.no_report:
        from dockctl.host.study.report import write_report

        command = (shlex.join(["dockctl", "study", *sys.argv[2:]])
                   if sys.argv[1:2] == ["study"] else f"dockctl study {args.study}")
        report = write_report(study, out, command=command, docks=not args.plans_only)
    print(f"{run.total} tasks: {run.skipped} already recorded, {run.done} done, {run.failed} "
          f"failed, {run.refused} refused in {run.wall_s:.1f} s on {run.n_workers} workers; results "
          f"{out / 'results.jsonl'}" + (f"; report {report}" if report else ""))
    return 0


def _run_with_progress(cells, out: Path, scheduler: str | None, workers: int | None,
                       retry_failed: bool = False):
    from dockctl.host.study.runner import run_study
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    console = Console(stderr=True)
    with Progress(
        "[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
        TextColumn("failed {task.fields[failed]}"), TimeElapsedColumn(), TextColumn("ETA"),
        TimeRemainingColumn(), console=console, disable=not sys.stderr.isatty(),
    ) as bar:
        task = bar.add_task("study", total=len(cells), failed=0)

        def tick(done: int, failed: int, total: int) -> None:
            bar.update(task, completed=done + failed, failed=failed)

        return run_study(cells, out, scheduler=scheduler, n_workers=workers, progress=tick,
                         retry_failed=retry_failed)
