"""Docks completed out of N, idle or under the load these machines really have.

Each dock is a real ``dockctl dock`` in its own process, either embedded (the virtual drives in
the dock's process) or across processes (``python -m dockctl.virtual_axes`` on udp_multicast,
the interface-local group, a port of its own). ``--load`` adds, for the whole run: three CPU
hogs (``python -c 'while True: pass'``), a passive bus logger (``python -m can.logger`` on the
same group, cross-process only) and ``dockctl status`` from another process every 2 s.

From each dock's recording: the stream margin (p1 and minimum of ``/stream/health``), the
receive backlog (p99 and maximum) and, for aborted docks, the reason. Times come from the
recordings, not from this script's clock.

    python benchmarks/bench_docks.py --docks 10 [--cross-process] [--load] [--json OUT]
    python benchmarks/bench_docks.py --docks 20 --cross-process --estop [--load]

``--estop``: each dock is stopped mid-move by ``dockctl estop`` from another process (2 s after
the dock prints "docking:", then ``dockctl reset`` before the next). The e-stop latency is read
from the dock's recording (the "all drives stopped" event: the e-stop frame's send stamp to the
last drive's EMCY 0x9000, on frame timestamps) and from ``estop --json`` (its own frame to the
last acknowledgement).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from dockctl.host.recording import read_recording
from dockctl.protocol.emcy import EmcyCode
from dockctl.protocol.frames import Emcy

GROUP = "ff11:7079:7468:6f6e:6465:6d6f:6d63:6173"
#: every dock homes first (``--home``), so each starts at the zero pose (478, 143, 1215, 0, 0, 0);
#: the docks alternate between two goals, neither of them that pose
GOALS = ("480,144,1216,0,0.1,0", "476,142,1214,0,-0.1,0")
#: --estop: zero pose +- (40, 12, 6) mm, a move of about 6 s, so the e-stop 2 s after "docking:"
#: comes mid-move
ESTOP_GOALS = ("518,155,1221,0,0,0", "438,131,1209,0,0,0")
PLAN = ["--select", "fastest", "--population", "30", "--iterations", "20"]


def _dockctl(*args: str) -> list[str]:
    return [sys.executable, "-m", "dockctl.host", *args]


def _start_load(bus_args: list[str], out: Path, cross: bool) -> list[subprocess.Popen]:
    """The load, each program in a session of its own, as if started from other terminals
    (with Linux autogroups that is what decides the CPU shares: docs/testing.md)."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"],
                              start_new_session=True) for _ in range(3)]
    if cross:
        port = bus_args[bus_args.index("--port") + 1]
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "can.logger", "-i", "udp_multicast", "-c", GROUP,
             "--bus-kwargs", f"port={port}", "-f", str(out / "bus.log")],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        procs.append(subprocess.Popen(
            [sys.executable, "-c",
             "import subprocess, sys, time\n"
             "while True:\n"
             f"    subprocess.run({_dockctl('status', *bus_args)!r}, capture_output=True)\n"
             "    time.sleep(2)\n"], start_new_session=True))
    return procs


