"""``dockctl home | jog | dock | estop | reset | status``: the verbs that move the machine.

With no bus options the virtual axes run embedded in this process (fresh drives every time:
``dock`` and ``jog`` home them first). With a shared bus (udp_multicast on the interface-local
group, vcan, real hardware) the drives keep their state between commands and ``dockctl estop``
goes straight onto the bus from any terminal.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from dockctl.host.cli.args import parse_choice, parse_float, parse_int, parse_pose
from dockctl.host.devices.state import MachineState
from dockctl.host.errors import BusError, InputError, MotionAborted
from dockctl.host.executor.config import load_machine_config
from dockctl.host.executor.dock import (
    ALGORITHMS,
    POSE_KEYS,
    DockRequest,
    PlannerSettings,
    bring_up,
    dock,
)
from dockctl.host.executor.operations import (
    POSE_AXES,
    home,
    jog_joint,
    jog_pose,
    measured_pose,
)
from dockctl.host.executor.hold import hold_summary
from dockctl.host.executor.sections import DOCK_SELECT
from dockctl.host.executor.session import Session
from dockctl.host.planning import Pose, check_reachable, load_mechanism, load_scenario
from dockctl.host.planning.output import load_plan
from dockctl.host.planning.pace import Margins
from dockctl.host.recording import (
    RecordingError,
    RecordingMetadata,
    default_recording_path,
)
from dockctl.host.recording.live import add_live_argument, open_live_recording
from dockctl.host.transport.bus import add_bus_arguments, bus_from_args, open_bus
from dockctl.host.transport.bus_clock import wall_time_s
from dockctl.host.transport.link import CanLink
from dockctl.protocol.joints import JOINT_NAMES, JOINTS

logger = logging.getLogger(__name__)

#: Upper bounds of the planner options (a population of 1e9 is a typo, not a plan).
MAX_POPULATION = 5000
MAX_ITERATIONS = 20000
#: An executed replay at less than 1 % of the recorded speed is a typo, not a test.
MIN_REPLAY_RATE = 0.01
MAX_REPLAY_SLOTS = 2_000_000
#: how long ``estop`` listens for the drives' acknowledgements (EMCY, heartbeat period 0.1 s)
ESTOP_ACK_WINDOW_S = 0.3


def _common(p: argparse.ArgumentParser, record: bool = True) -> None:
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


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add home, jog, dock, estop, reset and status."""
    p = subparsers.add_parser("home", help="home the joints (CiA 402 homing), then go to zero")
    p.add_argument("--joints", metavar="J1,J5,...", help="only these joints (pairs are added "
                   "while a segment is mounted)")
    _common(p)
    p.set_defaults(func=run_home)

    p = subparsers.add_parser("jog", help="jerk-limited pose jog, or one joint with --unloaded")
    p.add_argument("axis", help="x, y, z (mm), yaw, pitch, roll (deg), or J1..J8 with --unloaded")
    p.add_argument("delta", help="distance, mm or deg (e.g. +2, -0.5)")
    p.add_argument("--unloaded", action="store_true", help="move one joint alone (no segment)")
    p.add_argument("--home", action="store_true", help="home first")
    _common(p)
    p.set_defaults(func=run_jog)

    p = subparsers.add_parser("dock", help="plan from the measured pose, stream, verify")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--goal", metavar="X,Y,Z,A,B,G", help="goal pose, mm and deg")
    src.add_argument("--scenario", metavar="FILE", help="scenario YAML: approach start_pose, "
                     "then dock to goal_pose")
    src.add_argument("--plan", metavar="DIR", help="a plan written by dockctl plan")
    src.add_argument("--goal-from", metavar="FILE", help="measurement file (docs/fitting.md): "
                     "dock to the fitted standoff pose, then insert slowly to contact")
    p.add_argument("--home", action="store_true", help="home first (always when embedded)")
    p.add_argument("--algorithm", default="lcssa", help="lcssa (default), ssa or nsga2")
    p.add_argument("--population", metavar="N", help="default: configs/machine.yaml planning")
    p.add_argument("--iterations", metavar="N", help="default: configs/machine.yaml planning")
    p.add_argument("--seed", default="0", metavar="N")
    p.add_argument("--t-max-s", metavar="S", help="upper time bound, s (default: "
                   "configs/machine.yaml planning.t_max_s = 100)")
    p.add_argument("--select", choices=DOCK_SELECT, help="margins: the fastest trajectory "
                   "within configs/machine.yaml planning's fractions of every limit (default); "
                   "average: the paper's average-optimal point; fastest: at the limits")
    _common(p)
    p.set_defaults(func=run_dock)

    p = subparsers.add_parser("estop", help="e-stop every drive now (one NMT broadcast)")
    add_bus_arguments(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run_estop)

    p = subparsers.add_parser("reset", help="leave E-STOP: NMT start, clear faults, disable")
    _common(p, record=False)
    p.set_defaults(func=run_reset)

    p = subparsers.add_parser("status", help="NMT and CiA 402 state, homed, position, faults "
                              "(listens only: sends nothing)")
    p.add_argument("--query", action="store_true", help="also read the drives by SDO (for "
                   "drives in PRE-OPERATIONAL, which send no PDOs); no host heartbeat")
    _common(p, record=False)
    p.set_defaults(func=run_status)


