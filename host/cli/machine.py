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

import numpy as np

from dockctl.host.cli.plan import _float, _int, parse_pose
from dockctl.host.devices.state import MachineState
from dockctl.host.errors import DockctlError, InputError, MotionAborted
from dockctl.host.executor.config import DEFAULT_MACHINE_PATH, load_machine_config
from dockctl.host.executor.operations import (
    POSE_AXES,
    check_final_pose,
    home,
    jog_joint,
    jog_pose,
    measured_pose,
    resample_profile,
    run_stream,
    sample_trajectory,
)
from dockctl.host.executor.planner_process import plan_in_subprocess
from dockctl.host.executor.session import Session
from dockctl.host.planning import Pose, load_mechanism, load_scenario
from dockctl.host.planning.mechanism import DEFAULT_MECHANISM_PATH, JOINT_NAMES
from dockctl.host.planning.output import load_plan, plan_document
from dockctl.host.planning.problem import PlannerOptions
from dockctl.host.recording import EventKind, RecordingMetadata, default_recording_path, open_recording
from dockctl.host.transport.bus import add_bus_arguments, bus_from_args, open_bus
from dockctl.host.transport.link import CanLink

logger = logging.getLogger(__name__)

MIN_MOVE_MM = 0.01
MIN_MOVE_DEG = 0.001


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
    p.add_argument("--home", action="store_true", help="home first (always when embedded)")
    p.add_argument("--algorithm", default="lcssa", help="lcssa (default), ssa or nsga2")
    p.add_argument("--population", metavar="N", help="default: configs/machine.yaml planning")
    p.add_argument("--iterations", metavar="N", help="default: configs/machine.yaml planning")
    p.add_argument("--seed", default="0", metavar="N")
    p.add_argument("--t-max-s", metavar="S", help="upper time bound, s (default: "
                   "configs/machine.yaml planning.t_max_s = 100)")
    p.add_argument("--select", default="average", choices=("average", "fastest"),
                   help="average-optimal point (paper, default) or the fastest verified point")
    _common(p)
    p.set_defaults(func=run_dock)

    p = subparsers.add_parser("estop", help="e-stop every drive now (one NMT broadcast)")
    add_bus_arguments(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run_estop)

    p = subparsers.add_parser("reset", help="leave E-STOP: NMT start, clear faults, disable")
    _common(p, record=False)
    p.set_defaults(func=run_reset)

    p = subparsers.add_parser("status", help="NMT and CiA 402 state, homed, position, faults")
    _common(p, record=False)
    p.set_defaults(func=run_status)


# ---- helpers -----------------------------------------------------------------------------
def _configs(args):
    mech = load_mechanism(args.mechanism or DEFAULT_MECHANISM_PATH)
    cfg = load_machine_config(args.machine or DEFAULT_MACHINE_PATH)
    return mech, cfg


def _open_recording(args, verb: str, cfg, mech, notes: dict):
    path = Path(args.record) if getattr(args, "record", None) else default_recording_path(verb)
    meta = RecordingMetadata(verb=verb, config={"machine": cfg, "mechanism": mech},
                             command_line=tuple(sys.argv), notes=notes)
    return open_recording(path, meta)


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


def _session(args, bus, cfg, mech, rec) -> Session:
    return Session(bus, cfg, mech, rec, backend_config=getattr(args, "drive_config", None))


def _bring_up(session: Session, args, want_home: bool) -> None:
    session.connect()
    session.enable()
    if want_home or session.bus_config.embedded:
        if session.bus_config.embedded:
            _say(args, "embedded virtual axes: homing first (fresh drives are un-homed)")
        home(session, None, progress=lambda s: _say(args, s))


def _positions_dict(values) -> dict[str, float]:
    return {f"{n}_{'deg' if n in ('J4', 'J8') else 'mm'}": float(v)
            for n, v in zip(JOINT_NAMES, values, strict=True)}


def _finish_recording(rec) -> str | None:
    if rec is None:
        return None
    rec.close()
    return str(rec.path)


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
    try:
        with _session(args, bus, cfg, mech, rec) as s:
            s.connect()
            s.enable()
            done = home(s, joints, progress=lambda t: _say(args, t))
            positions = s.axes.positions()
    finally:
        path = _finish_recording(rec)
    out = {"homed": done, "positions": _positions_dict(positions), "recording": path}
    print(json.dumps(out) if args.json else
          f"homed {', '.join(done)}; recording {path}")
    return 0


