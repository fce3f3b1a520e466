"""The monitors: what the host watches on the bus, each tripping E-STOP with its own reason.

Two kinds, both on frame time (:mod:`dockctl.host.transport.bus_clock`):

* :class:`FeedbackMonitor` runs on the receive thread, once per feedback period: it assembles
  the eight TPDO1 frames of one period counter into one record, and during a stream compares it
  with the setpoints (following error), checks the rigid body (support points 2300 mm apart),
  the limit switches and the stream margin. It is given a frozen :class:`StreamContext` by the
  stream (``begin`` / ``end``), never poked from outside.
* :class:`Watchdog` runs on the motion thread (streaming loop, homing, profile moves, the
  e-stop reaction): drive heartbeats and TPDO1 loss aged in bus time, the host's own receive
  backlog, and a bus that went silent.

Every EMCY other than 0x0000 "no error" trips, unknown codes and frames whose manufacturer
bytes are not this drive's included (recorded with their bytes); 0x0000 is recorded as
information.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from dockctl.host.devices.drive import Feedback, RemoteDrive
from dockctl.host.executor.clock import SendCounter, StreamClock
from dockctl.host.executor.safety import Safety
from dockctl.host.planning.kinematics import forward
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.recording import EventKind, NullRecorder
from dockctl.host.transport.bus_clock import BusClock, wall_time_s
from dockctl.protocol.cia402 import SW_INTERNAL_LIMIT_ACTIVE
from dockctl.protocol.emcy import EmcyCode, EmcyReport, describe_emcy
from dockctl.protocol.joints import JOINT_NAMES
from dockctl.protocol.timing import unwrap_slot

logger = logging.getLogger(__name__)

#: how long a silence must last while the host runs (no frame handled) before it trips
SILENCE_CONFIRM_S = 0.05

#: EMCY codes after which a joint's position can no longer be trusted (re-home).
POSITION_LOST_CODES = frozenset({
    EmcyCode.MOTOR_BLOCKED, EmcyCode.ENCODER_GLITCH,
    EmcyCode.POSITIVE_LIMIT_SWITCH, EmcyCode.NEGATIVE_LIMIT_SWITCH,
})

JOINT_INDEX = {name: j for j, name in enumerate(JOINT_NAMES)}

#: How far (slots) a feedback frame's period counter may be from the host clock's estimate.
PLAUSIBLE_SLOTS = 64
#: Feedback periods waiting for their last frame before the oldest is given up.
PENDING_PERIODS = 4


@dataclass(frozen=True)
class MonitorLimits:
    """Thresholds of the monitors (configs/machine.yaml ``monitors``).

    Attributes:
        following_error_mm_deg: per joint, mm/deg.
        rigid_tolerance_mm: allowed change of the support-point distance.
        heartbeat_timeout_s: a drive heartbeat older than this (bus time) is a loss.
        feedback_timeout_s: during a stream, a drive's TPDO1 older than this is a loss.
        receive_backlog_limit_s: the host handling frames this late has fallen behind.
        stream_margin_min_s: the drives holding less than this is the host falling behind.
    """

    following_error_mm_deg: tuple[float, ...]
    rigid_tolerance_mm: float
    heartbeat_timeout_s: float
    feedback_timeout_s: float
    receive_backlog_limit_s: float
    stream_margin_min_s: float


@dataclass(frozen=True)
class StreamContext:
    """What the feedback monitor needs of one running stream (frozen; the clock is live).

    Attributes:
        setpoints: (N, 8) the stream's slots, mm/deg.
        clock: the stream's clock (reports are fed in, margins read out).
        sent: the stream's send counter (``sent.highest``: highest slot sent).
    """

    setpoints: np.ndarray
    clock: StreamClock
    sent: SendCounter


class FeedbackMonitor:
    """Receive-thread monitor: one record per feedback period, checked during a stream.

    Args:
        limits: thresholds.
        mech: the mechanism (support points for the rigid-body check).
        safety: where trips go.
        recorder: the recording (default: a null recorder, which records nothing).
    """

    def __init__(self, limits: MonitorLimits, mech: Mechanism, safety: Safety,
                 recorder=None) -> None:
        self.limits = limits
        self.mech = mech
        self.safety = safety
        self.recorder = recorder if recorder is not None else NullRecorder()
        self.window = np.asarray(limits.following_error_mm_deg)
        self._lock = threading.Lock()
        self._ctx: StreamContext | None = None
        self._pending: dict[int, list] = {}
        self._ref_slot = 0
        self.latest = np.full(8, np.nan)
        self.latest_host_s = math.nan
        #: frame time before which a drive's "host heartbeat lost" is about the previous master
        #: (None: this host's heartbeat has not started): set by the session
        self.previous_master_until_s: Callable[[], float | None] = lambda: -math.inf
        self.reset_counters()

    def reset_counters(self) -> None:
        self.max_following = np.zeros(8)
        self.max_span_error_mm = 0.0
        self.min_margin_s = math.inf
        self.periods_complete = 0
        self.periods_incomplete = 0
        self.stale_frames = 0

    # ---- stream lifecycle -------------------------------------------------------------------
    def begin(self, ctx: StreamContext) -> None:
        """Start comparing against ``ctx`` (after the start SYNC)."""
        with self._lock:
            self._pending.clear()
            self._ref_slot = 0
            self.reset_counters()
            self._ctx = ctx

    def end(self) -> None:
        with self._lock:
            self._ctx = None
            self._pending.clear()

    # ---- receive thread ---------------------------------------------------------------------
    def on_emcy(self, drive: RemoteDrive, emcy: EmcyReport) -> None:
        """Every EMCY is recorded with its bytes; every code but 0x0000 trips E-STOP, whatever
        the manufacturer bytes (a frame whose bytes are not this drive's still trips)."""
        code = emcy.code
        text = describe_emcy(code)
        # the recorded name: the code's own (NETWORK_ESTOP (0x9000)), else its CiA 301 class
        named = f"{code.name} (0x{code.value:04X})" if isinstance(code, EmcyCode) else text
        if not emcy.is_error:
            # "error reset / no error": information (a condition was cleared), not a fault
            self.recorder.event(EventKind.INFO, f"{drive.joint}: {named}", joint=drive.joint,
                                raw=emcy.data().hex())
            return
        foreign = "" if emcy.kyct else " (manufacturer bytes not a KYCT statusword)"
        self.recorder.event(EventKind.FAULT, f"{drive.joint}: {named}{foreign}",
                            joint=drive.joint, raw=emcy.data().hex())
        if code is EmcyCode.HOST_HEARTBEAT_LOST and self._previous_masters(drive):
            self.recorder.event(EventKind.WARNING, f"{drive.joint}: reports the previous "
                                "command's host heartbeat lost (before this host's heartbeat "
                                "could time out): the drive's parked state, not a trip",
                                joint=drive.joint)
            return
        if code is EmcyCode.NETWORK_ESTOP:
            # Ours (already tripped: trip() is a no-op) or another process's `dockctl estop`
            # on a shared bus: either way this motion is over, with that reason.
            self.safety.trip(f"e-stop on the bus (EMCY 0x9000 from {drive.joint})", drive.joint)
            return
        if code in POSITION_LOST_CODES:
            self.safety.lose_position(f"{drive.joint}: {text}")
        self.safety.trip(f"{drive.joint}: {text.replace('(0x', '(EMCY 0x', 1)}{foreign}",
                         drive.joint)

    def _previous_masters(self, drive: RemoteDrive) -> bool:
        """Whether a "host heartbeat lost" EMCY cannot be about this host: a drive times out
        ``0x1016`` after this host's first heartbeat at the earliest, so an EMCY stamped
        before that is the previous command's heartbeat ending (a held lift parked in QUICK
        STOP ACTIVE reports it once the command is gone)."""
        until = self.previous_master_until_s()
        frame_s = getattr(drive, "emcy_frame_s", None)
        return until is None or (frame_s is not None and frame_s < until)

    def on_feedback(self, drive: RemoteDrive, fb: Feedback) -> None:
        j = JOINT_INDEX[drive.joint]
        record = self._assemble(j, fb)
        if record is None:
            return
        slot, positions, statuswords, host_s, frame_s, ctx = record
        self.recorder.feedback(slot * self._period(ctx), host_s, positions, statuswords)
        if ctx is not None:
            self._check(ctx, slot, positions, statuswords, frame_s)

    def _period(self, ctx: StreamContext | None) -> float:
        return ctx.clock.timing.period_s if ctx is not None else 0.0

    def _assemble(self, j: int, fb: Feedback):
        """Add one frame; return the period's record once all eight have come."""
        with self._lock:
            self.latest[j] = fb.position
            self.latest_host_s = fb.host_time_s
            ctx = self._ctx
            slot = unwrap_slot(fb.period_counter, self._ref_slot)
            if ctx is not None:
                if not ctx.clock.plausible(slot, fb.frame_s, PLAUSIBLE_SLOTS):
                    # sent before the drives processed the start SYNC (free-running counter):
                    # it belongs to no slot of this stream and must not be merged into one
                    self.stale_frames += 1
                    return None
                ctx.clock.report(j, slot, fb.frame_s)
            entry = self._pending.get(slot)
            if entry is None:  # [positions, statuswords, host time, frame time, frames in]
                entry = self._pending[slot] = [[math.nan] * 8, [0] * 8, fb.host_time_s,
                                               fb.frame_s, 0]
                if len(self._pending) > PENDING_PERIODS:  # the oldest never completed
                    del self._pending[next(iter(self._pending))]
                    self.periods_incomplete += 1
            if math.isnan(entry[0][j]):
                entry[4] += 1
            entry[0][j] = fb.position
            entry[1][j] = fb.statusword
            entry[2] = max(entry[2], fb.host_time_s)
            entry[3] = max(entry[3], fb.frame_s)
            if entry[4] < 8:
                return None
            del self._pending[slot]
            self._ref_slot = slot
            self.periods_complete += 1
        positions, statuswords, host_s, frame_s, _ = entry
        return (slot, np.asarray(positions), statuswords, host_s, frame_s, ctx)

    def _check(self, ctx: StreamContext, slot: int, positions: np.ndarray,
               statuswords: Sequence[int], frame_s: float) -> None:
        limited = [i for i, sw in enumerate(statuswords) if sw & SW_INTERNAL_LIMIT_ACTIVE]
        if limited:
            j = limited[0]
            self.safety.trip(f"{JOINT_NAMES[j]}: limit switch or software limit active",
                             JOINT_NAMES[j])
        fk = forward(self.mech, positions)
        span_err = abs(float(fk.span_error_mm))
        self.max_span_error_mm = max(self.max_span_error_mm, span_err)
        if span_err > self.limits.rigid_tolerance_mm:
            span = self.mech.support_x_mm[1] - self.mech.support_x_mm[0]
            self.safety.trip(f"rigid-body check: support points {span_err:.2f} mm off their "
                             f"{span:.0f} mm (tolerance {self.limits.rigid_tolerance_mm} mm): "
                             "segment strained")
        sp = ctx.setpoints
        if 0 <= slot < len(sp):
            err = np.abs(positions - sp[slot])
            self.max_following = np.maximum(self.max_following, err)
            bad = np.nonzero(err > self.window)[0]
            if bad.size:
                j = int(bad[0])
                self.safety.trip(f"{JOINT_NAMES[j]}: following error {err[j]:.3f} exceeds "
                                 f"window {self.window[j]}", JOINT_NAMES[j])
        if ctx.clock.complete(ctx.sent.highest):
            return
        margin = ctx.clock.margin_s(ctx.sent.highest, frame_s)
        self.min_margin_s = min(self.min_margin_s, margin)
        if margin < self.limits.stream_margin_min_s:
            self.safety.trip(f"stream margin below {self.limits.stream_margin_min_s * 1000:.0f} "
                             f"ms ({margin * 1000:.0f} ms of setpoints left in the drives): the "
                             "host fell behind")


class Watchdog:
    """Motion-thread checks on bus time: heartbeats, feedback loss, backlog, silence.

    Args:
        clock: the link's bus clock.
        drives: the eight drives.
        limits: thresholds.
        safety: where trips go.
    """

    def __init__(self, clock: BusClock, drives: Sequence[RemoteDrive], limits: MonitorLimits,
                 safety: Safety) -> None:
        self.clock = clock
        self.drives = drives
        self.limits = limits
        self.safety = safety
        self._silent_since: tuple[float, int] | None = None  # (wall s, frames handled then)
        self._lock = threading.Lock()  # the motion thread and the guard's thread both check

    def check(self, streaming: bool = False, now_s: float | None = None) -> None:
        """Trip on the first problem found (no-op once tripped)."""
        if self.safety.tripped is not None:
            return
        now_s = wall_time_s() if now_s is None else now_s
        with self._lock:
            reason = self.problem(streaming, now_s)
        if reason is not None:
            self.safety.trip(*reason)

    def problem(self, streaming: bool, now_s: float) -> tuple[str, str | None] | None:
        """The first problem as ``(reason, joint)``, or None."""
        lim, clock = self.limits, self.clock
        backlog = clock.backlog_s(now_s)
        if backlog > lim.receive_backlog_limit_s:
            return (f"host fell behind: receive backlog {backlog:.2f} s (limit "
                    f"{lim.receive_backlog_limit_s:g} s)", None)
        silence = clock.silence_s(now_s)
        if silence > lim.heartbeat_timeout_s and not clock.busy(now_s) and \
                self._silence_confirmed(now_s):
            return (f"no frame from any drive for {silence * 1000:.0f} ms (limit "
                    f"{lim.heartbeat_timeout_s * 1000:.0f} ms): drives silent or the host's "
                    "receive thread stalled", None)
        for d in self.drives:
            age = clock.age_s(d.heartbeat_frame_s)
            if d.heartbeat_frame_s is not None and age > lim.heartbeat_timeout_s:
                return (f"{d.joint}: heartbeat lost ({age * 1000:.0f} ms without, limit "
                        f"{lim.heartbeat_timeout_s * 1000:.0f} ms)", d.joint)
        if streaming:
            for d in self.drives:
                fb = d.feedback
                age = clock.age_s(None if fb is None else fb.frame_s)
                if age > lim.feedback_timeout_s:
                    shown = "never" if fb is None else f"{age * 1000:.0f} ms"
                    return (f"{d.joint}: feedback lost (no TPDO1 for {shown})", d.joint)
        return None

    def _silence_confirmed(self, now_s: float) -> bool:
        """A silence counts only if no frame was handled for :data:`SILENCE_CONFIRM_S` after it
        was first seen. A host process the OS did not run for a while sees the same silence
        on waking, but its receive thread then handles the frames queued in the socket within
        milliseconds (they carry their own stamps, so no heartbeat verdict changes); only a
        bus that stays silent while the host runs is drives gone silent."""
        frames = self.clock.frames
        if self._silent_since is None or self._silent_since[1] != frames:
            self._silent_since = (now_s, frames)
            return False
        return now_s - self._silent_since[0] >= SILENCE_CONFIRM_S