# ---- helpers -----------------------------------------------------------------------------
def _configs(args):
    mech = load_mechanism(args.mechanism)
    cfg = load_machine_config(args.machine)
    return mech, cfg


def _open_recording(args, verb: str, cfg, mech, notes: dict):
    path = Path(args.record) if getattr(args, "record", None) else default_recording_path(verb)
    meta = RecordingMetadata(verb=verb, config={"machine": cfg, "mechanism": mech},
                             command_line=tuple(sys.argv), notes=notes)
    # --live: the same channels to a Foxglove viewer (the server starts first: a busy port is
    # exit 4 before any file or motion); a slow viewer never delays the recorder
    return open_live_recording(path, meta, getattr(args, "live", None))


@contextmanager
def _progress_bar(description: str, total: float):
    """A rich progress bar on stderr (only on a terminal); yields ``tick(done, total)``."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=Console(stderr=True),
                  transient=True, disable=not sys.stderr.isatty()) as bar:
        task = bar.add_task(description, total=total)
        yield lambda done, _total=None: bar.update(task, completed=done)


def _say(args, text: str) -> None:
    if not args.json:
        print(text, file=sys.stderr, flush=True)


def _alarm(text: str) -> None:
    """A line no operator may miss (a lift not held), on stderr even with --json."""
    print(f"dockctl: {text}", file=sys.stderr, flush=True)


def _session(args, bus, cfg, mech, rec) -> Session:
    s = Session(bus, cfg, mech, rec, backend_config=getattr(args, "drive_config", None))
    s.alarm = _alarm
    return s


def _bring_up(session: Session, args, want_home: bool) -> None:
    bring_up(session, want_home, say=lambda text: _say(args, text))


def _positions_dict(values) -> dict[str, float]:
    return {f"{j.name}_{j.unit}": float(v) for j, v in zip(JOINTS, values, strict=True)}


class _recording:
    """Close the recording however the command ends, never masking why it ended.

    A recording error (a full disk) while a motion is being aborted is reported on its own
    line first and the abort (exit 3) stays the last line; after a command that finished, the
    result is printed first and the recording error comes after it (:meth:`check`, exit 2).
    """

    def __init__(self, rec) -> None:
        self.rec = rec
        self.path = str(rec.path)
        self.error: RecordingError | None = None

    def __enter__(self) -> _recording:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.rec.close()
        except RecordingError as err:
            if exc is not None:
                print(f"dockctl: {err}", file=sys.stderr)
            else:
                self.error = err
        if exc is not None and not sum(self.rec.message_counts().values()):
            # refused before anything was recorded (no bus, bad port): leave no empty file
            Path(self.rec.path).unlink(missing_ok=True)

    def check(self) -> None:
        """Raise the recording's error, if it had one."""
        if self.error is not None:
            raise self.error


# ---- verbs -------------------------------------------------------------------------------
def run_home(args) -> int:
    mech, cfg = _configs(args)
    joints = None
    if args.joints:
        names = [s.strip().upper() for s in args.joints.split(",") if s.strip()]
        bad = [n for n in names if n not in JOINT_NAMES]
        if bad or not names:
            raise InputError(f"--joints {args.joints!r}: unknown joint(s) {', '.join(bad)} "
                             "(J1..J8)")
        joints = [JOINT_NAMES.index(n) for n in names]
    bus = bus_from_args(args)
    rec = _open_recording(args, "home", cfg, mech, {"bus": bus.describe()})
    with _recording(rec) as guard:
        with _session(args, bus, cfg, mech, rec) as s:
            s.connect()
            s.enable()
            done = home(s, joints, progress=lambda t: _say(args, t))
            positions = s.axes.positions()
    out = {"homed": done, "positions": _positions_dict(positions), "recording": guard.path}
    print(json.dumps(out) if args.json else
          f"homed {', '.join(done)}; recording {guard.path}")
    guard.check()
    return 0