def run_jog(args) -> int:
    mech, cfg = _configs(args)
    delta = _float(args.delta, "delta", above=-1e9)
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
    bus = bus_from_args(args)
    rec = _open_recording(args, "jog", cfg, mech, {"bus": bus.describe()})
    try:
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
    finally:
        path = _finish_recording(rec)
    out = {"pose": pose.as_array().tolist(), "positions": _positions_dict(positions),
           "recording": path}
    print(json.dumps(out) if args.json else f"jog done: pose {pose}; recording {path}")
    return 0


def _small(a: Pose, b: Pose) -> bool:
    d = np.abs(a.as_array() - b.as_array())
    return bool(np.all(d[:3] < MIN_MOVE_MM) and np.all(d[3:] < MIN_MOVE_DEG))


def _plan_move(args, s: Session, start: Pose, goal: Pose, select: str, what: str):
    cfg = s.cfg
    t_max = cfg.plan_t_max_s if args.t_max_s is None else _float(args.t_max_s, "--t-max-s",
                                                                   above=0.0)
    options = PlannerOptions(t_max_s=t_max)
    _say(args, f"planning {what}: {start} -> {goal} (t_max {t_max:g} s)")
    iterations = cfg.plan_iterations if args.iterations is None else \
        _int(args.iterations, "--iterations", 1)
    population = cfg.plan_population if args.population is None else \
        _int(args.population, "--population", 4)
    with _progress_bar(f"{args.algorithm} {what}", iterations) as tick:
        result = plan_in_subprocess(start, goal, s.mech, args.algorithm, population,
                                    iterations, _int(args.seed, "--seed", 0), options,
                                    progress=tick)
    point = result.selected if select == "average" else result.min_time
    if s.recorder is not None:
        doc = plan_document(result, s.cfg.stream_period_s, 0)
        doc["segment"] = what
        doc["selected_for_execution"] = select
        s.recorder.plan(doc)
    return point.trajectory, point.T_total_s


