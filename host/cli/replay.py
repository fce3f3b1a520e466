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
import json
import logging
import math
import sys
import time
from typing import Any

import can
from dockctl.host.errors import BusError, InputError
from dockctl.host.recording import Direction, Recording, read_recording
from dockctl.host.recording.analysis import check_window, compare, summary, window_mask
from dockctl.host.recording.channels import TOPIC_CAN, TOPIC_SCENE
from dockctl.host.recording.live import add_live_argument, advertise_file, play, start_live
from dockctl.host.recording.reader import ALL_TOPICS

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
        from dockctl.host.cli.machine import execute_recording

        rec = read_recording(args.file)
        check_window(rec, args.start_s, args.end_s)
        result = execute_recording(args, rec)
        print(_json(result) if args.json else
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
        result["can_replay"] = replay_can(rec, args)
    if args.json:
        print(_json(result))
    else:
        print(_format_summary(result))
    return 0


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


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _json(result: dict[str, Any]) -> str:
    return json.dumps(_clean(result), indent=2, allow_nan=False)


def _open_bus(args: argparse.Namespace) -> can.BusABC:
    """Open the bus named by --interface/--channel/--bitrate/--port or python-can's config.

    Raises:
        InputError: no bus named (--can replays onto a real or shared bus).
        BusError: the bus cannot be opened.
    """
    from dockctl.host.transport.bus import open_bus, resolve_bus

    config = resolve_bus(args.interface, args.channel, args.bitrate, getattr(args, "port", None))
    if config.embedded:
        raise InputError("--can needs a bus: --interface/--channel (or python-can's "
                         "configuration)")
    return open_bus(config)


def replay_can(rec: Recording, args: argparse.Namespace) -> dict[str, Any]:
    """Send the recorded tx frames in the window with their timing scaled by ``args.rate``.

    Returns:
        ``{"frames_sent": n, "duration_s": wall time}``.

    Raises:
        BusError: the bus cannot be opened or a send fails.
    """
    frames = [f for f in rec.can_frames if f.direction is Direction.TX]
    if args.start_s is not None or args.end_s is not None:
        import numpy as np

        times = np.array([f.log_time_ns for f in frames], dtype=np.int64)
        mask = window_mask(times, rec, args.start_s, args.end_s)
        frames = [f for f, keep in zip(frames, mask, strict=True) if keep]
    bus = _open_bus(args)
    sent = 0
    t_start = time.perf_counter()
    try:
        if frames:
            h0 = frames[0].host_time_s
            for frame in frames:
                due = t_start + (frame.host_time_s - h0) / args.rate
                delay = due - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                bus.send(frame.to_message())
                sent += 1
    except can.CanError as err:
        raise BusError(f"sending frame {sent + 1} of {len(frames)} failed: {err}") from err
    finally:
        bus.shutdown()
    return {"frames_sent": sent, "duration_s": time.perf_counter() - t_start, "rate": args.rate}


def _num(value: float | None, fmt: str = ".4g") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, fmt)


def _format_summary(r: dict[str, Any]) -> str:
    lines = [f"recording {r['path']}"]
    meta = r["metadata"]
    if meta:
        lines.append(
            f"  made by dockctl {meta.get('version', '?')} {meta.get('verb', '?')}"
            f" at {meta.get('started_utc', '?')}: {meta.get('command_line', '')}"
        )
    lines.append(f"  duration {r['duration_s']:.3f} s, {r['messages_read']} messages")
    if r["window_s"]:
        a, b = r["window_s"]
        lines.append(f"  window {_num(a)} s .. {_num(b) if b is not None else 'end'} s")
    if r["salvaged"]:
        lines.append(
            f"  SALVAGED: {r['salvage_reason']}; read {r['messages_read']} messages from "
            f"{r['bytes_read']} of {r['size_bytes']} bytes"
        )
    lines.append("channels:")
    lines += [f"  {topic:<18} {n:>8}" for topic, n in r["channels"].items()]
    track = r["tracking"]
    lines.append(f"tracking error (setpoint - feedback, {track['samples']} samples):")
    lines.append(f"  {'joint':<8} {'max |err|':>11} {'RMS':>11}")
    for field, s in track["error"].items():
        joint, unit = field.split("_")
        lines.append(
            f"  {joint:<8} {_num(s['max_abs']):>7} {unit:<3} {_num(s['rms']):>7} {unit:<3}"
        )
    lines.append(f"events ({len(r['events'])}):")
    for e in r["events"]:
        extra = [f"state={e['state']}"] if e["state"] else []
        extra += [f"joint={e['joint']}"] if e["joint"] else []
        tail = f" ({', '.join(extra)})" if extra else ""
        lines.append(f"  {e['t_s']:9.3f} s  {e['kind']:<8} {e['reason']}{tail}")
    if "plot" in r:
        lines.append(f"plot: {r['plot']}")
    if "export" in r:
        e = r["export"]
        lines.append(f"exported {e['frames']} frames to {e['path']}")
    if "live" in r:
        lv = r["live"]
        lines.append(f"live: {lv['messages_sent']} messages served on {lv['url']}"
                     + ("" if lv["viewer"] else " (no viewer subscribed)"))
    if "can_replay" in r:
        c = r["can_replay"]
        lines.append(
            f"sent {c['frames_sent']} tx frames in {c['duration_s']:.3f} s (rate {c['rate']:g})"
        )
    return "\n".join(lines)


# -- compare ----------------------------------------------------------------------------------
def run_compare(args: argparse.Namespace) -> int:
    """Run ``dockctl compare``."""
    a = read_recording(args.a, topics=_SUMMARY_TOPICS)
    b = read_recording(args.b, topics=_SUMMARY_TOPICS)
    result = compare(a, b)
    print(_json(result) if args.json else _format_compare(result))
    return 0


def _format_compare(r: dict[str, Any]) -> str:
    d = r["duration_s"]
    lines = [
        f"A {r['a']}",
        f"B {r['b']}",
        f"duration A {d['a']:.3f} s, B {d['b']:.3f} s, B - A {d['b_minus_a']:+.3f} s",
    ]
    for key in ("a", "b"):
        if r["salvaged"][key]:
            lines.append(f"  {key.upper()} was salvaged (truncated file)")
    lines.append(
        f"feedback difference A - B on a common time base ({r['common_samples']} samples):"
    )
    fa, fb, fd = (r["final_feedback"][k] for k in ("a", "b", "b_minus_a"))
    lines.append(
        f"  {'joint':<6} {'max |diff|':>10} {'RMS':>10} {'final A':>10} {'final B':>10}"
        f" {'B - A':>10}"
    )
    for field, s in r["feedback_difference"].items():
        joint, unit = field.split("_")
        lines.append(
            f"  {joint:<6} {_num(s['max_abs']):>10} {_num(s['rms']):>10} {_num(fa[field]):>10}"
            f" {_num(fb[field]):>10} {_num(fd[field]):>10} {unit}"
        )
    for key, title in (("events_only_in_a", "only in A"), ("events_only_in_b", "only in B")):
        events = r[key]
        lines.append(f"events {title} ({len(events)}):")
        for e in events:
            joint = f" joint={e['joint']}" if e["joint"] else ""
            state = f" state={e['state']}" if e["state"] else ""
            count = f" ×{e['count']}" if e["count"] > 1 else ""
            lines.append(f"  {e['kind']:<8} {e['reason']}{state}{joint}{count}")
    return "\n".join(lines)