def run_jog(args) -> int:
    mech, cfg = _configs(args)
    delta = parse_float(args.delta, "delta", above=-1e9)
    axis = args.axis.strip()
    joint = None
    if args.unloaded:
        if axis.upper() not in JOINT_NAMES:
            raise InputError(f"jog --unloaded needs a joint J1..J8, got {axis!r}")
        joint = JOINT_NAMES.index(axis.upper())
        if cfg.segment_mounted:
            raise InputError(f"jog {axis.upper()} --unloaded refused: configuration says a "
                             "segment is mounted (segment_mounted: true)")
    elif axis.lower() not in POSE_AXES:
        raise InputError(f"unknown jog axis {axis!r}: x, y, z (mm), yaw, pitch, roll (deg); "
                         "a single joint needs --unloaded")
    else:
        tol = cfg.tolerances
        limit = tol.jog_max_mm if POSE_AXES[axis.lower()] < 3 else tol.jog_max_deg
        if abs(delta) > limit:  # before anything moves (homing included)
            raise InputError(f"jog {axis} {delta:g}: beyond the jog limit ±{limit:g} "
                             "(configs/machine.yaml tolerances)")
    bus = bus_from_args(args)
    rec = _open_recording(args, "jog", cfg, mech, {"bus": bus.describe()})
    with _recording(rec) as guard:
        with _session(args, bus, cfg, mech, rec) as s:
            _bring_up(s, args, args.home)
            if s.machine.state is not MachineState.HOMED:
                raise MotionAborted("jog refused: machine is not homed (run dockctl home)")
            if joint is not None:
                jog_joint(s, joint, delta)
            else:
                jog_pose(s, axis.lower(), delta)
            pose, _ = measured_pose(s)
            positions = s.axes.positions()
    out = {"pose": pose.as_array().tolist(), "positions": _positions_dict(positions),
           "recording": guard.path}
    print(json.dumps(out) if args.json else f"jog done: pose {pose}; recording {guard.path}")
    guard.check()
    return 0


def _planner_settings(args, cfg) -> PlannerSettings:
    """The dock's planner settings, every value checked before anything starts."""
    settings = PlannerSettings(
        algorithm=parse_choice(args.algorithm, "algorithm", ALGORITHMS),
        population=cfg.planning.population if args.population is None else
        parse_int(args.population, "population", 4, MAX_POPULATION),
        iterations=cfg.planning.iterations if args.iterations is None else
        parse_int(args.iterations, "iterations", 1, MAX_ITERATIONS),
        seed=parse_int(args.seed, "seed", 0, 2**32 - 1),
        t_max_s=cfg.planning.t_max_s if args.t_max_s is None else
        parse_float(args.t_max_s, "t-max-s", above=0.0, maximum=3600.0),
        select=cfg.planning.select if args.select is None else args.select,
        margins=Margins(velocity=cfg.planning.velocity_fraction,
                        accel=cfg.planning.accel_fraction, jerk=cfg.planning.jerk_fraction))
    _check_time_bound(settings.t_max_s)
    return settings


def _check_time_bound(t_max_s: float) -> None:
    """A time bound no trajectory of the planner's layout fits in is bad input (exit 2),
    found here rather than after homing: every span lasts at least ``dt_min_s``."""
    from dockctl.host.planning.problem import PlannerOptions
    from dockctl.host.planning.trajectory import Layout

    options = PlannerOptions(t_max_s=max(t_max_s, 1.0))
    spans = Layout(options.n_free).n_spans
    shortest = spans * options.dt_min_s
    if t_max_s <= shortest:
        raise InputError(f"--t-max-s {t_max_s:g}: no trajectory fits (its {spans} spans last "
                         f"at least {options.dt_min_s:g} s each: {shortest:g} s); give more "
                         f"than {shortest:g} s")


def _dock_request(args, mech, cfg) -> DockRequest:
    """Everything ``dock`` was asked, parsed and checked (reach included): exit 2 otherwise."""
    start = loaded = None
    if args.scenario:
        scenario = load_scenario(args.scenario)
        goal, start = scenario.goal_pose, scenario.start_pose
    elif args.plan:
        loaded = load_plan(args.plan)
        goal = Pose.from_sequence([loaded.document["goal_pose"][k] for k in POSE_KEYS])
    else:
        goal = parse_pose(args.goal, "goal")
    planner = _planner_settings(args, cfg)
    check_reachable(mech, goal.as_array()[None, :], "goal")
    if start is not None:
        check_reachable(mech, start.as_array()[None, :], "start")
    return DockRequest(goal=goal, planner=planner, start=start, plan=loaded, home=args.home)


