"""``dockctl replay`` and ``dockctl compare``: look at recordings, send their frames again.

- ``dockctl replay FILE.mcap [--start-s S] [--end-s S] [--plot OUT.png] [--json]``: summary.
- ``dockctl replay FILE.mcap --can [--rate R] [--interface I --channel C --bitrate B]``: send
  the recorded tx frames onto a bus with their original timing scaled by R, like ``can.player``.
- ``dockctl replay FILE.mcap --execute [--rate R ≤ 1]``: stream the recorded setpoints to the
  drives again (needs the streaming executor; refused until it exists).
- ``dockctl replay FILE.mcap --live [HOST:PORT] [--rate R]``: serve the recording to Foxglove
  over WebSocket at its recorded pace (after the first viewer subscribes).
- ``dockctl replay FILE.mcap --export OUT.blf|.asc|.trc|.csv|.log``: the CAN frames as a log
  file of any format python-can writes.
- ``dockctl compare A.mcap B.mcap [--json]``: how two runs differ.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from typing import Any

from dockctl.host.errors import InputError
from dockctl.host.executor.can_replay import replay_can
from dockctl.host.recording import Recording, read_recording
from dockctl.host.recording.analysis import check_window, compare, summary
from dockctl.host.recording.channels import TOPIC_CAN, TOPIC_SCENE
from dockctl.host.recording.live import add_live_argument, advertise_file, play, start_live
from dockctl.host.cli.recording_text import format_compare, format_summary, json_text
from dockctl.host.recording.reader import ALL_TOPICS
from dockctl.host.transport.bus import resolve_bus

logger = logging.getLogger(__name__)

MAX_EXECUTE_RATE = 1.0
LIVE_DRAIN_S = 1.0


def _rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from err
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from err
    if not math.isfinite(value) or value < 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number ≥ 0 s, got {text}")
    return value


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``replay`` and ``compare`` sub-commands."""
    p = subparsers.add_parser(
        "replay", help="summarise, plot or replay a recording", description=__doc__.splitlines()[0]
    )
    p.add_argument("file", metavar="FILE.mcap", help="the recording")
    p.add_argument("--start-s", type=_seconds, help="window start, s since the first message")
    p.add_argument("--end-s", type=_seconds, help="window end, s since the first message")
    p.add_argument("--plot", metavar="OUT.png", help="write setpoint/feedback/error per joint")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_live_argument(p)
    p.add_argument("--live-wait-s", type=_seconds, default=60.0,
                   help="with --live: how long to wait for a viewer to subscribe (default 60)")
    p.add_argument("--export", metavar="OUT.blf", help="write the CAN frames as a CAN log "
                   "(.blf, .asc, .trc, .csv, .log: the format by suffix)")
    p.add_argument(
        "--rate",
        type=_rate,
        help="time scale of --can / --execute (default 1 = as recorded; "
        f"--execute needs ≤ {MAX_EXECUTE_RATE:g})",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--can", action="store_true", help="send the recorded tx frames onto a bus")
    mode.add_argument(
        "--execute", action="store_true", help="stream the recorded setpoints to the drives again"
    )
    bus = p.add_argument_group("bus (for --can and --execute; --execute default: embedded)")
    bus.add_argument(
        "--interface", help="python-can interface, e.g. socketcan, virtual, udp_multicast"
    )
    bus.add_argument("--channel", help="python-can channel, e.g. vcan0")
    bus.add_argument("--bitrate", type=int, help="bit rate (bit/s)")
    bus.add_argument("--port", type=int, help="udp_multicast port")
    ex = p.add_argument_group("--execute")
    ex.add_argument("--home", action="store_true", help="home first (always when embedded)")
    ex.add_argument("--record", metavar="PATH", help="recording of the new run")
    ex.add_argument("--mechanism", metavar="FILE", help="mechanism YAML")
    ex.add_argument("--machine", metavar="FILE", help="machine YAML")
    ex.add_argument("--drive-config", metavar="FILE", help="virtual drives (embedded only)")
    p.set_defaults(func=run_replay)

    c = subparsers.add_parser("compare", help="how two recordings differ")
    c.add_argument("a", metavar="A.mcap")
    c.add_argument("b", metavar="B.mcap")
    c.add_argument("--json", action="store_true", help="print the comparison as JSON")
    c.set_defaults(func=run_compare)


# -- replay -----------------------------------------------------------------------------------
def _check_mode_options(args: argparse.Namespace) -> None:
    """Refuse options that would be silently ignored; fill in the default rate."""
    if args.rate is not None and not (args.can or args.execute or args.live):
        raise InputError("--rate applies only to --can, --execute or --live")
    bus_options = [f"--{n}" for n in ("interface", "channel", "bitrate", "port")
                   if getattr(args, n)]
    if bus_options and not (args.can or args.execute):
        raise InputError(f"{', '.join(bus_options)} apply only to --can or --execute")
    if args.rate is None:
        args.rate = 1.0


def run_replay(args: argparse.Namespace) -> int:
    """Run ``dockctl replay``."""
    _check_mode_options(args)
    if args.execute and args.rate > MAX_EXECUTE_RATE:
        raise InputError(
            f"--rate {args.rate:g} is too fast for --execute: rate must be ≤ {MAX_EXECUTE_RATE:g} "
            "(a faster replay would exceed the recorded velocity/acceleration/jerk limits)"
        )
    if args.execute:
        rec = read_recording(args.file)
        check_window(rec, args.start_s, args.end_s)
        result = _execute(args, rec)
        print(json_text(result) if args.json else
              f"replayed {result['segments']} segment(s), {result['duration_s']:.2f} s at rate "
              f"{args.rate:g}; recording {result['recording']}")
        return 0
    if args.export:
        from dockctl.host.recording.canlog import check_export_path

        check_export_path(args.export)  # before anything is read or written
    if args.plot:
        from dockctl.host.recording.plot import check_plot_path

        args.plot = check_plot_path(args.plot)
    topics = None if (args.can or args.export) else _SUMMARY_TOPICS
    rec = read_recording(args.file, topics=topics)
    check_window(rec, args.start_s, args.end_s)
    result = summary(rec, args.start_s, args.end_s)
    if args.plot:
        from dockctl.host.recording.plot import plot_tracking

        result["plot"] = str(plot_tracking(rec, args.plot, args.start_s, args.end_s))
    if args.export:
        from dockctl.host.recording.canlog import export_frames

        result["export"] = export_frames(rec, args.export, args.start_s, args.end_s)
    if args.live:
        result["live"] = _serve_live(args)
    if args.can:
        result["can_replay"] = replay_can(rec, resolve_bus(
            args.interface, args.channel, args.bitrate, getattr(args, "port", None)),
            args.rate, args.start_s, args.end_s)
    if args.json:
        print(json_text(result))
    else:
        print(format_summary(result))
    return 0


def _execute(args: argparse.Namespace, rec: Recording) -> dict[str, Any]:
    """``--execute``: the recording checked (before any bus is opened), then streamed again."""
    from dockctl.host.cli.common import command_run, configs
    from dockctl.host.executor.commands import replay_command
    from dockctl.host.executor.replay import load_replay

    mech, cfg = configs(args)
    plan = load_replay(rec, mech, cfg.stream.period_s, float(args.rate), args.start_s,
                       args.end_s)
    result = replay_command(command_run(args, mech, cfg), plan, str(rec.path), args.home)
    result.check()
    return result.to_json()


_SUMMARY_TOPICS = tuple(t for t in ALL_TOPICS if t not in (TOPIC_CAN, TOPIC_SCENE))


def _serve_live(args: argparse.Namespace) -> dict[str, Any]:
    """``--live``: serve the file to Foxglove at its recorded pace once a viewer subscribes."""
    server = start_live(args.live)
    try:
        advertise_file(args.file, server)
        print(f"live: {server.url} (Foxglove: Open connection); waiting up to "
              f"{args.live_wait_s:g} s for a viewer", file=sys.stderr, flush=True)
        if not server.wait_for_viewer(args.live_wait_s):
            return {"url": server.url, "messages_sent": 0, "viewer": False}
        sent = play(args.file, server, args.rate)
        time.sleep(LIVE_DRAIN_S)  # the server's queues reach the viewer before it stops
        return {"url": server.url, "messages_sent": sent, "viewer": True}
    finally:
        server.close()


def run_compare(args: argparse.Namespace) -> int:
    """Run ``dockctl compare``."""
    a = read_recording(args.a, topics=_SUMMARY_TOPICS)
    b = read_recording(args.b, topics=_SUMMARY_TOPICS)
    result = compare(a, b)
    print(json_text(result) if args.json else format_compare(result))
    return 0
