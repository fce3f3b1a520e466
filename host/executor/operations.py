"""The operator's motions: home, jog, dock — each inside a :class:`Session`.

Every motion is refused unless the machine is in the right state, checked for reach and limits
before it starts, run under :func:`dockctl.host.executor.session.motion_guard` (Ctrl-C, SIGTERM and
every monitor become an E-STOP), and recorded.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np
from dockctl.host.devices.state import MachineEvent, MachineState
from dockctl.host.errors import InputError, MotionAborted
from dockctl.host.executor.session import Session, motion_guard
from dockctl.host.executor.stream import SCENE_PERIOD_S, Stream, StreamResult, record_pose
from dockctl.host.planning import Pose, check_reachable, forward, inverse
from dockctl.host.recording import EventKind
from dockctl.protocol.joints import JOINT_NAMES, JOINTS, POSE_FIELDS
from ruckig import InputParameter, Result, Ruckig
from ruckig import Trajectory as RuckigTrajectory

logger = logging.getLogger(__name__)

#: Jog axes by pose field (``x`` … ``roll``), in pose order.
POSE_AXES = {f.rsplit("_", 1)[0]: i for i, f in enumerate(POSE_FIELDS)}
PAIRS = {j.index: JOINT_NAMES.index(j.pair) for j in JOINTS}
ZERO_MOVE_TIMEOUT_S = 30.0


def measured_pose(session: Session) -> tuple[Pose, float]:
    """The segment pose from the encoders (forward kinematics) and the span residual (mm)."""
    joints = np.asarray(session.axes.positions())
    fk = forward(session.mech, joints)
    return Pose.from_sequence(np.asarray(fk.poses, dtype=float)), float(fk.span_error_mm)


# ---- homing -------------------------------------------------------------------------------
def park_joints(session: Session) -> np.ndarray:
    """Joint targets after homing: zero (mid-stroke), or the IK of ``homing.park_pose``.

    Raises:
        ReachError: the park pose needs a joint beyond its stroke (named).
    """
    if session.cfg.homing.park_pose is None:
        return np.zeros(8)
    pose = np.asarray(session.cfg.homing.park_pose, dtype=float)[None, :]
    check_reachable(session.mech, pose, "park pose")
    return inverse(session.mech, pose)[0]


class _SceneEvery:
    """/pose and /scene from the feedback at most every ``period_s`` (homing: no stream)."""

    def __init__(self, session: Session, period_s: float = SCENE_PERIOD_S) -> None:
        self.session, self.period_s, self.next_s = session, period_s, 0.0

    def __call__(self) -> None:
        now = time.monotonic()
        if now >= self.next_s:
            self.next_s = now + self.period_s
            s = self.session
            record_pose(s.recorder, s.mech, np.asarray(s.monitor.latest), None, now)


def _check_monitors(session: Session, scene: _SceneEvery | None = None) -> None:
    """Watchdog checks, and raise if anything tripped E-STOP (homing and profile moves)."""
    session.watchdog.check()
    if scene is not None:
        scene()
    if session.safety.tripped is not None:
        raise MotionAborted(session.safety.tripped.reason)


def home(session: Session, joints: Sequence[int] | None = None,
         progress: Callable[[str], None] | None = None) -> list[str]:
    """Home the given joints (all by default) in the configured sequence, then go to zero.

    With ``segment_mounted`` the paired joints (J1/J5 …) are added and home together.

    Returns:
        The joints homed, in order.

    Raises:
        MotionAborted: a joint failed (named, with the reason; it stays un-homed).
    """
    cfg = session.cfg
    wanted = set(range(8)) if not joints else set(joints)
    if cfg.segment_mounted:
        wanted |= {PAIRS[j] for j in wanted}
    session.machine.require(MachineState.ENABLED, MachineState.HOMED, action="home")
    park = park_joints(session)  # checked before anything moves
    abort = threading.Event()
    done: list[str] = []
    rec = session.recorder
    scene = _SceneEvery(session)
    with motion_guard(session, "homing"):
        session.machine.handle(MachineEvent.START, "homing")
        for group in cfg.homing.sequence:
            group = tuple(j for j in group if j in wanted)
            if not group:
                continue
            names = ", ".join(JOINT_NAMES[j] for j in group)
            if progress is not None:
                progress(f"homing {names}")
            rec.event(EventKind.HOMING, f"homing {names}")
            session.axes.home_group(group, abort, check=lambda: _check_monitors(session, scene))
            done.extend(JOINT_NAMES[j] for j in group)
            rec.event(EventKind.HOMING, f"homed {names}")
        targets = {j: float(park[j]) for j in sorted(wanted)}
        velocity = {j: 0.5 * session.mech.joints[j].limit(1) for j in targets}
        if progress is not None:
            progress("moving to zero" if cfg.homing.park_pose is None
                     else "moving to the park pose")
        session.axes.profile_move(targets, velocity, abort, ZERO_MOVE_TIMEOUT_S,
                                  check=lambda: _check_monitors(session, scene))
        lost = [d for j, d in enumerate(session.axes.drives) if j in wanted and not d.homed]
        if lost:
            raise MotionAborted("homing done but " + ", ".join(
                f"{d.joint} (statusword 0x{(d.statusword or 0):04X})" for d in lost)
                + " do not report homed")
        session.machine.handle(MachineEvent.HOMING_FINISH, "homing moves done")
    session.machine.confirm_homed(all(d.homed for d in session.axes.drives), "all joints homed",
                                  homing_done=True)
    return done


# ---- jerk-limited pose moves ----------------------------------------------------------------
def _ruckig_unit_profile(v: float, a: float, j: float, period_s: float) -> np.ndarray:
    """Rest-to-rest 0 → 1 of a path parameter, sampled at ``period_s`` (last sample = 1)."""
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [1.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = RuckigTrajectory(1)
    if Ruckig(1).calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise InputError("ruckig could not time the jog")
    n = max(2, math.ceil(traj.duration / period_s) + 1)
    s = np.array([traj.at_time(min(k * period_s, traj.duration))[0][0] for k in range(n)])
    s[-1] = 1.0
    return s


def _derivative_excess(joints: np.ndarray, period_s: float, limits: np.ndarray) -> float:
    """Largest ratio |d^k q/dt^k| / limit_k (k = 1..3) of a sampled profile."""
    worst = 0.0
    d = joints
    for k in (1, 2, 3):
        d = np.diff(d, axis=0) / period_s
        if len(d):
            worst = max(worst, float(np.max(np.abs(d) / limits[:, k])))
    return worst


def pose_line_profile(session: Session, start: Pose, goal: Pose,
                      max_speed_mm_s: float | None = None) -> np.ndarray:
    """A jerk-limited straight line in pose space, as joint setpoints at the stream period.

    The path parameter follows ruckig's time-optimal rest-to-rest profile with limits scaled
    from the joints' limits; the sampled joint profile is checked against every limit and
    slowed until it holds. ``max_speed_mm_s`` caps the segment's speed along the line.

    Raises:
        ReachError: a pose on the line needs a joint beyond its stroke (named).
    """
    mech, period = session.mech, session.cfg.stream.period_s
    p0, p1 = start.as_array(), goal.as_array()
    s_fine = np.linspace(0.0, 1.0, 201)
    path = p0 + s_fine[:, None] * (p1 - p0)
    check_reachable(mech, path, "jog")
    q = inverse(mech, path)
    dq_ds = np.max(np.abs(np.gradient(q, s_fine, axis=0)), axis=0)
    limits = np.array([[js.limit(k) for k in range(4)] for js in mech.joints])
    moving = dq_ds > 1e-12
    if not moving.any():
        return inverse(mech, np.stack([p0, p1]))
    scale = 0.95
    for _ in range(8):
        v = scale * float(np.min(limits[moving, 1] / dq_ds[moving]))
        length_mm = float(np.linalg.norm(p1[:3] - p0[:3]))
        if max_speed_mm_s is not None and length_mm > 0.0:
            v = min(v, max_speed_mm_s / length_mm)
        a = scale * float(np.min(limits[moving, 2] / dq_ds[moving]))
        j = scale * float(np.min(limits[moving, 3] / dq_ds[moving]))
        s = _ruckig_unit_profile(v, a, j, period)
        joints = inverse(mech, p0 + s[:, None] * (p1 - p0))
        if _derivative_excess(joints, period, limits) <= 1.0:
            return joints
        scale *= 0.8
    raise InputError("could not time the jog within the joint limits")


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


# ---- dock -----------------------------------------------------------------------------------
def sample_trajectory(traj, period_s: float) -> np.ndarray:
    """Joint setpoints of a planned trajectory at the stream period (end held at T)."""
    T = traj.duration_s
    n = max(2, math.ceil(T / period_s - 1e-9) + 1)
    t = np.minimum(np.arange(n) * period_s, T)
    return np.asarray(traj.joint_jets(t)[0], dtype=float)


def resample_profile(times_s: np.ndarray, joints: np.ndarray, period_s: float) -> np.ndarray:
    """A stored profile (profile.csv) at the stream period (cubic spline if periods differ)."""
    T = float(times_s[-1])
    n = max(2, math.ceil(T / period_s - 1e-9) + 1)
    t = np.minimum(np.arange(n) * period_s, T)
    if len(times_s) == n and np.allclose(times_s, t, atol=1e-9):
        return np.asarray(joints, dtype=float)
    from scipy.interpolate import CubicSpline

    return CubicSpline(times_s, joints, axis=0, bc_type="clamped")(t)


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