def _stream_health(path: Path) -> list[dict]:
    """Every ``/stream/health`` sample of a recording (salvaging a torn file)."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    topics: dict[int, str] = {}
    out = []
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message) and topics.get(record.channel_id) == \
                        "/stream/health":
                    out.append(json.loads(record.data))
        except Exception:  # a torn file: keep what was read  # noqa: BLE001
            pass
    return out


def _health(path: Path) -> dict:
    rec = read_recording(path)
    health = _stream_health(path)
    out: dict = {"salvaged": rec.salvaged}
    # per stream (motion time restarts), only while slots were still to send: once END is
    # sent the drives run down what they hold, as planned
    streams, current = [], []
    for h in health:
        if current and h["motion_time_s"] < current[-1]["motion_time_s"]:
            streams.append(current)
            current = []
        current.append(h)
    streams.append(current)
    margins = np.array([h["stream_margin_s"] for s in streams if s
                        for h in s if h["sent_slot"] < max(x["sent_slot"] for x in s)
                        and isinstance(h.get("stream_margin_s"), (int, float))])
    backlog = np.array([h["receive_backlog_s"] for h in health])
    if margins.size:
        out.update(margin_p1_s=float(np.percentile(margins, 1)), margin_min_s=float(margins.min()))
    if backlog.size:
        out.update(backlog_p99_s=float(np.percentile(backlog, 99)),
                   backlog_max_s=float(backlog.max()))
    out["estops"] = [e.reason for e in rec.events if e.kind == "estop"]
    return out


def _estop_latencies(rec_path: Path) -> list[float]:
    """E-stop latencies in one dock's recording, ms: those the dock timed itself (its own e-stop
    frame to the last drive's EMCY 0x9000), and for an e-stop another process sent, the same
    span read from the recorded frames (bus stamps of the dock's socket): the first
    ``000#80..`` frame received to the last node's first EMCY 0x9000 after it."""
    rec = read_recording(rec_path)
    own = [float(e.fields["latency_ms"]) for e in rec.events if e.kind == "estop"
           and e.reason.startswith("all drives stopped")
           and (e.fields or {}).get("latency_ms") is not None]
    if own:
        return own
    frames = [f for f in rec.can_frames if f.bus_time_s]
    t_estop = next((f.bus_time_s for f in frames if f.arbitration_id == 0x000
                    and f.direction.value == "rx" and f.data[:1] == b"\x80"), None)
    if t_estop is None:
        return []
    first: dict[int, float] = {}
    for f in frames:
        if 0x81 <= f.arbitration_id <= 0x88 and f.bus_time_s >= t_estop and f.dlc == 8:
            if Emcy.decode(f.arbitration_id, f.data).code == EmcyCode.NETWORK_ESTOP:
                first.setdefault(f.arbitration_id, f.bus_time_s)
    if len(first) < 8:
        return []
    return [1000.0 * (max(first.values()) - t_estop)]


def _dock_with_estop(bus: list[str], goal: str, rec: Path, out: Path, k: int) -> dict:
    """A dock stopped by ``dockctl estop`` from another process 2 s after "docking:"."""
    err_path = out / f"dock{k}.err"
    with open(err_path, "w") as err:
        b = subprocess.Popen(_dockctl("dock", "--home", "--goal", goal, *PLAN, *bus, "--record",
                                      str(rec)), stdout=subprocess.DEVNULL, stderr=err)
        deadline = time.monotonic() + 240
        while b.poll() is None and time.monotonic() < deadline:
            if "docking:" in err_path.read_text(errors="replace"):
                break
            time.sleep(0.05)
        time.sleep(2.0)
        c = subprocess.run(_dockctl("estop", *bus, "--json"), capture_output=True, text=True,
                           timeout=60)
        rc = b.wait(120)
    row: dict = {"rc": rc, "estop_rc": c.returncode}
    try:
        row["estop_cli_latency_ms"] = json.loads(c.stdout)["latency_ms"]
    except (ValueError, KeyError, TypeError):
        row["estop_cli_latency_ms"] = None
    if rec.exists():
        row["estop_recorded_latency_ms"] = _estop_latencies(rec)
    subprocess.run(_dockctl("reset", *bus), capture_output=True, timeout=60)
    return row


def run(docks: int, cross: bool, load: bool, estop: bool = False) -> dict:
    out = Path(tempfile.mkdtemp(prefix="bench-docks-"))
    port = str(random.Random(os.getpid()).randint(20000, 60000))
    bus = ["--interface", "udp_multicast", "--port", port] if cross else []
    axes = None
    if cross:
        axes = subprocess.Popen([sys.executable, "-m", "dockctl.virtual_axes", "--interface",
                                 "udp_multicast", "--channel", GROUP, "--port", port],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)  # a controller of its own
        time.sleep(2.0)
    loads = _start_load(bus, out, cross) if load else []
    rows = []
    try:
        for k in range(docks):
            rec = out / f"dock{k}.mcap"
            goal = (ESTOP_GOALS if estop else GOALS)[k % 2]
            t0 = time.monotonic()
            if estop:
                row = {"dock": k, **_dock_with_estop(bus, goal, rec, out, k),
                       "wall_s": time.monotonic() - t0}
                rows.append(row)
                print(json.dumps(row), flush=True)
                continue
            r = subprocess.run(_dockctl("dock", "--home", "--goal", goal, *PLAN, *bus,
                                        "--record", str(rec), "--json"),
                               capture_output=True, text=True, timeout=300)
            row = {"dock": k, "rc": r.returncode, "wall_s": time.monotonic() - t0,
                   "why": r.stderr.strip().splitlines()[-1] if r.returncode else None}
            if rec.exists():
                row.update(_health(rec))
            rows.append(row)
            print(json.dumps(row), flush=True)
    finally:
        for p in loads + ([axes] if axes else []):
            p.terminate()
        for p in loads + ([axes] if axes else []):
            p.wait(timeout=10)
    done = sum(1 for r in rows if r["rc"] == (3 if estop else 0))
    out_doc = {"docks": docks, "completed": done, "cross_process": cross, "load": load,
               "load_average": os.getloadavg(), "rows": rows}
    if estop:
        lat = np.array([v for r in rows for v in r.get("estop_recorded_latency_ms", [])])
        cli = np.array([r["estop_cli_latency_ms"] for r in rows
                        if r.get("estop_cli_latency_ms") is not None])
        for key, a in (("recorded", lat), ("estop_cli", cli)):
            if a.size:
                out_doc[f"{key}_latency_ms"] = {"n": int(a.size), "p50": float(np.median(a)),
                                                "p99": float(np.percentile(a, 99)),
                                                "max": float(a.max())}
    return out_doc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--docks", type=int, default=10)
    ap.add_argument("--cross-process", action="store_true")
    ap.add_argument("--load", action="store_true")
    ap.add_argument("--estop", action="store_true",
                    help="stop each dock by dockctl estop from another process (cross-process)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    if args.estop and not args.cross_process:
        ap.error("--estop needs --cross-process (another process sends the e-stop)")
    result = run(args.docks, args.cross_process, args.load, args.estop)
    for key in ("recorded_latency_ms", "estop_cli_latency_ms"):
        if key in result:
            print(f"e-stop latency ({key}): {result[key]}")
    print(f"{result['completed']} of {result['docks']} docks "
          f"{'stopped by the e-stop as asked' if args.estop else 'completed'} "
          f"({'cross-process' if args.cross_process else 'embedded'}, "
          f"{'under load' if args.load else 'idle'}; load average {result['load_average']})")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
