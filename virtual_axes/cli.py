"""``dockctl virtual-axes`` and ``python -m dockctl.virtual_axes``: host the eight drives on a bus.

    python -m dockctl.virtual_axes --interface udp_multicast \\
        --channel ff11:7079:7468:6f6e:6465:6d6f:6d63:6173 --port 43999
    dockctl virtual-axes --interface socketcan --channel vcan0 --config axes.yaml

Runs until SIGINT or SIGTERM, then stops the drives and closes the bus. Exit codes: 0 clean
stop, 1 the drive loop crashed (a bug: the traceback is logged, the process ends rather than
leave a silent bus), 2 bad configuration or bus arguments.
"""

from __future__ import annotations

import argparse
import os
import json
import logging
import signal
import sys
import threading
from pathlib import Path
from typing import Any

from dockctl.virtual_axes.drive_config import find_default_config
from dockctl.virtual_axes.drive_set import LOCAL_UDP_GROUP, DriveSet
from dockctl.virtual_axes.errors import VirtualAxesError
from dockctl.virtual_axes.runtime import LoopStats

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options shared by the dockctl plugin and ``python -m dockctl.virtual_axes``."""
    parser.add_argument(
        "--interface",
        default="udp_multicast",
        help="python-can interface (udp_multicast, socketcan, virtual, ...)",
    )
    parser.add_argument(
        "--channel",
        default=None,
        help=f"python-can channel (udp_multicast: {LOCAL_UDP_GROUP} only)",
    )
    parser.add_argument(
        "--port", type=int, default=None, help="udp_multicast port (required for udp_multicast)"
    )
    parser.add_argument("--bitrate", type=int, default=None, help="bitrate for real interfaces")
    parser.add_argument("--config", "--drive-config", dest="config", default=None,
                        help="YAML drive configuration (default: "
                        "./configs/virtual-drives.yaml, else the packaged one)")
    parser.add_argument(
        "--status-period-s",
        type=float,
        default=0.0,
        help="log loop statistics every this many seconds (0: never)",
    )
    parser.add_argument(
        "--stats-json",
        default=None,
        help="write the drive loop's statistics to this JSON file at exit",
    )


def bus_kwargs_from(args: argparse.Namespace) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"interface": args.interface}
    channel = args.channel
    if channel is None and args.interface == "udp_multicast":
        channel = LOCAL_UDP_GROUP
    if channel is not None:
        kwargs["channel"] = channel
    if args.port is not None:
        kwargs["port"] = args.port
    if args.bitrate is not None:
        kwargs["bitrate"] = args.bitrate
    return kwargs


def _raise_priority() -> str:
    """Real drives are never late: where the OS allows it the drive process runs at nice -10
    (its loop thread inherits it), so ordinary load on the machine does not starve the
    simulated firmware (docs/virtual_axes.md). With Linux autogroups a nice value only ranks
    threads within one session, so the session's autogroup is raised too (the drive process
    is meant to run as a session of its own, like a separate controller)."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, -10)
        got = "nice -10"
    except (AttributeError, OSError):
        return "normal priority (raising it is not permitted here)"
    if _set_autogroup_nice(-10):
        got += ", autogroup nice -10"
    return got


def _autogroup_nice() -> int | None:
    try:
        with open("/proc/self/autogroup") as f:
            return int(f.read().split()[-1])  # "/autogroup-286 nice 0"
    except (OSError, ValueError, IndexError):
        return None


def _set_autogroup_nice(nice: int) -> bool:
    try:
        with open("/proc/self/autogroup", "w") as f:
            f.write(str(nice))
        return True
    except OSError:
        return False


def run(args: argparse.Namespace) -> int:
    """Host the drives until SIGINT/SIGTERM."""
    stop = threading.Event()
    sys.setswitchinterval(0.0005)  # the drive thread must not wait 5 ms for the GIL
    old_group = _autogroup_nice()
    logger.info("drive process at %s", _raise_priority())

    def _on_signal(signum: int, frame: object) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, _on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            config = args.config or find_default_config()  # ./configs/, else packaged
            drive_set = DriveSet(bus_kwargs_from(args), config=config)
        except VirtualAxesError as err:
            print(f"virtual-axes: {err}", file=sys.stderr)
            return 2
        with drive_set:
            names = ", ".join(f"{n}=node {d.node_id}" for n, d in drive_set.drives.items())
            print(
                f"virtual-axes: {len(drive_set.drives)} drives on {bus_kwargs_from(args)}: {names}",
                file=sys.stderr,
                flush=True,
            )
            period = args.status_period_s
            while not stop.wait(period if period > 0 else 0.1):
                if drive_set.loop.crash_event.is_set():
                    err = drive_set.loop.crashed
                    print(
                        f"virtual-axes: the drive loop crashed ({type(err).__name__}: {err}); "
                        "stopping: the drives are no longer on the bus",
                        file=sys.stderr,
                        flush=True,
                    )
                    return 1
                if period > 0:
                    s = drive_set.stats()
                    logger.warning(
                        "ticks %d, frames rx %d tx %d, cpu %.1f %%",
                        s.drive_ticks,
                        s.frames_received,
                        s.frames_sent,
                        100.0 * s.cpu_s / max(s.wall_s, 1e-9),
                    )
            if args.stats_json and not write_stats(drive_set.stats(), args.stats_json):
                return 2
        print("virtual-axes: stopped", file=sys.stderr, flush=True)
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if old_group is not None and _autogroup_nice() != old_group:
            _set_autogroup_nice(old_group)  # the session the drives ran in, as it was


def summarise(stats: LoopStats) -> dict[str, Any]:
    """Loop statistics as a JSON-able dict (lateness percentiles in ms, CPU share)."""
    late = sorted(stats.lateness_s)

    def pct(q: float) -> float:
        return 1e3 * late[min(len(late) - 1, int(q * len(late)))] if late else float("nan")

    return {
        "drive_ticks": stats.drive_ticks,
        "wakeups": stats.wakeups,
        "frames_received": stats.frames_received,
        "frames_sent": stats.frames_sent,
        "own_frames_dropped": stats.own_frames_dropped,
        "frames_malformed": stats.frames_malformed,
        "send_errors": stats.send_errors,
        "clock_resyncs": stats.clock_resyncs,
        "lateness_p50_ms": pct(0.5),
        "lateness_p99_ms": pct(0.99),
        "lateness_max_ms": pct(1.0),
        "cpu_s": stats.cpu_s,
        "wall_s": stats.wall_s,
        "cpu_share": stats.cpu_s / max(stats.wall_s, 1e-9),
    }


def write_stats(stats: LoopStats, path: str) -> bool:
    """Write the statistics JSON; False (and one line on stderr) if the file cannot be written."""
    try:
        Path(path).write_text(json.dumps(summarise(stats), indent=1), encoding="utf-8")
    except OSError as err:
        print(f"virtual-axes: cannot write --stats-json {path}: {err}", file=sys.stderr)
        return False
    return True


def register(subparsers: argparse._SubParsersAction) -> None:
    """The ``dockctl virtual-axes`` sub-command (entry point ``dockctl.commands``)."""
    parser = subparsers.add_parser(
        "virtual-axes",
        help="run the eight virtual KYCT drives",
        description=__doc__.splitlines()[0],
    )
    add_arguments(parser)
    parser.set_defaults(func=run)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m dockctl.virtual_axes", description=__doc__.splitlines()[0]
    )
    add_arguments(parser)
    parser.add_argument("-v", "--verbose", action="count", default=0)
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    return run(args)
