"""Homing, as its timeline: refuse unless enabled, check the park pose, home each group of
the configured sequence (the paired joints together with a segment mounted), move to zero or
the park pose, confirm every drive reports homed. :func:`bring_up` is what every motion verb
does first: connect, enable, and home if asked (always on fresh embedded drives).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

import numpy as np
from dockctl.host.devices.state import MachineEvent, MachineState
from dockctl.host.errors import MotionAborted
from dockctl.host.executor.session import Session
from dockctl.host.executor.stop_reaction import motion_guard
from dockctl.host.executor.stream import SCENE_PERIOD_S, record_pose
from dockctl.host.planning import check_reachable, inverse
from dockctl.host.recording import EventKind
from dockctl.protocol.joints import JOINT_NAMES, JOINTS

#: Each joint's partner on the other stage (J1 <-> J5 ...).
PAIRS = {j.index: JOINT_NAMES.index(j.pair) for j in JOINTS}
ZERO_MOVE_TIMEOUT_S = 30.0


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


def _check_switches(session: Session, group: Sequence[int]) -> None:
    """No limit switch can be active at a home position (methods 17/18 home where their
    switch releases, 19-22 on a home switch inside the stroke): one that reads active there
    is stuck or miswired, and the stroke end it guards is unguarded.

    Raises:
        MotionAborted: naming the joint and the switch.
    """
    for j in group:
        for side in session.axes.limit_switches(j):
            raise MotionAborted(f"{JOINT_NAMES[j]}: homing failed: {side} limit switch active "
                                "at the home position (a stuck switch or its wiring): check "
                                "the switch before homing again")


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
            _check_switches(session, group)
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


def homes_first(session: Session, want_home: bool) -> bool:
    """Whether :func:`bring_up` homes (asked, or fresh embedded drives, always un-homed)."""
    return want_home or session.bus_config.embedded


def bring_up(session: Session, want_home: bool, say: Callable[[str], None] = print) -> None:
    """Connect, enable, and home if asked (always on fresh embedded drives)."""
    session.connect()
    session.enable()
    if homes_first(session, want_home):
        if session.bus_config.embedded:
            say("embedded virtual axes: homing first (fresh drives are un-homed)")
        home(session, None, progress=say)
