"""Bus integrity: a second transmitter on the bus is a fault, with the frames that showed it.

Once the session owns the bus (after the connect-time listen found no other master), the host
is the only master and each drive the only producer of its own COB-IDs. :class:`BusIntegrity`
watches every received frame (a link tap, on the receive thread, after the host's own echoes
are dropped) and trips E-STOP on:

* an NMT command, a SYNC or a host heartbeat (0x77F) this host did not send (another master;
  the e-stop frame ``000#8000`` of ``dockctl estop`` from another terminal is named so);
* two TPDO1 frames from one node with the same period counter, or less than half a period
  apart without the counter advancing by one (a second producer of that node's feedback:
  frames forged ahead of the real ones would make the host believe positions the drive never
  reported);
* a drive's boot-up message (heartbeat state 0x00) mid-session: it rebooted, lost its
  configuration, its position and its homing.

Every reason names the frames: COB-ID, data and frame stamp (wall clock, s).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from dataclasses import dataclass

import can
from dockctl.host.executor.safety import Safety
from dockctl.host.recording import EventKind, NullRecorder
from dockctl.host.transport.link import MASTER_IDS
from dockctl.protocol.cobid import NMT_COB_ID, Function, cob_id
from dockctl.protocol.frames import ESTOP
from dockctl.protocol.joints import JOINT_NAMES

logger = logging.getLogger(__name__)

_TPDO1_BASE = cob_id(Function.TPDO1, 1) - 1
_HEARTBEAT_BASE = cob_id(Function.HEARTBEAT, 1) - 1
_BOOT_UP = 0x00
_ESTOP_DATA = ESTOP.encode()[1]


def frame_text(can_id: int, data: bytes, stamp_s: float) -> str:
    """``181#0A0B0C0D37060100 at 1766393040.123456 s`` (candump's id#data, frame stamp)."""
    return f"{can_id:03X}#{bytes(data).hex().upper()} at {stamp_s:.6f} s"


@dataclass
class _Last:
    """The last TPDO1 heard from one node."""

    counter: int
    stamp_s: float
    data: bytes


class BusIntegrity:
    """A link tap that trips on a second transmitter (see the module docstring).

    Args:
        safety: where trips go.
        node_ids: J1..J8's node ids.
        period_s: the TPDO1 period (the stream period, 0x1800:05).
        recorder: the recording (the first finding is recorded as a fault event too).
    """

    def __init__(self, safety: Safety, node_ids: Sequence[int], period_s: float,
                 recorder=None) -> None:
        self.safety = safety
        self.period_s = period_s
        self.recorder = recorder if recorder is not None else NullRecorder()
        self._joint = {n: JOINT_NAMES[j] for j, n in enumerate(node_ids)}
        self._last: dict[int, _Last] = {}
        self._lock = threading.Lock()
        self.armed = False
        self.finding: str | None = None
        #: joints whose TPDO1 has had a second producer this session: their frames cannot
        #: be believed (the stop judges their hold by SDO)
        self.forged_joints: set[str] = set()

    def arm(self) -> None:
        """From now on the bus is this host's (called once connect found no other master)."""
        with self._lock:
            self._last.clear()
            self.armed = True

    def __call__(self, msg: can.Message, direction: str) -> None:
        if direction != "rx" or not self.armed or msg.is_error_frame or msg.is_remote_frame:
            return
        can_id, data, stamp = msg.arbitration_id, bytes(msg.data), float(msg.timestamp)
        reason = None
        if can_id in MASTER_IDS:
            reason = self._foreign_master(can_id, data, stamp)
        elif can_id - _TPDO1_BASE in self._joint and len(data) == 8:
            reason = self._tpdo1(can_id - _TPDO1_BASE, data, stamp)
        elif can_id - _HEARTBEAT_BASE in self._joint and data[:1] == bytes([_BOOT_UP]):
            joint = self._joint[can_id - _HEARTBEAT_BASE]
            reason = (f"{joint} (node {can_id - _HEARTBEAT_BASE}) booted mid-session "
                      f"({frame_text(can_id, data, stamp)}): its configuration, position and "
                      "homing are lost")
        if reason is not None:
            self._trip(reason)

    def _foreign_master(self, can_id: int, data: bytes, stamp: float) -> str:
        frame = frame_text(can_id, data, stamp)
        if can_id == NMT_COB_ID and data == _ESTOP_DATA:
            return f"e-stop on the bus from another master (NMT {frame})"
        return (f"second transmitter on the bus: {MASTER_IDS[can_id]} {frame}, not sent by "
                "this host (another master)")

    def _tpdo1(self, node: int, data: bytes, stamp: float) -> str | None:
        counter = int.from_bytes(data[6:8], "little")
        with self._lock:
            last = self._last.get(node)
            self._last[node] = _Last(counter, stamp, data)
        if last is None:
            return None
        close = abs(stamp - last.stamp_s) < 0.5 * self.period_s
        advanced = counter == (last.counter + 1) % 65536 or counter == 0  # 0: a start SYNC
        if counter != last.counter and (advanced or not close):
            return None
        joint = self._joint[node]
        with self._lock:
            self.forged_joints.add(joint)
        can_id = _TPDO1_BASE + node
        gap_ms = (stamp - last.stamp_s) * 1000.0
        return (f"second transmitter on the bus: two TPDO1 from {joint} (node {node}) "
                f"{gap_ms:.1f} ms apart, period counters {last.counter} and {counter}: "
                f"{frame_text(can_id, last.data, last.stamp_s)}, "
                f"{frame_text(can_id, data, stamp)}")

    def _trip(self, reason: str) -> None:
        with self._lock:
            first = self.finding is None
            if first:
                self.finding = reason
        if first:
            logger.warning("bus integrity: %s", reason)
            self.recorder.event(EventKind.FAULT, reason)
        self.safety.trip(reason)
