"""The dock operation: ``dock(session, request) -> DockSummary``.

Its timeline: the planner children start from the start poses known before bring-up (the
park pose homing ends at, a scenario's start pose); bring-up and homing; an optional
approach to a scenario's start pose (fastest verified point within the margins); the dock
itself — planned ahead from its start with the requested planner settings (taken once the
start pose is reached, re-planned from the measured pose only if that is beyond the
plan-start tolerance), or a plan written by ``dockctl plan`` checked against the measured
start — streamed, and the final pose verified; the wall time split by phase. Every input has been checked by the caller (the CLI)
before the session opened; what can only be known on the machine (the measured pose) is
checked here before anything moves.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from dockctl.host.errors import InputError
from dockctl.host.executor.dock_plan import (  # noqa: F401 (PlannerSettings: the CLI's)
    Bar,
    PlanFigures,
    PlannerSettings,
    Say,
    _no_bar,
    at_joints,
    onto_plan_start,
    start_plan,
    take_plan,
    within_plan_start,
)
from dockctl.host.executor.home import bring_up, homes_first, park_joints
from dockctl.host.executor.motion import (
    check_final_pose,
    measured_pose,
    require_homed,
    run_stream,
)
from dockctl.host.executor.planner_process import PlannerJob
from dockctl.host.executor.profiles import resample_profile, sample_trajectory
from dockctl.host.executor.session import Session
from dockctl.host.planning import Pose, forward, inverse
from dockctl.host.planning.pose import POSE_FIELDS
from dockctl.host.recording import EventKind
from dockctl.protocol.joints import JOINTS

MIN_MOVE_MM = 0.01
MIN_MOVE_DEG = 0.001
#: The dock summary's pose keys (plan.json's vocabulary).
POSE_KEYS = POSE_FIELDS
#: Algorithms ``dock`` can plan with.
ALGORITHMS = ("lcssa", "ssa", "nsga2")
#: The phases of a dock's wall time (the summary's ``wall_time_split_s``, the event
#: ``wall time``): planning is the planner child's own time, beside homing and the approach;
#: waiting is what the dock waited for its plan once at the start pose.
WALL_PHASES = ("homing", "approach", "planning", "waiting", "stream", "settle")


@dataclass(frozen=True)
class DockRequest:
    """What to dock to.

    Attributes:
        goal: the goal pose.
        planner: planner settings.
        start: a scenario's start pose: approach it first (None: dock from where it stands).
        plan: a plan loaded from ``dockctl plan`` output (None: plan on the machine).
        home: home first (always on fresh embedded drives).
    """

    goal: Pose
    planner: PlannerSettings
    start: Pose | None = None
    plan: object | None = None
    home: bool = False


@dataclass(frozen=True)
class DockSummary:
    """What the operator is told after a dock."""

    total_time_s: float
    planned_time_s: float
    wall_time_s: float
    max_following: tuple[float, ...]
    max_span_error_mm: float
    final_pose: tuple[float, ...]
    final_pose_error: tuple[float, ...]
    feedback_periods_incomplete: int
    feedback_frames_lost: int
    min_stream_margin_s: float
    receive_backlog_p99_s: float
    plan: PlanFigures | None = None
    wall_split_s: dict | None = None

    def to_json(self) -> dict:
        return {
            **({} if self.plan is None else self.plan.to_json()),
            "total_time_s": self.total_time_s,
            "planned_time_s": self.planned_time_s,
            "wall_time_s": self.wall_time_s,
            "max_following_error": {f"{j.name}_{j.unit}": v for j, v in
                                    zip(JOINTS, self.max_following, strict=True)},
            "max_support_span_error_mm": self.max_span_error_mm,
            "final_pose": dict(zip(POSE_KEYS, self.final_pose, strict=True)),
            "final_pose_error": dict(zip(POSE_KEYS, self.final_pose_error, strict=True)),
            "feedback_periods_incomplete": self.feedback_periods_incomplete,
            "feedback_frames_lost": self.feedback_frames_lost,
            # inf: the whole profile fitted in the lookahead (no margin to run out)
            "min_stream_margin_s": _finite_or_none(self.min_stream_margin_s),
            "receive_backlog_p99_s": self.receive_backlog_p99_s,
            **({} if self.wall_split_s is None else {"wall_time_split_s": self.wall_split_s}),
        }


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _small(a: Pose, b: Pose) -> bool:
    d = np.abs(a.as_array() - b.as_array())
    return bool(np.all(d[:3] < MIN_MOVE_MM) and np.all(d[3:] < MIN_MOVE_DEG))


def _given_plan(session: Session, current: Pose, loaded) -> tuple[np.ndarray, float]:
    """A plan from ``dockctl plan``: its start must be where the machine stands."""
    tol = session.cfg.tolerances
    start = loaded.document["start_pose"]
    start_pose = Pose.from_sequence([start[k] for k in POSE_KEYS])
    if not within_plan_start(session, current, start_pose):
        raise InputError(f"plan starts at {start_pose}, machine stands at {current} "
                         f"(tolerance {tol.plan_start_mm} mm, {tol.plan_start_deg} deg)")
    setpoints = resample_profile(loaded.times_s, loaded.joints, session.cfg.stream.period_s)
    session.recorder.plan(dict(loaded.document, segment="dock"))
    onto_plan_start(session, current, start_pose, setpoints[0])
    return setpoints, loaded.duration_s


class _Phases:
    """Wall time of each phase of one dock (monotonic s), and the planner's own time."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()
        self.split: dict[str, float] = dict.fromkeys(WALL_PHASES, 0.0)

    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        t = time.monotonic()
        try:
            yield
        finally:
            self.split[name] += time.monotonic() - t


