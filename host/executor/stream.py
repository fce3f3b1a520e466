"""Streaming a joint profile to the eight drives in interpolated position mode (mode 7).

Follows the host rules of docs/protocol.md §9 as one object with phases, after Klipper's
``toolhead.py``: :meth:`Stream.prefill` (slots 0..lookahead), :meth:`Stream.confirm_prefill` (each drive's buffer read back),
:meth:`Stream.arm` (all eight to
mode 7 with bit 4, no SYNC in between), :meth:`Stream.start` (one start SYNC), :meth:`Stream.run`
(keep every drive ``lookahead`` ahead, SYNC every 100 ms, watchdog, health) and
:meth:`Stream.finish`. The slot arithmetic is the pure :class:`StreamClock`.

The drives consume by their own clock, so host jitter shorter than the lookahead changes
nothing. The host watches its own margin (what the drives still hold) on the receive thread and
stops with "stream margin below 50 ms" before the drives would run dry; a longer stall still ends
in the drives' controlled stop (EMCY 0xFF01) — never a late move.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from dockctl.host.devices.axes import Axes
from dockctl.host.devices.state import MachineEvent
from dockctl.host.errors import InputError, MotionAborted
from dockctl.host.executor.clock import SendCounter, StreamClock, StreamTiming
from dockctl.host.executor.monitor import FeedbackMonitor, StreamContext, Watchdog
from dockctl.host.executor.safety import Safety
from dockctl.host.executor.start_check import check_stream_start
from dockctl.host.planning.kinematics import forward, zero_support_points_mm
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.recording import EventKind
from dockctl.host.transport.bus_clock import wall_time_s
from dockctl.protocol.cia402 import SW_IP_MODE_ACTIVE, SW_TARGET_REACHED, Command, OpMode
from dockctl.protocol.frames import Sync
from dockctl.protocol.timing import DEFAULT_SYNC_CYCLE_US, slots_for, sync_counter_after

logger = logging.getLogger(__name__)

SYNC_CYCLE_S = DEFAULT_SYNC_CYCLE_US / 1e6
SCENE_PERIOD_S = 0.1
LOOP_SLEEP_S = 0.002
#: After the last slot's due time, how long the drives have to report the END slot.
FINISH_TIMEOUT_S = 2.0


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
        min_margin_s: smallest stream margin seen on feedback (what the drives still held).
        backlog_p99_s: receive backlog p99 over the session so far.
    """

    duration_s: float
    slots: int
    max_following: tuple[float, ...]
    max_span_error_mm: float
    final_positions: tuple[float, ...]
    periods_incomplete: int
    feedback_frames_lost: int = 0
    min_margin_s: float = float("inf")
    backlog_p99_s: float = 0.0


