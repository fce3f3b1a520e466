"""Docking from a measurement: ``dockctl dock --goal-from FILE`` (``dock_from_fit``).

The fit (host/fitting) was made and checked by the caller before the session opened; here,
after bring-up and before any motion, the fitted current pose is cross-checked against the
encoders' forward kinematics, the plan goes to the standoff pose with the planner (started
before bring-up from the pose the file measured, so it plans while the machine homes), and a
slow jerk-limited straight insertion along the segment axis ends at the contact pose, verified.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from dockctl.host.executor.config import FittingSettings
from dockctl.host.executor.dock import _small
from dockctl.host.executor.dock_plan import (
    Bar,
    PlannerSettings,
    Say,
    _no_bar,
    onto_plan_start,
    plan_move,
    start_plan,
    take_plan,
    within_plan_start,
)
from dockctl.host.executor.home import bring_up
from dockctl.host.executor.motion import (
    check_final_pose,
    measured_pose,
    require_homed,
    run_stream,
)
from dockctl.host.executor.planner_process import PlannerJob
from dockctl.host.executor.profiles import pose_line_profile, sample_trajectory
from dockctl.host.executor.session import Session
from dockctl.host.fitting import (
    DockPoses,
    FitError,
    FitOptions,
    FitResult,
    check_encoder_pose,
)
from dockctl.host.fitting.rigid import pose_difference
from dockctl.host.planning import Pose
from dockctl.host.planning.mechanism import JOINT_NAMES
from dockctl.host.planning.pose import POSE_FIELDS
from dockctl.host.recording import EventKind

logger = logging.getLogger(__name__)


def fit_options(settings: FittingSettings, trials: int = 200,
                seed: int | None = None) -> FitOptions:
    """The fit's tolerances from configs/machine.yaml ``fitting``; the Monte Carlo seed
    derived from the measurement's content unless given (the same file, the same 1 sigma)."""
    return FitOptions(residual_tolerance_mm=settings.residual_tolerance_mm,
                      encoder_tolerance_mm=settings.encoder_tolerance_mm,
                      encoder_tolerance_deg=settings.encoder_tolerance_deg,
                      trials=trials, seed=seed)


def fit_fields(fit: FitResult) -> dict[str, float | None]:
    """The fit's numbers as flat event fields (poses, 1 sigma, residuals; mm, deg)."""
    out: dict[str, float | None] = {"standoff_mm": fit.standoff_mm}
    for name, values in (("current", fit.current_pose.as_array()),
                         ("goal", fit.goal_pose.as_array()),
                         ("contact", fit.contact_pose.as_array()),
                         ("goal_sigma", fit.goal_sigma), ("current_sigma", fit.current_sigma)):
        for field, v in zip(POSE_FIELDS, values, strict=True):
            out[f"{name}_{field}"] = None if not np.isfinite(v) else float(v)
    for group in (fit.reference, fit.mating, fit.moving):
        if group is not None:
            out[f"{group.group}_residual_rms_mm"] = group.rms_mm
            out[f"{group.group}_residual_max_mm"] = group.max_mm
    return out


def check_encoders(fit: FitResult, encoder: Pose, settings: FittingSettings) -> tuple[float, float]:
    """The fitted current pose against the encoders' pose: (|Δxyz| mm, max |Δangle| deg).

    Raises:
        FitError: beyond ``encoder_tolerance_mm`` / ``_deg``, naming both poses.
    """
    return check_encoder_pose(fit.current_pose, encoder, settings.encoder_tolerance_mm,
                              settings.encoder_tolerance_deg)


@dataclass(frozen=True)
class FitDockRequest:
    """What ``dock --goal-from`` docks to: a checked fit and its two poses."""

    fit: FitResult
    poses: DockPoses
    planner: PlannerSettings
    home: bool = False


@dataclass(frozen=True)
class FitDockSummary:
    """What the operator is told after ``dock --goal-from``."""

    planned_time_s: float
    dock_time_s: float
    insertion_time_s: float
    wall_time_s: float
    encoder_difference_mm: float
    encoder_difference_deg: float
    max_following: tuple[float, ...]
    final_pose: tuple[float, ...]
    final_pose_error: tuple[float, ...]
    fit: dict

    def to_json(self) -> dict:
        return {"planned_time_s": self.planned_time_s, "dock_time_s": self.dock_time_s,
                "insertion_time_s": self.insertion_time_s, "wall_time_s": self.wall_time_s,
                "encoder_difference_mm": self.encoder_difference_mm,
                "encoder_difference_deg": self.encoder_difference_deg,
                "max_following_error": dict(zip(
                    [f"{n}_{'deg' if n in ('J4', 'J8') else 'mm'}" for n in JOINT_NAMES],
                    self.max_following, strict=True)),
                "final_pose": dict(zip(POSE_FIELDS, self.final_pose, strict=True)),
                "final_pose_error": dict(zip(POSE_FIELDS, self.final_pose_error, strict=True)),
                "fit": self.fit}


