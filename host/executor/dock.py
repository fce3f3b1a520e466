"""The dock operation: ``dock(session, request) -> DockSummary``.

From the measured pose: an optional approach to a scenario's start pose (planned, fastest
verified point), then the dock itself — planned from the measured pose with the requested
planner settings, or a plan written by ``dockctl plan`` checked against the measured start —
streamed, and the final pose verified. Every input has been checked by the caller (the CLI)
before the session opened; what can only be known on the machine (the measured pose) is
checked here before anything moves.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from dockctl.host.errors import InputError
from dockctl.host.executor.dock_plan import (  # noqa: F401 (PlannerSettings: the CLI's)
    Bar,
    PlanFigures,
    PlannerSettings,
    Say,
    _no_bar,
    plan_move,
)
from dockctl.host.executor.home import bring_up
from dockctl.host.executor.motion import (
    check_final_pose,
    measured_pose,
    require_homed,
    run_stream,
)
from dockctl.host.executor.profiles import pose_line_profile, resample_profile, sample_trajectory
from dockctl.host.executor.start_check import START_STEP_DEG, START_STEP_MM
from dockctl.host.executor.session import Session
from dockctl.host.planning import Pose
from dockctl.host.planning.pose import POSE_FIELDS
from dockctl.host.recording import EventKind
from dockctl.protocol.joints import JOINTS

#: how far a given plan's first joints may be from the measured ones without an approach
START_STEP = np.array([START_STEP_DEG if j.unit == "deg" else START_STEP_MM for j in JOINTS])
MIN_MOVE_MM = 0.01
MIN_MOVE_DEG = 0.001
#: The dock summary's pose keys (plan.json's vocabulary).
POSE_KEYS = POSE_FIELDS
#: Algorithms ``dock`` can plan with.
ALGORITHMS = ("lcssa", "ssa", "nsga2")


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
    d = np.abs(current.as_array() - start_pose.as_array())
    if np.max(d[:3]) > tol.plan_start_mm or np.max(d[3:]) > tol.plan_start_deg:
        raise InputError(f"plan starts at {start_pose}, machine stands at {current} "
                         f"(tolerance {tol.plan_start_mm} mm, {tol.plan_start_deg} deg)")
    setpoints = resample_profile(loaded.times_s, loaded.joints, session.cfg.stream.period_s)
    session.recorder.plan(dict(loaded.document, segment="dock"))
    measured = np.asarray(session.axes.positions())
    if (np.abs(setpoints[0] - measured) > START_STEP).any():
        # within the plan-start tolerance but not at the plan's first joints: a short
        # jerk-limited line there first (never a step into the plan)
        session.recorder.event(EventKind.MOTION, "approach to the plan's start")
        run_stream(session, pose_line_profile(session, current, start_pose), start_pose,
                   "approach")
    return setpoints, loaded.duration_s


def dock(session: Session, request: DockRequest, say: Say = print,
         bar: Bar = _no_bar) -> DockSummary:
    """Home if needed, approach, plan, stream, verify.

    Raises:
        MotionAborted: not homed, E-STOP, or the final pose outside tolerance.
        InputError: already at the goal, or a given plan that does not start here.
    """
    t_start = time.monotonic()
    cfg, rec = session.cfg, session.recorder
    bring_up(session, request.home, say)
    require_homed(session, "dock")
    current, _ = measured_pose(session)
    if request.start is not None and not _small(current, request.start):
        traj, _, _ = plan_move(session, current, request.start, request.planner, "margins",
                               "approach", say, bar)
        rec.event(EventKind.MOTION, "segment approach")
        with bar("approach", 1.0) as tick:
            run_stream(session, sample_trajectory(traj, cfg.stream.period_s), request.start,
                       "approach", progress=tick)
        current, _ = measured_pose(session)
    figures = None
    if request.plan is not None:
        setpoints, planned = _given_plan(session, current, request.plan)
    elif _small(current, request.goal):
        raise InputError(f"already at the goal {request.goal}")
    else:
        traj, planned, figures = plan_move(session, current, request.goal, request.planner,
                                           request.planner.select, "dock", say, bar)
        setpoints = sample_trajectory(traj, cfg.stream.period_s)
    rec.event(EventKind.MOTION, "segment dock")
    say(f"docking: {planned:.2f} s planned")
    with bar("docking", 1.0) as tick:
        result = run_stream(session, setpoints, request.goal, "dock", progress=tick)
    time.sleep(0.05)
    pose, err = check_final_pose(session, request.goal)
    rec.event(EventKind.MOTION, "final pose verified", error=[float(e) for e in err])
    return DockSummary(
        total_time_s=result.duration_s, planned_time_s=planned,
        wall_time_s=time.monotonic() - t_start,
        max_following=result.max_following, max_span_error_mm=result.max_span_error_mm,
        final_pose=tuple(pose.as_array().tolist()), final_pose_error=tuple(err.tolist()),
        feedback_periods_incomplete=result.periods_incomplete,
        feedback_frames_lost=result.feedback_frames_lost,
        min_stream_margin_s=result.min_margin_s, receive_backlog_p99_s=result.backlog_p99_s,
        plan=figures)