class Stream:
    """One stream of ``setpoints`` (N, 8), one row per interpolation period.

    Args:
        axes: the connected, enabled drives.
        mech: mechanism (forward kinematics for /pose and /scene).
        safety: trips E-STOP.
        monitor: the receive-thread feedback monitor (subscribed through the drives).
        watchdog: the motion-thread checks.
        recorder: the recording (a null recorder records nothing).
        setpoints: (N, 8) J1..J8 positions, mm/deg, at the configured stream period.
        goal_pose: the pose drawn as the goal on /scene (None: the measured pose).
        progress: called with the fraction done.
        stall: test hook, called with the motion time each loop (may sleep: a host stall).

    Raises:
        InputError: the profile is malformed.
        MotionAborted: it would not start smoothly from the measured joints (start_check).
    """

    def __init__(self, axes: Axes, mech: Mechanism, safety: Safety, monitor: FeedbackMonitor,
                 watchdog: Watchdog, recorder, setpoints: np.ndarray, goal_pose=None,
                 progress: Callable[[float], None] | None = None,
                 stall: Callable[[float], None] | None = None) -> None:
        self.axes, self.mech, self.safety = axes, mech, safety
        self.monitor, self.watchdog, self.recorder = monitor, watchdog, recorder
        self.settings = settings = axes.settings
        measured, self.sp = np.asarray(axes.positions()), _checked_profile(setpoints)
        # no step, ever: the measured joints rigid, slot 0 where they stand, every limit held
        self.start_check = check_stream_start(mech, measured, self.sp, settings.stream_period_s,
                                              monitor.limits.rigid_tolerance_mm)
        self.sp[0] = measured  # the drives' own position, within quantisation
        self.goal_pose = goal_pose
        self.progress = progress or (lambda fraction: None)
        self.stall = stall
        lookahead = slots_for(settings.lookahead_s, settings.stream_period_us)
        self.timing = StreamTiming(settings.stream_period_s, len(self.sp),
                                   min(lookahead, len(self.sp) - 1) or 1, axes.buffer_slots)
        self.clock = StreamClock(self.timing, len(axes.drives))
        self.sent = SendCounter()
        self._sync_counter = 1
        self._gaps_before = sum(d.feedback_gaps for d in axes.drives)

    # ---- phases -------------------------------------------------------------------------------
    def run(self) -> StreamResult:
        """prefill → arm → start → run → finish.

        Raises:
            MotionAborted: E-STOP during the stream (with its reason).
        """
        self.axes.enable(OpMode.INTERPOLATED_POSITION)
        self.safety.machine.handle(MachineEvent.START, "stream start")
        self.recorder.event(EventKind.MOTION, "stream start", slots=self.timing.slots,
                            start_span_error_mm=self.start_check.span_error_mm,
                            start_step=list(self.start_check.start_step),
                            period_s=self.timing.period_s,
                            lookahead_s=self.timing.lookahead_slots * self.timing.period_s)
        self.prefill()
        self.confirm_prefill()
        self.arm()
        self.start()
        try:
            self.loop()
        finally:
            self.monitor.end()
        return self.finish()

    def prefill(self) -> None:
        """Slots 0..lookahead into every drive's buffer (rule 3)."""
        for k in range(self.timing.prefill_slots):
            self._send_slot(k)
        self._abort_if_tripped()

    def confirm_prefill(self) -> None:
        """Every drive holds the whole prefill before the start SYNC (rule 5): read back
        0x60C4:04 (setpoints buffered). A path that delays setpoint frames (a gateway, a busy
        drive) then delays the start instead of underrunning slot 0 or 1; a drive that does
        not hold them within the state timeout trips before anything moves."""
        want = self.timing.prefill_slots
        deadline = time.monotonic() + self.settings.state_timeout_s
        while True:
            held = self.axes.buffered_setpoints()
            short = [(d.joint, n) for d, n in zip(self.axes.drives, held, strict=True)
                     if n < want]
            if not short or self.safety.tripped is not None:
                break
            if time.monotonic() > deadline:
                joint, n = short[0]
                self.safety.trip(f"{joint} holds {n} of the {want} prefilled setpoints after "
                                 f"{self.settings.state_timeout_s:g} s: not starting", joint=joint)
                break
            time.sleep(0.02)
        self._abort_if_tripped()

    def arm(self) -> None:
        """Mode 7 with bit 4 on all eight, no SYNC between the first and the last (rule 4)."""
        for d in self.axes.drives:
            d.send_control(Command.ENABLE_OPERATION.value | 0x10, OpMode.INTERPOLATED_POSITION)
        for d in self.axes.drives:
            d.wait_for(lambda x: bool((x.statusword or 0) & SW_IP_MODE_ACTIVE)
                       or self.safety.tripped is not None, self.settings.state_timeout_s,
                       "ip mode active")
        self._abort_if_tripped()

    def start(self) -> None:
        """One start SYNC: slot 0 is due now on every drive."""
        start_s = wall_time_s()
        self.axes.link.send_message(*Sync(self._sync_counter).encode())
        self.clock.start(start_s)
        self.host_t0 = self.axes.link.clock.host_time_s(start_s)
        self.monitor.begin(StreamContext(self.sp, self.clock, self.sent))
        period = self.timing.period_s
        for k in range(self.timing.prefill_slots):
            self.recorder.setpoint(k * period, self.host_t0 + k * period, self.sp[k])

    def loop(self) -> None:
        """Keep the drives ``lookahead`` ahead until they report the END slot."""
        end_time = (self.timing.slots - 1) * self.timing.period_s
        next_sync, next_report, done_since = 1, 0.0, None
        while True:
            self._abort_if_tripped()
            now = wall_time_s()
            if self.stall is not None:
                self.stall(self.clock.motion_time_s(now))
                now = wall_time_s()
            motion_t = self.clock.motion_time_s(now)
            self._send_due(now)
            if next_sync * SYNC_CYCLE_S <= motion_t <= end_time + SYNC_CYCLE_S:
                self._sync_counter = sync_counter_after(self._sync_counter)
                self.axes.link.send_message(*Sync(self._sync_counter).encode())
                next_sync += 1
            self.watchdog.check(streaming=motion_t > 0.1, now_s=now)
            if motion_t >= next_report:
                next_report = motion_t + SCENE_PERIOD_S
                self._report(now, motion_t, end_time)
            if motion_t >= end_time:
                if self._drives_finished():
                    done_since = now if done_since is None else done_since
                    if now - done_since > 3 * self.timing.period_s:
                        return
                elif motion_t > end_time + FINISH_TIMEOUT_S:
                    self.safety.trip("stream did not finish: drives never reported the END slot")
                    continue
            time.sleep(LOOP_SLEEP_S)

    def finish(self) -> StreamResult:
        """Clear bit 4 (rule 7), back to HOMED, record the final pose."""
        for d in self.axes.drives:
            d.send_control(Command.ENABLE_OPERATION.value, OpMode.INTERPOLATED_POSITION)
        self.safety.machine.handle(MachineEvent.FINISH, "stream done")
        final = tuple(self.axes.positions())
        record_pose(self.recorder, self.mech, np.asarray(final), self.goal_pose, time.monotonic())
        end_time = (self.timing.slots - 1) * self.timing.period_s
        self.recorder.event(EventKind.MOTION, "stream done", duration_s=end_time)
        self.progress(1.0)
        mon = self.monitor
        return StreamResult(
            duration_s=end_time,
            slots=self.timing.slots,
            max_following=tuple(float(x) for x in mon.max_following),
            max_span_error_mm=mon.max_span_error_mm,
            final_positions=final,
            periods_incomplete=mon.periods_incomplete,
            feedback_frames_lost=sum(d.feedback_gaps for d in self.axes.drives)
            - self._gaps_before,
            min_margin_s=mon.min_margin_s,
            backlog_p99_s=self.axes.link.clock.stats().p99_s,
        )

    # ---- pieces -------------------------------------------------------------------------------
    def _send_slot(self, k: int) -> None:
        end = k == self.timing.slots - 1
        row = self.sp[k]
        for j, d in enumerate(self.axes.drives):
            d.send_setpoint(float(row[j]), k, end=end)
        self.sent.highest = k

    def _send_due(self, now_s: float) -> None:
        """Every slot up to the clock's horizon (at most what is due: no work grows with lag)."""
        period = self.timing.period_s
        for k in range(self.sent.highest + 1, self.clock.horizon(now_s) + 1):
            self._send_slot(k)
            self.recorder.setpoint(k * period, self.host_t0 + k * period, self.sp[k])

    def _report(self, now_s: float, motion_t: float, end_time: float) -> None:
        """/stream/health, /pose and /scene, progress (about 10 Hz)."""
        link_clock = self.axes.link.clock
        self.recorder.stream_health(
            link_clock.host_time_s(now_s), motion_t, link_clock.backlog_s(now_s),
            self.clock.margin_s(self.sent.highest, now_s), self.sent.highest,
            self.clock.drive_slot(now_s))
        record_pose(self.recorder, self.mech, self.monitor.latest, self.goal_pose,
                    link_clock.host_time_s(now_s))
        self.progress(min(1.0, motion_t / max(end_time, 1e-9)))

    def _drives_finished(self) -> bool:
        return all(((d.statusword or 0) & SW_TARGET_REACHED)
                   and not ((d.statusword or 0) & SW_IP_MODE_ACTIVE) for d in self.axes.drives)

    def _abort_if_tripped(self) -> None:
        if self.safety.tripped is not None:
            raise MotionAborted(self.safety.tripped.reason)


def _checked_profile(setpoints) -> np.ndarray:
    """The profile as a float array (a copy), checked to be finite rows of eight joints.

    Raises:
        InputError: malformed."""
    sp = np.array(setpoints, dtype=float)
    if sp.ndim != 2 or sp.shape[1] != 8 or len(sp) < 2 or not np.isfinite(sp).all():
        raise InputError("profile must be at least 2 finite rows of 8 joint positions")
    return sp


def record_pose(recorder, mech: Mechanism, joints: np.ndarray, goal_pose, host_s: float) -> None:
    """/pose/feedback and /scene from joint positions (nothing while any is unknown)."""
    if not np.isfinite(joints).all():
        return
    fk = forward(mech, joints)
    pose = np.asarray(fk.poses, dtype=float)
    recorder.pose(host_s, pose, float(fk.span_error_mm))
    q0 = zero_support_points_mm(mech)
    supports = (q0[0] + joints[0:3], q0[1] + joints[4:7])
    recorder.scene(pose, supports, goal_pose if goal_pose is not None else pose)
