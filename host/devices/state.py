"""The machine state: the one place that says what the mechanism may do next.

::

    DISCONNECTED --connect--> CONNECTED --enable--> ENABLED --home--> HOMED
                                  ^                    ^   \\            |  ^
                                  |                    |    \\        start  finish
                                  |                 disable  \\          v  |
                                  |                    |      `------ MOVING
              any state --trip(reason)--> ESTOP (latched) --reset--> CONNECTED
                                                                (un-homed if position may be lost)

Homed is a flag carried through ENABLED/HOMED/MOVING: losing it (node reset, missed steps, a
limit switch) drops the machine to ENABLED-not-homed or, after an e-stop, to CONNECTED.
"""

from __future__ import annotations

import enum
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

from dockctl.host.errors import MotionAborted

logger = logging.getLogger(__name__)


class MachineState(enum.Enum):
    DISCONNECTED = "disconnected"
    CONNECTED = "connected"
    ENABLED = "enabled"
    HOMED = "homed"
    MOVING = "moving"
    ESTOP = "estop"


_ALLOWED: dict[MachineState, frozenset[MachineState]] = {
    MachineState.DISCONNECTED: frozenset({MachineState.CONNECTED}),
    MachineState.CONNECTED: frozenset({MachineState.ENABLED, MachineState.DISCONNECTED}),
    MachineState.ENABLED: frozenset(
        {MachineState.HOMED, MachineState.CONNECTED, MachineState.MOVING}
    ),
    MachineState.HOMED: frozenset(
        {MachineState.MOVING, MachineState.ENABLED, MachineState.CONNECTED}
    ),
    MachineState.MOVING: frozenset({MachineState.HOMED, MachineState.ENABLED}),
    MachineState.ESTOP: frozenset({MachineState.CONNECTED, MachineState.DISCONNECTED}),
}


@dataclass(frozen=True)
class StateChange:
    """One transition, as recorded on ``/events``."""

    old: MachineState
    new: MachineState
    reason: str


class Machine:
    """Thread-safe machine state with a latched E-STOP reachable from every state.

    Args:
        on_change: called (outside the lock) with every :class:`StateChange`.
    """

    def __init__(self, on_change: Callable[[StateChange], None] | None = None) -> None:
        self._lock = threading.Lock()
        self._state = MachineState.DISCONNECTED
        self._estop_reason: str | None = None
        self._on_change = on_change
        self.estopped = threading.Event()

    @property
    def state(self) -> MachineState:
        return self._state

    @property
    def estop_reason(self) -> str | None:
        return self._estop_reason

    def _set(self, new: MachineState, reason: str) -> None:
        with self._lock:
            old = self._state
            if old is MachineState.ESTOP and new is not MachineState.ESTOP and reason != "reset":
                if new not in _ALLOWED[old]:
                    raise MotionAborted(f"machine is in E-STOP ({self._estop_reason}); run reset")
            if new is not MachineState.ESTOP and new is not old and new not in _ALLOWED[old]:
                raise MotionAborted(f"cannot go from {old.value} to {new.value} ({reason})")
            self._state = new
        if new is not old:
            logger.info("machine %s -> %s (%s)", old.value, new.value, reason)
            if self._on_change is not None:
                self._on_change(StateChange(old, new, reason))

    def to(self, new: MachineState, reason: str) -> None:
        """Move to ``new``; E-STOP must be left by :meth:`reset`.

        Raises:
            MotionAborted: the machine is in E-STOP, or the transition is not allowed.
        """
        if new is MachineState.ESTOP:
            self.trip(reason)
            return
        if self._state is MachineState.ESTOP:
            raise MotionAborted(f"machine is in E-STOP ({self._estop_reason}); run reset")
        self._set(new, reason)

    def trip(self, reason: str) -> bool:
        """Latch E-STOP with ``reason``; returns False if it was already latched."""
        with self._lock:
            if self._state is MachineState.ESTOP:
                return False
            self._estop_reason = reason
        self._set(MachineState.ESTOP, reason)
        self.estopped.set()
        return True

    def reset(self) -> None:
        """Leave E-STOP (explicit operator action): back to CONNECTED, un-homed."""
        with self._lock:
            if self._state is not MachineState.ESTOP:
                return
            self._estop_reason = None
        self._set(MachineState.CONNECTED, "reset")
        self.estopped.clear()

    def require(self, *states: MachineState, action: str) -> None:
        """Raise unless the machine is in one of ``states``.

        Raises:
            MotionAborted: in E-STOP, or in any other state than ``states``.
        """
        state = self._state
        if state is MachineState.ESTOP:
            raise MotionAborted(f"cannot {action}: machine is in E-STOP ({self._estop_reason})")
        if state not in states:
            want = " or ".join(s.value for s in states)
            raise MotionAborted(f"cannot {action}: machine is {state.value}, needs {want}")