def _run_dock_from_fit(args, mech, cfg) -> int:
    """``dock --goal-from FILE``: fit first (refusals exit 2 before the bus opens)."""
    from dockctl.host.configuration.files import find_config
    from dockctl.host.executor.fit_dock import FitDockRequest, dock_from_fit, fit_options
    from dockctl.host.fitting import dock_from_measurement

    planner = _planner_settings(args, cfg)
    measurement = find_config(f"measurements/{Path(args.goal_from).name}", args.goal_from,
                              option="goal-from").path  # as given, ./configs/, packaged
    fit, poses = dock_from_measurement(measurement, mech, fit_options(cfg.fitting))
    bus = bus_from_args(args)
    rec = _open_recording(args, "dock", cfg, mech, {"bus": bus.describe(),
                                                     "goal_from": str(args.goal_from)})
    with _recording(rec) as guard:
        with _session(args, bus, cfg, mech, rec) as s:
            summary = dock_from_fit(s, FitDockRequest(fit, poses, planner, args.home),
                                    say=lambda text: _say(args, text), bar=_progress_bar)
    out = dict(summary.to_json(), recording=guard.path)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"dock done: {out['dock_time_s']:.2f} s to the standoff pose, "
              f"{out['insertion_time_s']:.2f} s insertion")
        print("final pose error: " + ", ".join(
            f"{k} {v:+.4f}" for k, v in out["final_pose_error"].items()))
        print(f"recording: {guard.path}")
    guard.check()
    return 0


def run_dock(args) -> int:
    mech, cfg = _configs(args)
    if args.goal_from:
        return _run_dock_from_fit(args, mech, cfg)
    request = _dock_request(args, mech, cfg)
    bus = bus_from_args(args)
    rec = _open_recording(args, "dock", cfg, mech, {"bus": bus.describe(),
                                                     "goal_pose": request.goal.as_array().tolist()})
    with _recording(rec) as guard:
        with _session(args, bus, cfg, mech, rec) as s:
            summary = dock(s, request, say=lambda text: _say(args, text), bar=_progress_bar)
    out = dict(summary.to_json(), recording=guard.path)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"dock done in {out['total_time_s']:.2f} s (planned {out['planned_time_s']:.2f} s)")
        print("max following error: " + ", ".join(
            f"{k} {v:.4f}" for k, v in out["max_following_error"].items()))
        print("final pose error: " + ", ".join(
            f"{k} {v:+.4f}" for k, v in out["final_pose_error"].items()))
        print(f"recording: {guard.path}")
    guard.check()
    return 0


def run_estop(args) -> int:
    """Send the e-stop frame; on a shared bus, report which drives acknowledged (none: exit 4)."""
    bus = bus_from_args(args)
    if bus.embedded:
        mech, cfg = load_mechanism(), load_machine_config()
        with Session(bus, cfg, mech, None) as s:
            s.alarm = _alarm
            s.connect(check_latch=False)
            s.safety.trip("operator e-stop (dockctl estop)")
            latency = s.estop_reaction()
            verdicts = s.stop_verdicts
        out = {"sent": True, "latency_ms": latency * 1000, "bus": "embedded",
               "joints": {v.joint: v.to_json() for v in verdicts},
               "after_stop": hold_summary(verdicts)}
    else:
        acks, stopped = _estop_on_shared_bus(bus)
        out = {"sent": True, "acknowledged_nodes": sorted(set(acks) | set(stopped)),
               "bus": bus.describe(),
               "latency_ms": max(acks.values()) * 1000 if acks else None}
        if not out["acknowledged_nodes"]:
            raise BusError(f"E-STOP sent on {bus.describe()}, but no drive acknowledged it "
                           f"within {ESTOP_ACK_WINDOW_S:g} s (no EMCY 0x9000, no "
                           "PRE-OPERATIONAL heartbeat): check the bus and the drives")
    if args.json:
        print(json.dumps(out))
    else:
        lat = out.get("latency_ms")
        # the quick stop acknowledged (EMCY 0x9000) is not a verified standstill: only the
        # host that owns the drives watches their feedback afterwards
        print("E-STOP sent" + (f"; quick stop acknowledged in {lat:.1f} ms" if lat else "")
              + (f" by nodes {out['acknowledged_nodes']}"
                 if "acknowledged_nodes" in out else "")
              + (f"; after the stop: {out['after_stop']}" if out.get("after_stop") else ""))
    return 0