def run_dock(args) -> int:
    mech, cfg = _configs(args)
    scenario = plan_dir = goal = None
    if args.scenario:
        scenario = load_scenario(args.scenario)
        goal = scenario.goal_pose
    elif args.plan:
        plan_dir = load_plan(args.plan)
        goal = Pose.from_sequence([plan_dir.document["goal_pose"][k] for k in
                                   ("x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg",
                                    "gamma_deg")])
    else:
        goal = parse_pose(args.goal, "goal")
    from dockctl.host.planning import check_reachable

    check_reachable(mech, goal.as_array()[None, :], "goal")
    if scenario is not None:
        check_reachable(mech, scenario.start_pose.as_array()[None, :], "start")
    bus = bus_from_args(args)
    rec = _open_recording(args, "dock", cfg, mech, {"bus": bus.describe(),
                                                     "goal_pose": goal.as_array().tolist()})
    t_start = time.monotonic()
    summary: dict = {}
    try:
        with _session(args, bus, cfg, mech, rec) as s:
            _bring_up(s, args, args.home)
            if s.machine.state is not MachineState.HOMED:
                why = s.safety.position_lost or ", ".join(
                    d.joint for d in s.axes.drives if not d.homed) + " un-homed"
                raise MotionAborted(f"dock refused: machine is not homed ({why}; use --home)")
            current, _ = measured_pose(s)
            if scenario is not None and not _small(current, scenario.start_pose):
                traj, _ = _plan_move(args, s, current, scenario.start_pose, "fastest", "approach")
                rec.event(EventKind.MOTION, "segment approach")
                with _progress_bar("approach", 1.0) as tick:
                    run_stream(s, sample_trajectory(traj, cfg.stream_period_s),
                               scenario.start_pose, "approach", progress=tick)
                current, _ = measured_pose(s)
            if plan_dir is not None:
                start = plan_dir.document["start_pose"]
                start_pose = Pose.from_sequence([start[k] for k in (
                    "x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg")])
                d = np.abs(current.as_array() - start_pose.as_array())
                if np.max(d[:3]) > cfg.plan_start_tolerance_mm or \
                        np.max(d[3:]) > cfg.plan_start_tolerance_deg:
                    raise InputError(f"plan starts at {start_pose}, machine stands at {current} "
                                     f"(tolerance {cfg.plan_start_tolerance_mm} mm, "
                                     f"{cfg.plan_start_tolerance_deg} deg)")
                setpoints = resample_profile(plan_dir.times_s, plan_dir.joints,
                                             cfg.stream_period_s)
                planned = plan_dir.duration_s
                rec.plan(dict(plan_dir.document, segment="dock"))
            elif _small(current, goal):
                raise InputError(f"already at the goal {goal}")
            else:
                traj, planned = _plan_move(args, s, current, goal, args.select, "dock")
                setpoints = sample_trajectory(traj, cfg.stream_period_s)
            setpoints[0] = s.axes.positions()  # the drives' own position, within quantisation
            rec.event(EventKind.MOTION, "segment dock")
            _say(args, f"docking: {planned:.2f} s planned")
            with _progress_bar("docking", 1.0) as tick:
                result = run_stream(s, setpoints, goal, "dock", progress=tick)
            time.sleep(0.05)
            pose, err = check_final_pose(s, goal)
            rec.event(EventKind.MOTION, "final pose verified",
                      error=[float(e) for e in err])
            summary = {
                "total_time_s": result.duration_s,
                "planned_time_s": planned,
                "wall_time_s": time.monotonic() - t_start,
                "max_following_error": _positions_dict(result.max_following),
                "max_support_span_error_mm": result.max_span_error_mm,
                "final_pose": dict(zip(("x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg",
                                        "gamma_deg"), pose.as_array().tolist())),
                "final_pose_error": dict(zip(("x_mm", "y_mm", "z_mm", "alpha_deg",
                                              "beta_deg", "gamma_deg"), err.tolist())),
                "feedback_periods_incomplete": result.periods_incomplete,
                "feedback_frames_lost": result.feedback_frames_lost,
            }
    finally:
        path = _finish_recording(rec)
    summary["recording"] = path
    if args.json:
        print(json.dumps(summary))
    else:
        fe = summary["max_following_error"]
        print(f"dock done in {summary['total_time_s']:.2f} s (planned "
              f"{summary['planned_time_s']:.2f} s)")
        print("max following error: " + ", ".join(f"{k} {v:.4f}" for k, v in fe.items()))
        print("final pose error: " + ", ".join(f"{k} {v:+.4f}"
                                              for k, v in summary["final_pose_error"].items()))
        print(f"recording: {path}")
    return 0


def run_estop(args) -> int:
    """Send the e-stop frame; on a shared bus, report which drives acknowledged."""
    from dockctl.protocol.frames import ESTOP

    bus = bus_from_args(args)
    if bus.embedded:
        mech, cfg = load_mechanism(), load_machine_config()
        with Session(bus, cfg, mech, None) as s:
            s.connect()
            s.safety.trip("operator e-stop (dockctl estop)")
            latency = s.estop_reaction()
        out = {"sent": True, "latency_ms": latency * 1000, "bus": "embedded"}
    else:
        link = CanLink(open_bus(bus))
        try:
            acks: dict[int, float] = {}
            t0 = time.monotonic()

            def on_emcy(can_id, data, ts):
                if len(data) == 8 and data[0] == 0x00 and data[1] == 0x90:
                    acks.setdefault(can_id - 0x80, time.monotonic() - t0)
            for n in range(1, 128):
                link.subscribe(0x80 + n, on_emcy)
            link.send_message(*ESTOP.encode())
            time.sleep(0.3)
        finally:
            link.close()
        out = {"sent": True, "acknowledged_nodes": sorted(acks), "bus": bus.describe(),
               "latency_ms": max(acks.values()) * 1000 if acks else None}
    if args.json:
        print(json.dumps(out))
    else:
        lat = out.get("latency_ms")
        print("E-STOP sent" + (f"; drives stopped in {lat:.1f} ms" if lat else "")
              + (f"; acknowledged by nodes {out['acknowledged_nodes']}"
                 if "acknowledged_nodes" in out else ""))
    return 0


