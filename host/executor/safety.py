"""Safety: the one place that trips E-STOP, and the monitors that call it.

``Safety.trip(reason)`` may be called from any thread (the bus receive thread for EMCY and
feedback monitors, the streaming loop for heartbeat and underrun checks, a signal handler for
Ctrl-C). The first trip sends the e-stop frame at once, latches the machine's E-STOP and records
the event; the thread that owns the motion then waits for the drives' acknowledgements, disables
them and raises :class:`dockctl.host.errors.MotionAborted` with the reason.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import numpy as np

from dockctl.protocol.cia402 import SW_INTERNAL_LIMIT_ACTIVE
from dockctl.protocol.emcy import EmcyCode
from dockctl.protocol.frames import ESTOP, Emcy
from dockctl.protocol.timing import unwrap_slot

from dockctl.host.devices.drive import Feedback, RemoteDrive
from dockctl.host.devices.state import Machine
from dockctl.host.executor.config import MachineConfig
from dockctl.host.planning.kinematics import forward
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.recording import EventKind

logger = logging.getLogger(__name__)

#: EMCY codes after which a joint's position can no longer be trusted (re-home).
POSITION_LOST_CODES = frozenset({
    EmcyCode.MOTOR_BLOCKED, EmcyCode.ENCODER_GLITCH,
    EmcyCode.POSITIVE_LIMIT_SWITCH, EmcyCode.NEGATIVE_LIMIT_SWITCH,
})

#: How far (slots) a feedback frame's period counter may be from the host clock's estimate.
PLAUSIBLE_SLOTS = 64


@dataclass(frozen=True)
class Trip:
    """Why E-STOP latched."""

    reason: str
    joint: str | None
    host_time_s: float


class Safety:
    """Trips E-STOP once, from any thread, and runs the motion monitors.

    Args:
        link: sends the e-stop frame.
        machine: the machine state (latched E-STOP).
        recorder: the open recording, or None.
    """

    def __init__(self, link, machine: Machine, recorder=None) -> None:
        self.link = link
        self.machine = machine
        self.recorder = recorder
        self._lock = threading.Lock()
        self.tripped: Trip | None = None
        self.estop_sent_s: float | None = None
        #: A drive may have lost its position (missed steps, encoder glitch, limit switch):
        #: the machine stays un-homed until the next homing, whatever the drives' homed bits say.
        self.position_lost: str | None = None

    def clear(self) -> None:
        """Forget the last trip (only :meth:`dockctl.host.executor.session.Session.reset` calls it)."""
        with self._lock:
            self.tripped = None
            self.estop_sent_s = None

    def trip(self, reason: str, joint: str | None = None) -> None:
        with self._lock:
            if self.tripped is not None:
                return
            now = time.monotonic()
            self.tripped = Trip(reason, joint, now)
        try:
            self.link.send_message(*ESTOP.encode())
            self.estop_sent_s = now
        finally:
            self.machine.trip(reason)
            logger.warning("E-STOP: %s", reason)
            if self.recorder is not None:
                self.recorder.event(EventKind.ESTOP, reason, joint=joint)


class StreamMonitor:
    """Receive-thread monitor of one stream: following error, rigid body, EMCY, limits.

    Also assembles the eight feedback frames of one period into one ``/joints/feedback``
    record.

    Args:
        cfg: machine configuration (windows, tolerances).
        mech: the mechanism (support points for the rigid-body check).
        safety: where trips go.
        setpoints: (N, 8) the stream's slots, mm/deg.
        recorder: the open recording, or None.
    """

    def __init__(self, cfg: MachineConfig, mech: Mechanism, safety: Safety,
                 setpoints: np.ndarray | None, recorder=None, period_s: float = 0.004) -> None:
        self.cfg = cfg
        self.mech = mech
        self.safety = safety
        self.setpoints = setpoints
        self.recorder = recorder
        self.period_s = period_s
        self.window = np.asarray(cfg.following_error)
        self._pending: dict[int, list] = {}
        self._ref_slot = 0
        self.max_following = np.zeros(8)
        self.max_span_error_mm = 0.0
        self.periods_complete = 0
        self.periods_incomplete = 0
        self.stale_frames = 0
        self.latest = np.full(8, np.nan)
        self.active = False  # compare against setpoints only while streaming
        self.start_host_s = 0.0  # host time of the start SYNC
        self._lock = threading.Lock()

    def on_emcy(self, drive: RemoteDrive, emcy: Emcy) -> None:
        if self.recorder is not None:
            self.recorder.event(EventKind.FAULT, f"{drive.joint}: {emcy.code.name} (0x{emcy.code.value:04X})",
                                joint=drive.joint)
        if emcy.code is EmcyCode.NO_ERROR:
            return
        if emcy.code is EmcyCode.NETWORK_ESTOP:
            # Ours (already tripped: trip() is a no-op) or another process's `dockctl estop`
            # on a shared bus: either way this motion is over, with that reason.
            self.safety.trip(f"e-stop on the bus (EMCY 0x9000 from {drive.joint})", drive.joint)
            return
        if emcy.code in POSITION_LOST_CODES:
            self.safety.position_lost = f"{drive.joint}: {emcy.code.name.lower()}"
        text = emcy.code.name.lower().replace("_", " ")
        self.safety.trip(f"{drive.joint}: {text} (EMCY 0x{emcy.code.value:04X})", drive.joint)

    def on_feedback(self, drive: RemoteDrive, fb: Feedback) -> None:
        j = int(drive.joint[1:]) - 1
        with self._lock:
            self.latest[j] = fb.position
            slot = unwrap_slot(fb.period_counter, self._ref_slot)
            if self.active and abs(slot - (fb.host_time_s - self.start_host_s) / self.period_s) \
                    >= PLAUSIBLE_SLOTS:
                # sent before the drives processed the start SYNC (free-running counter): it
                # belongs to no slot of this stream and must not be merged into one
                self.stale_frames += 1
                return
            entry = self._pending.get(slot)
            if entry is None:
                entry = self._pending[slot] = [np.full(8, np.nan), [0] * 8, fb.host_time_s]
                if len(self._pending) > 4:  # the oldest period whose frames never all came
                    del self._pending[next(iter(self._pending))]
                    self.periods_incomplete += 1
            entry[0][j] = fb.position
            entry[1][j] = fb.statusword
            entry[2] = max(entry[2], fb.host_time_s)
            if np.isnan(entry[0]).any():
                return
            del self._pending[slot]
            self._ref_slot = slot
            self.periods_complete += 1
        positions, statuswords, host_s = entry
        if self.recorder is not None:
            self.recorder.feedback(slot * self.period_s, host_s, positions, statuswords)
        if not self.active:  # positions mean nothing before homing; monitors run in motion
            return
        if any(sw & SW_INTERNAL_LIMIT_ACTIVE for sw in statuswords):
            j = next(i for i, sw in enumerate(statuswords) if sw & SW_INTERNAL_LIMIT_ACTIVE)
            self.safety.trip(f"J{j + 1}: limit switch or software limit active", f"J{j + 1}")
        fk = forward(self.mech, positions)
        span_err = abs(float(fk.span_error_mm))
        self.max_span_error_mm = max(self.max_span_error_mm, span_err)
        if span_err > self.cfg.rigid_tolerance_mm:
            self.safety.trip(f"rigid-body check: support points {span_err:.2f} mm off their "
                             f"{self.mech.support_x_mm[1] - self.mech.support_x_mm[0]:.0f} mm "
                             f"(tolerance {self.cfg.rigid_tolerance_mm} mm): segment strained")
        sp = self.setpoints
        # Frames sent before the drives processed the start SYNC still carry the free-running
        # period counter: compare only a slot that fits the host's clock (±PLAUSIBLE_SLOTS).
        est = (host_s - self.start_host_s) / self.period_s
        if sp is not None and 0 <= slot < len(sp) and abs(slot - est) < PLAUSIBLE_SLOTS:
            err = np.abs(positions - sp[slot])
            self.max_following = np.maximum(self.max_following, err)
            bad = np.nonzero(err > self.window)[0]
            if bad.size:
                j = int(bad[0])
                self.safety.trip(f"J{j + 1}: following error {err[j]:.3f} exceeds window "
                                 f"{self.window[j]}", f"J{j + 1}")

    def reset_slots(self, reference: int = 0, start_host_s: float = 0.0) -> None:
        with self._lock:
            self.start_host_s = start_host_s
            self._pending.clear()
            self._ref_slot = reference


def check_heartbeats(drives: list[RemoteDrive], cfg: MachineConfig, safety: Safety,
                     now_s: float | None = None) -> None:
    """Trip if any drive's heartbeat is older than the configured number of periods."""
    now_s = time.monotonic() if now_s is None else now_s
    for d in drives:
        if d.heartbeat_host_s is None:
            continue
        age = now_s - d.heartbeat_host_s
        if age > cfg.heartbeat_timeout_s:
            safety.trip(f"{d.joint}: heartbeat lost ({age * 1000:.0f} ms without, limit "
                        f"{cfg.heartbeat_timeout_s * 1000:.0f} ms)", d.joint)
            return
