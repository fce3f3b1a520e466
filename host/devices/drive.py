"""One remote KYCT drive as the host sees it: last feedback, CiA 402 state, NMT, EMCY.

The receive thread (python-canopen's notifier) calls the ``_on_*`` handlers; everything else
reads the snapshot under a condition variable. Positions are converted from counts in one place,
:attr:`RemoteDrive.scaling` (protocol.scaling).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from dockctl.host.errors import BusError
from dockctl.host.transport.link import CanLink
from dockctl.protocol.cia402 import SW_HOMED, OpMode, State, state_from_statusword
from dockctl.protocol.cobid import Function, cob_id
from dockctl.protocol import emcy as emcy_codec
from dockctl.protocol.emcy import EmcyCode, EmcyReport
from dockctl.protocol.errors import DecodeError
from dockctl.protocol.frames import Heartbeat, NmtState
from dockctl.protocol.pdo import (
    ControlPdo,
    FeedbackPdo,
    SetpointFlags,
    SetpointPdo,
    StatusPdo,
    TargetPdo,
)
from dockctl.protocol.scaling import AxisScaling

logger = logging.getLogger(__name__)

#: TPDO1 frames kept per drive (10 s at the 10 ms default period): what a stop is judged on
FEEDBACK_HISTORY = 1000


@dataclass(frozen=True)
class Feedback:
    """One TPDO1 feedback frame, converted.

    Attributes:
        position: mm (linear) or deg (rotary), from 0x6064.
        statusword: 0x6041.
        period_counter: 0x2011 (the slot applied in this period during a stream).
        frame_s: when the frame arrived, by its own timestamp (wall clock, bus time).
        host_time_s: the same instant on the host's monotonic clock.
    """

    position: float
    statusword: int
    period_counter: int
    frame_s: float
    host_time_s: float


class RemoteDrive:
    """Host-side proxy of one drive (one joint).

    Args:
        link: the CAN link.
        joint: joint name, ``J1`` … ``J8``.
        node_id: CANopen node id.
        scaling: the axis scaling (counts ↔ mm/deg).
        on_emcy: called on the receive thread with every EMCY (``(drive, emcy)``).
        on_feedback: called on the receive thread with every feedback frame.
    """

    def __init__(
        self,
        link: CanLink,
        joint: str,
        node_id: int,
        scaling: AxisScaling,
        on_emcy: Callable[[RemoteDrive, EmcyReport], None] | None = None,
        on_feedback: Callable[[RemoteDrive, Feedback], None] | None = None,
    ) -> None:
        self.link = link
        self.joint = joint
        self.node_id = node_id
        self.scaling = scaling
        self.unit = scaling.unit
        self._on_emcy = on_emcy
        self._on_feedback = on_feedback
        self._cond = threading.Condition()
        self.statusword: int | None = None
        self.state: State | None = None
        self.op_mode: OpMode | None = None
        self.error_code: EmcyCode = EmcyCode.NO_ERROR
        self.feedback: Feedback | None = None
        self.nmt_state: NmtState | None = None
        #: frame timestamps (bus time, wall clock) of the last heartbeat / EMCY
        self.heartbeat_frame_s: float | None = None
        self.last_emcy: EmcyReport | None = None
        self.emcy_frame_s: float | None = None
        self.estop_ack_s: float | None = None  # frame time of the drive's e-stop report
        self.status_frame_s: float | None = None  # frame time of the last TPDO2
        self.decode_errors = 0
        self.feedback_gaps = 0  # TPDO1 frames missing by the period counter
        #: the last TPDO1 frames, oldest first (frame time order)
        self.history: deque[Feedback] = deque(maxlen=FEEDBACK_HISTORY)
        #: the drive's holding brake as read at connect (0x2050; None: not read yet)
        self.brake_fitted: bool | None = None
        self.brake_engage_s = 0.0
        self._cob = {
            cob_id(Function.TPDO1, node_id): self._on_tpdo1,
            cob_id(Function.TPDO2, node_id): self._on_tpdo2,
            cob_id(Function.EMCY, node_id): self._on_emcy_frame,
            cob_id(Function.HEARTBEAT, node_id): self._on_heartbeat,
        }
        for can_id, handler in self._cob.items():
            link.subscribe(can_id, handler)
        self._rpdo1 = cob_id(Function.RPDO1, node_id)
        self._rpdo2 = cob_id(Function.RPDO2, node_id)

    def close(self) -> None:
        for can_id, handler in self._cob.items():
            try:
                self.link.unsubscribe(can_id, handler)
            except (KeyError, ValueError):
                pass

    # ---- receive thread -------------------------------------------------------------------
    def _decode(self, codec, can_id: int, data: bytearray, what: str):
        """Strict decode; a bad frame is counted and logged, never acted on."""
        try:
            return codec.decode(can_id, bytes(data))
        except DecodeError as err:
            self.decode_errors += 1
            logger.warning("%s: bad %s: %s", self.joint, what, err)
            return None

    def _set_status(self, statusword: int) -> None:
        self.statusword = statusword
        self.state = state_from_statusword(statusword)

    def _on_tpdo1(self, can_id: int, data: bytearray, frame_s: float) -> None:
        msg = self._decode(FeedbackPdo, can_id, data, "feedback frame")
        if msg is None:
            return
        fb = Feedback(self.scaling.from_counts(msg.position_counts), msg.statusword,
                      msg.period_counter, frame_s, self.link.clock.host_time_s(frame_s))
        with self._cond:
            prev = self.feedback
            if prev is not None:
                step = (msg.period_counter - prev.period_counter) % 65536
                if 1 < step < 64:  # frames lost (a larger jump is the counter's restart)
                    self.feedback_gaps += step - 1
            self.feedback = fb
            self.history.append(fb)
            self._set_status(msg.statusword)
            self._cond.notify_all()
        if self._on_feedback is not None:
            self._on_feedback(self, fb)

    def _on_tpdo2(self, can_id: int, data: bytearray, frame_s: float) -> None:
        msg = self._decode(StatusPdo, can_id, data, "status frame")
        if msg is None:
            return
        with self._cond:
            self._set_status(msg.statusword)
            self.op_mode = msg.op_mode_display
            self.error_code = msg.error_code
            self.status_frame_s = frame_s
            self._cond.notify_all()

    def _on_emcy_frame(self, can_id: int, data: bytearray, frame_s: float) -> None:
        # every 8-byte EMCY decodes (protocol.emcy.decode): its code counts whatever the
        # manufacturer bytes say; they give the CiA 402 state only when they are this drive's
        try:
            msg = emcy_codec.decode(can_id, bytes(data))
        except DecodeError as err:
            self.decode_errors += 1
            logger.warning("%s: bad EMCY frame: %s", self.joint, err)
            return
        with self._cond:
            self.last_emcy = msg
            self.emcy_frame_s = frame_s
            if msg.statusword is not None:
                self._set_status(msg.statusword)
            if msg.is_error:
                self.error_code = msg.code
            if msg.code is EmcyCode.NETWORK_ESTOP and self.estop_ack_s is None:
                self.estop_ack_s = frame_s
            self._cond.notify_all()
        if self._on_emcy is not None:
            self._on_emcy(self, msg)

    def _on_heartbeat(self, can_id: int, data: bytearray, frame_s: float) -> None:
        msg = self._decode(Heartbeat, can_id, data, "heartbeat")
        if msg is None:
            return
        with self._cond:
            self.nmt_state = msg.state
            self.heartbeat_frame_s = frame_s
            self._cond.notify_all()

    # ---- commands ---------------------------------------------------------------------------
    @property
    def homed(self) -> bool:
        sw = self.statusword
        return sw is not None and bool(sw & SW_HOMED)

    def feedback_after(self, frame_s: float) -> list[Feedback]:
        """The kept TPDO1 frames stamped later than ``frame_s`` (bus time), oldest first."""
        with self._cond:
            return [fb for fb in self.history if fb.frame_s > frame_s]

    @property
    def position(self) -> float | None:
        """Last reported position, mm or deg (None before the first feedback)."""
        fb = self.feedback
        return None if fb is None else fb.position

    def send_control(self, controlword: int, op_mode: OpMode) -> None:
        """RPDO1: controlword and mode of operation."""
        self.link.send_message(*ControlPdo(self.node_id, controlword, op_mode).encode())

    def send_setpoint(self, position: float, slot: int, end: bool = False) -> None:
        """RPDO2: the interpolated setpoint of one slot (position in mm/deg)."""
        flags = SetpointFlags.END if end else SetpointFlags.NONE
        msg = SetpointPdo(self.node_id, self.scaling.to_counts(position), slot % 65536, flags)
        self.link.send_message(*msg.encode())

    def send_target(self, position: float, velocity: float) -> None:
        """RPDO3: profile-position target (mm/deg) and profile velocity (mm/s, deg/s)."""
        msg = TargetPdo(
            self.node_id, self.scaling.to_counts(position), self.scaling.velocity_to_counts(velocity)
        )
        self.link.send_message(*msg.encode())

    def wait_for(self, predicate: Callable[[RemoteDrive], bool], timeout_s: float,
                 what: str) -> None:
        """Block until ``predicate(self)`` holds.

        Raises:
            BusError: not within ``timeout_s``.
        """
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not predicate(self):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise BusError(f"{self.joint} (node {self.node_id}): no {what} within "
                                   f"{timeout_s:g} s")
                self._cond.wait(left)
