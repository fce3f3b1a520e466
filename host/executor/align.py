"""The measured fine alignment: ``dockctl align --measure CMD`` (``align_measured``).

After bring-up: run the measurement command (a real cell's tracker, or any program writing a
measurement file to ``{out}``), fit, and jog the segment by the remaining error through the
executor (host.fitting's ``align``) until within tolerance. The pose the command is told
(``{pose}``, optional) is the encoders' pose: the only pose the host knows.
"""

from __future__ import annotations

from pathlib import Path

from dockctl.host.executor.config import FittingSettings
from dockctl.host.executor.dock_plan import Say
from dockctl.host.executor.fit_dock import fit_options
from dockctl.host.executor.home import bring_up
from dockctl.host.executor.motion import measured_pose, require_homed, run_stream
from dockctl.host.executor.profiles import pose_line_profile
from dockctl.host.executor.session import Session
from dockctl.host.fitting import (
    AlignmentFault,
    AlignResult,
    AlignSettings,
    AlignTarget,
    align,
    run_measure_command,
)
from dockctl.host.planning import Pose
from dockctl.host.planning.pose import POSE_FIELDS
from dockctl.host.recording import EventKind


def align_settings(settings: FittingSettings, max_iterations: int | None = None,
                   target: AlignTarget = AlignTarget.CONTACT) -> AlignSettings:
    """The alignment's tolerances and bounds from configs/machine.yaml ``fitting``."""
    return AlignSettings(
        tolerance_mm=settings.align_tolerance_mm, tolerance_deg=settings.align_tolerance_deg,
        max_iterations=max_iterations or settings.align_max_iterations,
        max_correction_mm=settings.align_max_correction_mm,
        max_correction_deg=settings.align_max_correction_deg, target=target,
        fit=fit_options(settings, trials=0))


def _jog_by(session: Session, delta: Pose) -> None:
    """Move the segment by a pose delta (mm, deg): a jerk-limited pose line from the
    measured pose."""
    start, _ = measured_pose(session)
    goal = Pose.from_sequence(start.as_array() + delta.as_array())
    setpoints = pose_line_profile(session, start, goal)
    session.recorder.event(EventKind.MOTION, "align jog",
                           **{f"delta_{k}": float(v) for k, v in
                              zip(POSE_FIELDS, delta.as_array(), strict=True)})
    run_stream(session, setpoints, goal, "align jog")


def _record_iterations(session: Session, iterations) -> None:
    for it in iterations:
        fields = {f"correction_{k}": v for k, v in zip(POSE_FIELDS, it.correction, strict=True)}
        session.recorder.event(
            EventKind.MOTION, "align iteration", iteration=it.index, source=it.source,
            error_mm=it.error_mm, error_deg=it.error_deg,
            measured_error_mm=it.measured_error_mm, jogged=it.jogged,
            max_residual_mm=it.max_residual_mm, **fields)


def align_measured(session: Session, command: str, settings: AlignSettings, out_stem: Path,
                   timeout_s: float, home: bool = False, say: Say = print) -> AlignResult:
    """Bring up, then measure (``command``), fit and jog until within tolerance.

    Args:
        command: the measurement command (``{out}``, optional ``{pose}``: docs/fitting.md).
        settings: tolerances, bounds, iterations, target.
        out_stem: measurement n is written to ``<out_stem>-measure-<n>.yaml`` (kept).
        timeout_s: per measurement command.

    Raises:
        AlignmentFault: a correction above the bound, or a failed measurement (exit 3).
        FitError, ReachError, ConfigError, InputError: a measurement that cannot be used.
        MotionAborted: not homed, or E-STOP during a jog.
    """
    bring_up(session, home, say)
    require_homed(session, "align")
    count = 0

    def measure() -> Path:
        nonlocal count
        count += 1
        out = out_stem.with_name(f"{out_stem.name}-measure-{count}.yaml")
        say(f"align: measurement {count} -> {out}")
        session.recorder.event(EventKind.MOTION, "align measure", iteration=count,
                               file=str(out))
        return run_measure_command(command, out, timeout_s, measured_pose(session)[0])

    try:
        result = align(measure, lambda delta: _jog_by(session, delta), session.mech, settings,
                       encoder_pose=lambda: measured_pose(session)[0])
    except AlignmentFault as fault:
        _record_iterations(session, fault.iterations)
        session.recorder.event(EventKind.FAULT, f"align: {fault}")
        raise
    _record_iterations(session, result.iterations)
    last = result.iterations[-1]
    session.recorder.event(EventKind.MOTION, "align done", converged=result.converged,
                           iterations=len(result.iterations), error_mm=last.error_mm,
                           error_deg=last.error_deg)
    return result