def _predicted_start(session: Session, request: DockRequest) -> tuple[Pose | None, Pose | None]:
    """Before bring-up: (where the approach starts, where the dock starts), as far as known.

    Homing ends at the park pose (zero or ``homing.park_pose``); a scenario's dock starts at
    its start pose. None: known only once measured (a homed machine that does not home).
    """
    park = None
    if homes_first(session, request.home):
        park = Pose.from_sequence(np.asarray(forward(session.mech, park_joints(session)).poses,
                                             dtype=float))
    if request.start is not None:
        return park, request.start
    return None, park


def _joints_of(session: Session, pose: Pose) -> np.ndarray:
    return inverse(session.mech, pose.as_array()[None, :])[0]


def _dock_plan(session: Session, request: DockRequest, current: Pose, job: PlannerJob | None,
               phases: _Phases, say: Say):
    """The dock's plan, planned ahead from its known start where that holds (then at most a
    short line onto it), else planned now from the measured pose; (setpoints, T, figures)."""
    settings = request.planner
    if job is not None and not within_plan_start(session, current, job.start):
        job.cancel()
        job = None
    if job is None:
        job = start_plan(session, current, request.goal, settings, settings.select, "dock", say)
    try:
        with phases.phase("waiting"):
            traj, planned, figures = take_plan(session, job, settings.select, "dock", say)
        phases.split["planning"] = job.planning_s or 0.0
    finally:
        job.cancel()
    setpoints = sample_trajectory(traj, session.cfg.stream.period_s)
    onto_plan_start(session, current, job.start, setpoints[0])
    return setpoints, planned, figures


def _approach(session: Session, request: DockRequest, current: Pose, job: PlannerJob | None,
              say: Say, bar: Bar) -> Pose:
    """To the scenario's start pose (fastest verified point within the margins); the
    measured pose after it. A plan made ahead from the park pose is used if the machine
    stands at its first joints."""
    if job is None or not at_joints(session, _joints_of(session, job.start)):
        if job is not None:
            job.cancel()
        job = start_plan(session, current, request.start, request.planner, "margins",
                         "approach", say)
    try:
        traj, _, _ = take_plan(session, job, "margins", "approach", say)
    finally:
        job.cancel()
    session.recorder.event(EventKind.MOTION, "segment approach")
    with bar("approach", 1.0) as tick:
        run_stream(session, sample_trajectory(traj, session.cfg.stream.period_s), request.start,
                   "approach", progress=tick)
    return measured_pose(session)[0]


def _plan_ahead(session: Session, request: DockRequest, say: Say
                ) -> tuple[PlannerJob | None, PlannerJob | None]:
    """The planner children started before bring-up: (approach, dock), None where the start
    is not known yet or a plan was given."""
    if request.plan is not None:
        return None, None
    approach_from, dock_from = _predicted_start(session, request)
    settings = request.planner
    approach = dock_job = None
    if dock_from is not None and not _small(dock_from, request.goal):
        dock_job = start_plan(session, dock_from, request.goal, settings, settings.select,
                              "dock", say)
    if approach_from is not None and not _small(approach_from, request.start):
        approach = start_plan(session, approach_from, request.start, settings, "margins",
                              "approach", say)
    return approach, dock_job


def dock(session: Session, request: DockRequest, say: Say = print,
         bar: Bar = _no_bar) -> DockSummary:
    """Plan ahead, bring up (homing), approach, take the plan, stream, verify.

    The planner children start before bring-up from the start poses known then (the park
    pose after homing, a scenario's start pose), so they plan while the machine homes and
    approaches; the dock waits for its plan only what is left when the start pose is reached.

    Raises:
        MotionAborted: not homed, E-STOP, or the final pose outside tolerance.
        InputError: already at the goal, or a given plan that does not start here.
    """
    phases = _Phases()
    cfg, rec = session.cfg, session.recorder
    approach_job, dock_job = _plan_ahead(session, request, say)
    try:
        with phases.phase("homing"):
            bring_up(session, request.home, say)
        require_homed(session, "dock")
        current, _ = measured_pose(session)
        if request.start is not None and not _small(current, request.start):
            with phases.phase("approach"):
                current = _approach(session, request, current, approach_job, say, bar)
        figures = None
        if request.plan is not None:
            setpoints, planned = _given_plan(session, current, request.plan)
        elif _small(current, request.goal):
            raise InputError(f"already at the goal {request.goal}")
        else:
            setpoints, planned, figures = _dock_plan(session, request, current, dock_job,
                                                     phases, say)
    finally:
        for job in (approach_job, dock_job):
            if job is not None:
                job.cancel()
    rec.event(EventKind.MOTION, "segment dock")
    say(f"docking: {planned:.2f} s planned")
    with phases.phase("stream"), bar("docking", 1.0) as tick:
        result = run_stream(session, setpoints, request.goal, "dock", progress=tick)
    with phases.phase("settle"):
        time.sleep(0.05)
        pose, err = check_final_pose(session, request.goal)
    rec.event(EventKind.MOTION, "final pose verified", error=[float(e) for e in err])
    rec.event(EventKind.MOTION, "wall time", **{f"{k}_s": v for k, v in phases.split.items()})
    return DockSummary(
        total_time_s=result.duration_s, planned_time_s=planned,
        wall_time_s=time.monotonic() - phases.t0,
        max_following=result.max_following, max_span_error_mm=result.max_span_error_mm,
        final_pose=tuple(pose.as_array().tolist()), final_pose_error=tuple(err.tolist()),
        feedback_periods_incomplete=result.periods_incomplete,
        feedback_frames_lost=result.feedback_frames_lost,
        min_stream_margin_s=result.min_margin_s, receive_backlog_p99_s=result.backlog_p99_s,
        plan=figures, wall_split_s=dict(phases.split))