def run_reset(args) -> int:
    mech, cfg = _configs(args)
    with _session(args, bus_from_args(args), cfg, mech, None) as s:
        s.listen()
        s.machine.to(MachineState.CONNECTED, "reset")
        s.reset()
    print(json.dumps({"reset": True}) if args.json else "reset sent: drives disabled, faults "
          "cleared; enable with any motion command")
    return 0


def run_status(args) -> int:
    """Passive status: heartbeats and SDO reads only (no NMT command, no enable)."""
    mech, cfg = _configs(args)
    with _session(args, bus_from_args(args), cfg, mech, None) as s:
        s.listen()
        rows = s.axes.read_status()
    if args.json:
        print(json.dumps({"drives": rows}))
    else:
        for r in rows:
            pos = next(v for k, v in r.items() if k.startswith("position_"))
            print(f"{r['joint']} node {r['node_id']}: NMT {r['nmt']}, {r['cia402']}, "
                  f"{'homed' if r['homed'] else 'un-homed'}, position {pos:.4f}, "
                  f"last fault {r['last_fault']}")
    return 0


def _segments(t_s: np.ndarray, positions: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Split recorded setpoints into streams (motion time restarts at 0 with each stream)."""
    cuts = [0] + [i for i in range(1, len(t_s)) if t_s[i] <= t_s[i - 1]] + [len(t_s)]
    out = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b - a >= 2:
            out.append((t_s[a:b] - t_s[a], positions[a:b]))
    return out


def execute_recording(args, rec) -> dict:
    """``dockctl replay FILE --execute``: stream a recording's setpoints to the drives again.

    Each recorded stream (approach, dock, jog) is replayed in order, slowed by ``args.rate``
    (≤ 1: every velocity, acceleration and jerk scales by rate, rate², rate³), after checking
    that the machine is homed and stands at that stream's first setpoint. The new run is
    recorded like any other.

    Raises:
        InputError: no setpoints in the window, or the machine is not at the start.
        MotionAborted: E-STOP during the replay.
    """
    from dockctl.host.recording.analysis import window_mask

    mech, cfg = _configs(args)
    sp = rec.setpoints
    if sp.positions.shape[0] < 2:
        raise InputError(f"{rec.path}: no setpoints to execute")
    mask = window_mask(sp.log_time_ns, rec, args.start_s, args.end_s)
    segments = _segments(np.asarray(sp.motion_time_s)[mask], np.asarray(sp.positions)[mask])
    if not segments:
        raise InputError(f"{rec.path}: fewer than two setpoints in the window")
    if not np.isfinite(np.concatenate([p for _, p in segments])).all():
        raise InputError(f"{rec.path}: a recorded setpoint is not a finite number")
    rate = float(args.rate)
    bus = bus_from_args(args)
    new = _open_recording(args, "replay", cfg, mech, {"bus": bus.describe(),
                                                      "source": str(rec.path), "rate": rate})
    total = 0.0
    try:
        with _session(args, bus, cfg, mech, new) as s:
            _bring_up(s, args, args.home)
            if s.machine.state is not MachineState.HOMED:
                raise MotionAborted("replay refused: machine is not homed (use --home)")
            for i, (t, p) in enumerate(segments):
                current = np.asarray(s.axes.positions())
                d = np.abs(current - p[0])
                tol = np.array([cfg.plan_start_tolerance_deg if j in (3, 7) else
                                cfg.plan_start_tolerance_mm for j in range(8)])
                if (d > tol).any():
                    j = int(np.argmax(d - tol))
                    raise InputError(f"segment {i + 1} starts with {JOINT_NAMES[j]} at "
                                     f"{p[0][j]:.3f}, machine stands at {current[j]:.3f} "
                                     f"(tolerance {tol[j]})")
                setpoints = resample_profile(t / rate, p, cfg.stream_period_s)
                setpoints[0] = current
                new.event(EventKind.MOTION, f"segment replay {i + 1}")
                result = run_stream(s, setpoints, None, "replay")
                total += result.duration_s
    finally:
        path = _finish_recording(new)
    return {"segments": len(segments), "duration_s": total, "rate": rate, "recording": path}
