"""Streaming a joint profile to the eight drives in interpolated position mode (mode 7).

Follows the host rules of docs/protocol.md §9: pre-fill ``lookahead`` worth of slots, arm all
drives, one start SYNC, then keep every drive's highest sent slot about ``lookahead`` ahead of
the drives' clock (estimated from the host clock at the start SYNC), with SYNC every 100 ms for
clock alignment. The drives consume by their own clock, so host jitter shorter than the
lookahead changes nothing; a longer stall ends in the drives' controlled stop (EMCY 0xFF01) and
the host's E-STOP "setpoint underrun" — never a late move.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dockctl.protocol.cia402 import SW_IP_MODE_ACTIVE, SW_TARGET_REACHED, Command, OpMode
from dockctl.protocol.frames import Sync
from dockctl.protocol.timing import DEFAULT_SYNC_CYCLE_US, slots_for, sync_counter_after, unwrap_slot

from dockctl.host.devices.axes import Axes
from dockctl.host.devices.state import MachineState
from dockctl.host.errors import InputError, MotionAborted
from dockctl.host.executor.safety import PLAUSIBLE_SLOTS, Safety, StreamMonitor, check_heartbeats
from dockctl.host.planning.kinematics import forward, zero_support_points_mm
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.recording import EventKind

logger = logging.getLogger(__name__)

SYNC_CYCLE_S = DEFAULT_SYNC_CYCLE_US / 1e6
SCENE_PERIOD_S = 0.1
LOOP_SLEEP_S = 0.002


@dataclass(frozen=True)
class StreamResult:
    """What a finished stream measured.

    Attributes:
        duration_s: motion time of the last slot.
        slots: number of slots streamed.
        max_following: per joint, largest |setpoint − feedback| seen, mm/deg.
        max_span_error_mm: largest change of the support-point distance.
        final_positions: J1..J8 after the move, mm/deg.
        periods_incomplete: feedback periods with a frame missing.
        feedback_frames_lost: TPDO1 frames missing by the drives' period counters.
    """

    duration_s: float
    slots: int
    max_following: tuple[float, ...]
    max_span_error_mm: float
    final_positions: tuple[float, ...]
    periods_incomplete: int
    feedback_frames_lost: int = 0


def stream_profile(
    axes: Axes,
    mech: Mechanism,
    safety: Safety,
    monitor: StreamMonitor,
    setpoints: np.ndarray,
    recorder=None,
    goal_pose=None,
    progress: Callable[[float], None] | None = None,
    stall: Callable[[float], None] | None = None,
) -> StreamResult:
    """Stream ``setpoints`` (N, 8), one row per interpolation period, to the drives.

    Args:
        axes: the connected, enabled drives.
        mech: mechanism (forward kinematics for /pose and /scene).
        safety: trips E-STOP.
        monitor: the receive-thread monitor (already subscribed through the drives).
        setpoints: (N, 8) J1..J8 positions, mm/deg, at the configured stream period.
        recorder: the open recording, or None.
        goal_pose: the pose drawn as the goal on /scene.
        progress: called with the fraction done.
        stall: test hook, called with the motion time each loop (may sleep: a host stall).

    Raises:
        MotionAborted: E-STOP during the stream (with its reason).
        InputError: the profile does not start at the current position.
    """
    cfg = axes.cfg
    machine = safety.machine
    period = cfg.stream_period_s
    sp = np.asarray(setpoints, dtype=float)
    if sp.ndim != 2 or sp.shape[1] != 8 or len(sp) < 2 or not np.isfinite(sp).all():
        raise InputError("profile must be at least 2 finite rows of 8 joint positions")
    n = len(sp)
    current = np.asarray(axes.positions())
    jump = np.abs(sp[0] - current)
    if (jump > np.asarray(cfg.following_error) / 2).any():
        j = int(np.argmax(jump - np.asarray(cfg.following_error)))
        raise InputError(f"profile starts {jump[j]:.3f} away from J{j + 1}'s position "
                         f"{current[j]:.3f}: plan from the current pose")
    lookahead = min(slots_for(cfg.lookahead_s, cfg.stream_period_us), n - 1)
    drives = axes.drives
    gaps_before = sum(d.feedback_gaps for d in drives)
    monitor.setpoints = sp
    monitor.reset_slots(0)
    axes.enable(OpMode.INTERPOLATED_POSITION)
    machine.to(MachineState.MOVING, "stream start")
    if recorder is not None:
        recorder.event(EventKind.MOTION, "stream start", slots=n, period_s=period,
                       lookahead_s=lookahead * period)

    def send_slot(k: int) -> None:
        end = k == n - 1
        row = sp[k]
        for j, d in enumerate(drives):
            d.send_setpoint(float(row[j]), k, end=end)

    def abort_if_tripped() -> None:
        if safety.tripped is not None:
            raise MotionAborted(safety.tripped.reason)

    for k in range(lookahead + 1):  # pre-fill slots 0..L
        send_slot(k)
    abort_if_tripped()
    for d in drives:  # arm (rule 4): no SYNC between the first and the last
        d.send_control(Command.ENABLE_OPERATION.value | 0x10, OpMode.INTERPOLATED_POSITION)
    for d in drives:
        d.wait_for(lambda x: bool((x.statusword or 0) & SW_IP_MODE_ACTIVE)
                   or safety.tripped is not None, cfg.state_timeout_s, "ip mode active")
    abort_if_tripped()
    counter = 1
    axes.link.send_message(*Sync(counter).encode())
    host_t0 = time.monotonic()
    monitor.reset_slots(0, host_t0)
    monitor.active = True
    if recorder is not None:
        for k in range(lookahead + 1):
            recorder.setpoint(k * period, host_t0 + k * period, sp[k])
    next_slot = lookahead + 1
    next_sync = 1
    next_scene = 0.0
    end_time = (n - 1) * period
    done_since: float | None = None
    while True:
        abort_if_tripped()
        now = time.monotonic()
        motion_t = now - host_t0
        if stall is not None:
            stall(motion_t)
            now = time.monotonic()
            motion_t = now - host_t0
        # Rule 5: the drives' clock decides. Estimate their slot from the host clock, but
        # never run ahead of what their TPDO1 counters say (a loaded drive whose clock fell
        # behind would otherwise overflow its buffer).
        est = int(motion_t / period)
        fresh = [d.feedback for d in drives
                 if d.feedback is not None and d.feedback.host_time_s > host_t0 + period]
        if len(fresh) == len(drives):
            slots = [unwrap_slot(f.period_counter, est) for f in fresh]
            if all(abs(k - est) < PLAUSIBLE_SLOTS for k in slots):
                est = min(est, min(slots) + 1)
        horizon = est + lookahead
        while next_slot < n and next_slot <= horizon:
            send_slot(next_slot)
            if recorder is not None:
                recorder.setpoint(next_slot * period, host_t0 + next_slot * period, sp[next_slot])
            next_slot += 1
        if motion_t >= next_sync * SYNC_CYCLE_S and motion_t <= end_time + SYNC_CYCLE_S:
            counter = sync_counter_after(counter)
            axes.link.send_message(*Sync(counter).encode())
            next_sync += 1
        check_heartbeats(drives, cfg, safety, now)
        stale = [d for d in drives if d.feedback is None
                 or now - d.feedback.host_time_s > cfg.feedback_timeout_s]
        if stale and motion_t > 0.1:
            safety.trip(f"{stale[0].joint}: feedback lost (no TPDO1 for "
                        f"{(now - (stale[0].feedback.host_time_s if stale[0].feedback else host_t0)) * 1000:.0f} ms)",
                        stale[0].joint)
            continue
        if motion_t >= next_scene:
            next_scene = motion_t + SCENE_PERIOD_S
            _record_pose(recorder, mech, monitor.latest, goal_pose, now)
            if progress is not None:
                progress(min(1.0, motion_t / max(end_time, 1e-9)))
        if motion_t >= end_time:
            finished = all(((d.statusword or 0) & SW_TARGET_REACHED)
                           and not ((d.statusword or 0) & SW_IP_MODE_ACTIVE) for d in drives)
            if finished:
                if done_since is None:
                    done_since = now
                if now - done_since > 3 * period:
                    break
            elif motion_t > end_time + 2.0:
                safety.trip("stream did not finish: drives never reported the END slot")
                continue
        time.sleep(LOOP_SLEEP_S)
    monitor.active = False
    for d in drives:  # rule 7: clear bit 4
        d.send_control(Command.ENABLE_OPERATION.value, OpMode.INTERPOLATED_POSITION)
    machine.to(MachineState.HOMED, "stream done")
    final = tuple(axes.positions())
    _record_pose(recorder, mech, np.asarray(final), goal_pose, time.monotonic())
    if recorder is not None:
        recorder.event(EventKind.MOTION, "stream done", duration_s=end_time)
    if progress is not None:
        progress(1.0)
    return StreamResult(
        duration_s=end_time,
        slots=n,
        max_following=tuple(float(x) for x in monitor.max_following),
        max_span_error_mm=monitor.max_span_error_mm,
        final_positions=final,
        periods_incomplete=monitor.periods_incomplete,
        feedback_frames_lost=sum(d.feedback_gaps for d in drives) - gaps_before,
    )


def _record_pose(recorder, mech: Mechanism, joints: np.ndarray, goal_pose, now: float) -> None:
    if recorder is None or not np.isfinite(joints).all():
        return
    fk = forward(mech, joints)
    pose = np.asarray(fk.poses, dtype=float)
    recorder.pose(now, pose, float(fk.span_error_mm))
    q0 = zero_support_points_mm(mech)
    supports = (q0[0] + joints[0:3], q0[1] + joints[4:7])
    recorder.scene(pose, supports, goal_pose if goal_pose is not None else pose)
