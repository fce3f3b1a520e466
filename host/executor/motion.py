"""What every motion does on the session: read where the segment stands, stream a joint
profile under the motion guard, verify where it ended.

The stream is built here from the session's own observers (drives, safety, feedback monitor,
watchdog, recording — attached once, when the session opened), so every motion module (home,
jog, dock, fit dock, align, replay) streams the same way and none of them wires them again.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from dockctl.host.devices.state import MachineState
from dockctl.host.errors import MotionAborted
from dockctl.host.executor.session import Session
from dockctl.host.executor.stop_reaction import motion_guard
from dockctl.host.executor.stream import Stream, StreamResult
from dockctl.host.planning import Pose, forward


def measured_pose(session: Session) -> tuple[Pose, float]:
    """The segment pose from the encoders (forward kinematics) and the span residual (mm)."""
    joints = np.asarray(session.axes.positions())
    fk = forward(session.mech, joints)
    return Pose.from_sequence(np.asarray(fk.poses, dtype=float)), float(fk.span_error_mm)


def require_homed(session: Session, verb: str) -> None:
    """Refuse a motion on an un-homed machine, naming why.

    Raises:
        MotionAborted: not homed (with the joints or the lost-position reason).
    """
    if session.machine.state is MachineState.HOMED:
        return
    why = session.machine.position_lost or ", ".join(
        d.joint for d in session.axes.drives if not d.homed) + " un-homed"
    raise MotionAborted(f"{verb} refused: machine is not homed ({why}; use --home)")


def run_stream(session: Session, setpoints: np.ndarray, goal: Pose | None, what: str,
               progress: Callable[[float], None] | None = None,
               stall: Callable[[float], None] | None = None) -> StreamResult:
    """Stream a joint profile under the motion guard (E-STOP on any trip)."""
    session.machine.require(MachineState.HOMED, action=what)
    # checked before the guard: a stream that would not start smoothly from the measured
    # joints is refused with nothing sent (no e-stop: nothing moved)
    stream = Stream(session.axes, session.mech, session.safety, session.monitor,
                    session.watchdog, session.recorder, setpoints,
                    goal_pose=None if goal is None else goal.as_array(),
                    progress=progress, stall=stall)
    with motion_guard(session, what):
        result = stream.run()
    return result


def check_final_pose(session: Session, goal: Pose) -> tuple[Pose, np.ndarray]:
    """Measured pose vs goal: (pose, error [x,y,z mm, α,β,γ deg]).

    Raises:
        MotionAborted: outside the configured tolerance.
    """
    pose, _ = measured_pose(session)
    err = pose.as_array() - goal.as_array()
    tol_mm, tol_deg = session.cfg.tolerances.final_pose_mm, session.cfg.tolerances.final_pose_deg
    if np.max(np.abs(err[:3])) > tol_mm or np.max(np.abs(err[3:])) > tol_deg:
        raise MotionAborted(f"final pose {pose} misses goal {goal} (error "
                            f"{np.array2string(err, precision=4)}; tolerance {tol_mm} mm, "
                            f"{tol_deg} deg)")
    return pose, err