def _stand_where_measured(session: Session, current: Pose, fit: FitResult,
                          planner: PlannerSettings, say: Say, bar: Bar) -> Pose:
    """Embedded only: fresh virtual drives stand at the park pose after homing, not where the
    file measured the segment; move the virtual segment there first (as ``dock --scenario``
    approaches its start pose) when the encoder cross-check would refuse it. A file measured
    where the virtual segment stands is cross-checked like on a real bus; on a real bus
    nothing moves here."""
    f = session.cfg.fitting
    d = pose_difference(fit.current_pose.as_array(), current.as_array())
    if not session.bus_config.embedded or (np.linalg.norm(d[:3]) <= f.encoder_tolerance_mm
                                           and np.max(np.abs(d[3:])) <= f.encoder_tolerance_deg):
        return current
    say("embedded virtual axes: moving the virtual segment to the measured current pose first")
    traj, _, _ = plan_move(session, current, fit.current_pose, planner, "fastest", "approach",
                           say, bar, extra={"fit": fit.to_json()})
    session.recorder.event(EventKind.MOTION, "segment approach")
    run_stream(session, sample_trajectory(traj, session.cfg.stream.period_s), fit.current_pose,
               "approach")
    return measured_pose(session)[0]


def dock_from_fit(session: Session, request: FitDockRequest, say: Say = print,
                  bar: Bar = _no_bar) -> FitDockSummary:
    """Bring up, cross-check the fit against the encoders, dock to the standoff, insert.

    Raises:
        FitError: the fitted current pose disagrees with the encoders (nothing moved since
            bring-up).
        MotionAborted: not homed, E-STOP, or a final pose outside tolerance.
    """
    t_start = time.monotonic()
    cfg, rec, fit, poses = session.cfg, session.recorder, request.fit, request.poses
    # the standoff plan starts where the file measured the segment: planned while homing
    job = None if _small(fit.current_pose, poses.standoff_pose) else start_plan(
        session, fit.current_pose, poses.standoff_pose, request.planner,
        request.planner.select, "dock", say)
    try:
        return _dock_from_fit(session, request, job, t_start, say, bar)
    finally:
        if job is not None:
            job.cancel()


def _standoff_setpoints(session: Session, request: FitDockRequest, current: Pose,
                        job: PlannerJob | None, say: Say) -> tuple[np.ndarray, float]:
    """The plan to the standoff pose: the one planned ahead if the machine stands at its
    start (within the plan-start tolerance; then at most a short line onto it), else planned
    now from the measured pose; (setpoints, T)."""
    settings, goal = request.planner, request.poses.standoff_pose
    if job is not None and not within_plan_start(session, current, job.start):
        job.cancel()
        job = None
    if job is None:
        job = start_plan(session, current, goal, settings, settings.select, "dock", say)
    try:
        traj, planned, _ = take_plan(session, job, settings.select, "dock", say,
                                     extra={"fit": request.fit.to_json()})
    finally:
        job.cancel()
    setpoints = sample_trajectory(traj, session.cfg.stream.period_s)
    onto_plan_start(session, current, job.start, setpoints[0])
    return setpoints, planned


def _dock_from_fit(session: Session, request: FitDockRequest, job: PlannerJob | None,
                   t_start: float, say: Say, bar: Bar) -> FitDockSummary:
    cfg, rec, fit, poses = session.cfg, session.recorder, request.fit, request.poses
    bring_up(session, request.home, say)
    require_homed(session, "dock")
    current, _ = measured_pose(session)
    current = _stand_where_measured(session, current, fit, request.planner, say, bar)
    d_mm, d_deg = check_encoders(fit, current, cfg.fitting)
    rec.fit(fit.to_json())
    rec.event(EventKind.MOTION, "fit", encoder_difference_mm=d_mm,
              encoder_difference_deg=d_deg, **fit_fields(fit))
    say(f"fit agrees with the encoders: {d_mm:.4f} mm / {d_deg:.5f} deg apart")
    speed = cfg.fitting.insertion_speed_mm_s  # timed (and reach-checked) before any motion
    insertion = pose_line_profile(session, poses.standoff_pose, poses.insertion_pose, speed)
    planned = dock_time = 0.0
    following = np.zeros(8)
    if not _small(current, poses.standoff_pose):
        setpoints, planned = _standoff_setpoints(session, request, current, job, say)
        rec.event(EventKind.MOTION, "segment dock")
        say(f"docking to the standoff pose: {planned:.2f} s planned")
        result = run_stream(session, setpoints, poses.standoff_pose, "dock")
        dock_time, following = result.duration_s, np.asarray(result.max_following)
        time.sleep(0.05)
        check_final_pose(session, poses.standoff_pose)
    else:
        rec.plan({"segment": "insertion", "fit": fit.to_json()})
    # from where the dock ended (within the final-pose tolerance of the standoff pose): the
    # stream starts at the measured joints, never with a step
    setpoints = pose_line_profile(session, measured_pose(session)[0], poses.insertion_pose,
                                  speed) if dock_time else insertion
    rec.event(EventKind.MOTION, "segment insertion", insertion_mm=poses.insertion_mm,
              speed_mm_s=speed, axis=list(poses.axis))
    say(f"inserting {poses.insertion_mm:g} mm along the segment axis at {speed:g} mm/s")
    result = run_stream(session, setpoints, poses.insertion_pose, "insertion")
    time.sleep(0.05)
    pose, err = check_final_pose(session, poses.insertion_pose)
    rec.event(EventKind.MOTION, "final pose verified", error=[float(e) for e in err])
    return FitDockSummary(
        planned_time_s=planned, dock_time_s=dock_time, insertion_time_s=result.duration_s,
        wall_time_s=time.monotonic() - t_start, encoder_difference_mm=d_mm,
        encoder_difference_deg=d_deg,
        max_following=tuple(float(v) for v in np.maximum(following, result.max_following)),
        final_pose=tuple(pose.as_array().tolist()), final_pose_error=tuple(err.tolist()),
        fit=fit.to_json())
