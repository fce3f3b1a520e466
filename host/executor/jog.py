"""Jogs: the segment along or around one pose axis (a jerk-limited pose line, streamed), or
one joint alone with no segment mounted (profile position mode)."""

from __future__ import annotations

import math
import threading

from dockctl.host.devices.state import MachineEvent, MachineState
from dockctl.host.errors import InputError
from dockctl.host.executor.motion import measured_pose, run_stream
from dockctl.host.executor.profiles import pose_line_profile
from dockctl.host.executor.session import Session
from dockctl.host.executor.stop_reaction import motion_guard
from dockctl.host.executor.stream import StreamResult
from dockctl.host.planning import Pose
from dockctl.protocol.joints import JOINT_NAMES, POSE_FIELDS

#: Jog axes by pose field (``x`` … ``roll``), in pose order.
POSE_AXES = {f.rsplit("_", 1)[0]: i for i, f in enumerate(POSE_FIELDS)}


def jog_pose(session: Session, axis: str, delta: float) -> StreamResult:
    """Move the segment by ``delta`` along/around one pose axis (mm or deg).

    Raises:
        InputError: unknown axis, a delta beyond the configured jog limit, unreachable.
        MotionAborted: not homed, or E-STOP during the move.
    """
    if axis not in POSE_AXES:
        raise InputError(f"unknown jog axis {axis!r}: x, y, z (mm) or yaw, pitch, roll (deg), "
                         "or J1..J8 with --unloaded")
    tol = session.cfg.tolerances
    limit = tol.jog_max_mm if POSE_AXES[axis] < 3 else tol.jog_max_deg
    if not math.isfinite(delta) or abs(delta) > limit:
        raise InputError(f"jog {axis} {delta}: beyond the jog limit ±{limit}")
    session.machine.require(MachineState.HOMED, action="jog (home first)")
    start, _ = measured_pose(session)
    target = start.as_array()
    target[POSE_AXES[axis]] += delta
    goal = Pose.from_sequence(target)
    setpoints = pose_line_profile(session, start, goal)  # slot 0: the stream sets it (measured)
    return run_stream(session, setpoints, goal, "jog")


def jog_joint(session: Session, joint: int, delta: float) -> None:
    """Move one joint alone (profile position mode); only with no segment mounted.

    Raises:
        InputError: a segment is mounted, or the target is beyond the stroke.
        MotionAborted: not homed, or a fault during the move.
    """
    cfg, mech = session.cfg, session.mech
    if cfg.segment_mounted:
        raise InputError(f"jog {JOINT_NAMES[joint]} --unloaded refused: configuration says a "
                         "segment is mounted (segment_mounted: true)")
    session.machine.require(MachineState.HOMED, action="jog (home first)")
    spec = mech.joints[joint]
    current = session.axes.positions()[joint]
    target = current + delta
    if abs(target) > spec.limit(0):
        raise InputError(f"{JOINT_NAMES[joint]} would need {target:+.3f} {spec.unit}, stroke is "
                         f"±{spec.limit(0):g} {spec.unit}")
    abort = threading.Event()
    with motion_guard(session, "jog"):
        session.machine.handle(MachineEvent.START, f"jog {JOINT_NAMES[joint]}")
        session.axes.profile_move({joint: target}, {joint: 0.5 * spec.limit(1)}, abort,
                                  timeout_s=abs(delta) / (0.5 * spec.limit(1)) + 10.0)
        session.machine.handle(MachineEvent.FINISH, "jog done")