def _estop_on_shared_bus(bus) -> tuple[dict[int, float], set[int]]:
    """Send ``000#8000`` and listen: the nodes that answered with EMCY 0x9000 (s after the
    frame, by frame timestamps) and those whose next heartbeat said PRE-OPERATIONAL (a drive
    whose power stage was off sends no EMCY, docs/protocol.md §11)."""
    from dockctl.protocol import emcy
    from dockctl.protocol.errors import DecodeError
    from dockctl.protocol.frames import ESTOP, Heartbeat, NmtState

    link = CanLink(open_bus(bus))
    acks: dict[int, float] = {}
    stopped: set[int] = set()
    sent_s = wall_time_s()

    def on_emcy(can_id, data, frame_s):
        try:
            report = emcy.decode(can_id, bytes(data))
        except DecodeError:
            return
        if report.code is emcy.EmcyCode.NETWORK_ESTOP and frame_s >= sent_s:
            acks.setdefault(report.node_id, max(0.0, frame_s - sent_s))

    def on_heartbeat(can_id, data, frame_s):
        try:
            beat = Heartbeat.decode(can_id, bytes(data))
        except DecodeError:
            return
        if beat.state is NmtState.PRE_OPERATIONAL and frame_s >= sent_s:
            stopped.add(beat.node_id)
    try:
        for n in range(1, 128):
            link.subscribe(0x80 + n, on_emcy)
            link.subscribe(0x700 + n, on_heartbeat)
        sent_s = wall_time_s()
        link.send_message(*ESTOP.encode())
        time.sleep(ESTOP_ACK_WINDOW_S)
    finally:
        link.close()
    return acks, stopped


def run_reset(args) -> int:
    mech, cfg = _configs(args)
    with _session(args, bus_from_args(args), cfg, mech, None) as s:
        drives = s.reset()
    if args.json:
        print(json.dumps({"reset": True, "drives": [d.to_json() for d in drives]}))
    else:
        for d in drives:
            print(d.line())
        print("reset done: e-stop latch cleared on every drive; lifts holding; enable with any "
              "motion command")
    return 0


def run_status(args) -> int:
    """Status of every drive: listened (passive, default) or read by SDO (``--query``)."""
    from dockctl.host.executor.status import status_report

    mech, cfg = _configs(args)
    with _session(args, bus_from_args(args), cfg, mech, None) as s:
        report = status_report(s.axes, s.mech, query=args.query)
    if args.json:
        print(json.dumps(report.to_json()))
        return 0
    for d in report.drives:
        pos = "?" if d.position is None else f"{d.position:.4f} {d.unit}"
        homed = "?" if d.homed is None else ("homed" if d.homed else "un-homed")
        print(f"{d.joint} node {d.node_id}: NMT {d.nmt}, {d.cia402 or 'state unknown'}, "
              f"{homed}, position {pos}, last fault {d.last_fault or '?'}")
    if report.support_span_error_mm is not None:
        print(f"support span error {report.support_span_error_mm:+.3f} mm")
    if any(d.source == "none" for d in report.drives):
        print("drives in PRE-OPERATIONAL send no PDOs: --query reads them by SDO")
    if report.other_master:
        print(f"another host is driving the bus ({report.other_master})")
    return 0


def execute_recording(args, rec) -> dict:
    """``dockctl replay FILE --execute``: parse, let the executor verify and stream, report.

    Everything the recording holds is checked before any bus is opened
    (:func:`dockctl.host.executor.replay.load_replay`): a foreign or truncated recording, or
    setpoints that break a limit or do not end at rest, are refused (exit 2) before homing.

    Raises:
        InputError: the recording or the options refused, or the machine not at the start.
        MotionAborted: not homed, or E-STOP during the replay.
    """
    from dockctl.host.executor.replay import execute_replay, load_replay

    mech, cfg = _configs(args)
    plan = load_replay(rec, mech, cfg.stream.period_s, float(args.rate), args.start_s,
                       args.end_s)
    bus = bus_from_args(args)
    new = _open_recording(args, "replay", cfg, mech, {"bus": bus.describe(),
                                                      "source": str(rec.path), "rate": plan.rate})
    with _recording(new) as guard:
        with _session(args, bus, cfg, mech, new) as s:
            _bring_up(s, args, args.home)
            result = execute_replay(s, plan, say=lambda text: _say(args, text))
    guard.check()
    return {"segments": result.segments, "duration_s": result.duration_s, "rate": result.rate,
            "recording": guard.path}
