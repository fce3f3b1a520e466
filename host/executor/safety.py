"""Safety: the one place that trips E-STOP (the monitors that call it are in ``monitor.py``).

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

from dockctl.host.devices.state import Machine
from dockctl.host.recording import EventKind, NullRecorder
from dockctl.host.transport.bus_clock import wall_time_s
from dockctl.protocol.frames import ESTOP

logger = logging.getLogger(__name__)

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
        recorder: the open recording (default: a null recorder).
    """

    def __init__(self, link, machine: Machine, recorder=None) -> None:
        self.link = link
        self.machine = machine
        self.recorder = recorder if recorder is not None else NullRecorder()
        self._lock = threading.Lock()
        self.tripped: Trip | None = None
        self.estop_sent_s: float | None = None  # wall clock, the time base of frame stamps

    def clear(self) -> None:
        """Forget the last trip (only :meth:`dockctl.host.executor.session.Session.reset` calls it)."""
        with self._lock:
            self.tripped = None
            self.estop_sent_s = None

    def lose_position(self, why: str) -> None:
        """A drive may have lost its position: the machine is un-homed until the next homing."""
        self.machine.lose_position(why)

    def trip(self, reason: str, joint: str | None = None) -> None:
        with self._lock:
            if self.tripped is not None:
                return
            now = time.monotonic()
            self.tripped = Trip(reason, joint, now)
        try:
            self.estop_sent_s = wall_time_s()  # frame time of the e-stop frame (stamped at send)
            self.link.send_message(*ESTOP.encode())
        finally:
            self.machine.trip(reason)
            logger.warning("E-STOP: %s", reason)
            self.recorder.event(EventKind.ESTOP, reason, joint=joint)
