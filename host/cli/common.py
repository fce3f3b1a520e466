"""What the verbs that run the machine share: their options, configs, progress and alarms."""

from __future__ import annotations

import argparse
import sys
from contextlib import contextmanager

from dockctl.host.executor.commands import CommandRun
from dockctl.host.executor.config import load_machine_config
from dockctl.host.planning import load_mechanism
from dockctl.host.recording.live import add_live_argument
from dockctl.host.transport.bus import add_bus_arguments, bus_from_args


def add_machine_arguments(p: argparse.ArgumentParser, record: bool = True) -> None:
    """Bus, configuration files, the recording (``record``) and ``--json``."""
    add_bus_arguments(p)
    p.add_argument("--mechanism", metavar="FILE", help="mechanism YAML (default "
                   "configs/mechanism.yaml)")
    p.add_argument("--machine", metavar="FILE", help="machine YAML (default configs/machine.yaml)")
    p.add_argument("--drive-config", metavar="FILE",
                   help="virtual drive configuration (embedded backend only)")
    if record:
        p.add_argument("--record", metavar="PATH", help="MCAP recording (default "
                       "recordings/<UTC timestamp>-<verb>.mcap)")
        add_live_argument(p)
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def configs(args):
    """The mechanism and machine configurations named on the command line (or the defaults)."""
    return load_mechanism(args.mechanism), load_machine_config(args.machine)


@contextmanager
def progress_bar(description: str, total: float):
    """A rich progress bar on stderr (only on a terminal); yields ``tick(done, total)``."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=Console(stderr=True),
                  transient=True, disable=not sys.stderr.isatty()) as bar:
        task = bar.add_task(description, total=total)
        yield lambda done, _total=None: bar.update(task, completed=done)


def say(args, text: str) -> None:
    """A progress line on stderr (none with --json)."""
    if not args.json:
        print(text, file=sys.stderr, flush=True)


def alarm(text: str) -> None:
    """A line no operator may miss (a lift not held), on stderr even with --json."""
    print(f"dockctl: {text}", file=sys.stderr, flush=True)


def _stderr(text: str) -> None:
    print(text, file=sys.stderr)


def command_run(args, mech, cfg, bus=None) -> CommandRun:
    """Where and how this command runs, from its options."""
    return CommandRun(
        bus=bus_from_args(args) if bus is None else bus, cfg=cfg, mech=mech,
        say=lambda text: say(args, text), alarm=alarm, report=_stderr,
        record_path=getattr(args, "record", None), live=getattr(args, "live", None),
        command_line=tuple(sys.argv), drive_config=getattr(args, "drive_config", None))
