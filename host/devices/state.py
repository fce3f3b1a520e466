"""The machine state: the one place that says what the mechanism may do next.

::

    DISCONNECTED --connect--> CONNECTED --enable--> ENABLED --homed--> HOMED
                                  ^                    ^   \\            |  ^
                                  |                    |    \\        start  finish
                                  |                 disable  \\          v  |
                                  |                    |      `------ MOVING
              any state --trip(reason)--> ESTOP (latched) --reset--> CONNECTED
                                                                (un-homed if position may be lost)

The arrows are :data:`TRANSITIONS`, ``(state, event) -> state``, the way
:data:`dockctl.protocol.cia402.TRANSITIONS` holds the drives' state machine. "Homed" is owned by
:class:`Machine` alone: HOMED is entered only when every drive reports its homed bit and no
position was lost since the last homing (missed steps, an encoder glitch, a limit switch).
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


class MachineEvent(enum.Enum):
    """What happens to the machine; :data:`TRANSITIONS` says where each event leads."""

    CONNECT = "connect"  # every drive answered, was configured and started
    ENABLE = "enable"  # CiA 402 OPERATION ENABLED on every drive
    HOMED = "homed"  # every drive reports homed and no position was lost since
    START = "start"  # a motion begins (homing, a stream, a jog)
    FINISH = "finish"  # a motion of the homed machine ended
    HOMING_FINISH = "homing finish"  # homing's moves ended (homed only if every drive is)
    DISABLE = "disable"
    DISCONNECT = "disconnect"
    TRIP = "trip"  # E-STOP, from every state (latched)
    RESET = "reset"  # the operator leaves E-STOP


_S, _E = MachineState, MachineEvent

#: ``(state, event) -> next state``, like :data:`dockctl.protocol.cia402.TRANSITIONS`. An event
#: missing for a state is refused. TRIP leads to ESTOP from every state.
TRANSITIONS: dict[tuple[MachineState, MachineEvent], MachineState] = {
    (_S.DISCONNECTED, _E.CONNECT): _S.CONNECTED,
    (_S.CONNECTED, _E.CONNECT): _S.CONNECTED,
    (_S.CONNECTED, _E.ENABLE): _S.ENABLED,
    (_S.CONNECTED, _E.DISCONNECT): _S.DISCONNECTED,
    (_S.ENABLED, _E.ENABLE): _S.ENABLED,
    (_S.ENABLED, _E.HOMED): _S.HOMED,
    (_S.ENABLED, _E.START): _S.MOVING,  # homing starts from ENABLED
    (_S.ENABLED, _E.DISABLE): _S.CONNECTED,
    (_S.HOMED, _E.ENABLE): _S.ENABLED,  # homed again only once the drives confirm it
    (_S.HOMED, _E.HOMED): _S.HOMED,
    (_S.HOMED, _E.START): _S.MOVING,
    (_S.HOMED, _E.DISABLE): _S.CONNECTED,
    (_S.MOVING, _E.FINISH): _S.HOMED,
    (_S.MOVING, _E.HOMING_FINISH): _S.ENABLED,
    (_S.ESTOP, _E.RESET): _S.CONNECTED,
    (_S.ESTOP, _E.DISCONNECT): _S.DISCONNECTED,
    **{(state, _E.TRIP): _S.ESTOP for state in MachineState},
}


@dataclass(frozen=True)
class StateChange:
    """One transition, as recorded on ``/events``."""

    old: MachineState
    new: MachineState
    reason: str


class Machine:
    """Thread-safe machine state with a latched E-STOP reachable from every state.

    The machine is the one owner of "homed": it enters HOMED only by :meth:`confirm_homed`,
    when every drive reports its homed bit *and* no position was lost since the last homing
    (:meth:`lose_position`: missed steps, an encoder glitch, a limit switch). A drive's bit
    alone is not enough: a lost position stays lost until the next homing.

    Args:
        on_change: called (outside the lock) with every :class:`StateChange`.
    """

    def __init__(self, on_change: Callable[[StateChange], None] | None = None) -> None:
        self._lock = threading.Lock()
        self._state = MachineState.DISCONNECTED
        self._estop_reason: str | None = None
        self._position_lost: str | None = None
        self._on_change = on_change
        self.estopped = threading.Event()

    @property
    def state(self) -> MachineState:
        return self._state

    @property
    def estop_reason(self) -> str | None:
        return self._estop_reason

    @property
    def position_lost(self) -> str | None:
        """Why a drive's position is not trusted until the next homing (None: trusted)."""
        return self._position_lost

    def handle(self, event: MachineEvent, reason: str) -> MachineState:
        """Apply ``event`` by :data:`TRANSITIONS`; returns the new state.

        Raises:
            MotionAborted: in E-STOP (leave it by :meth:`reset`), or the event is not
                allowed in the current state.
        """
        if event is MachineEvent.TRIP:
            self.trip(reason)
            return self._state
        if event is MachineEvent.RESET:
            self.reset()
            return self._state
        with self._lock:
            old = self._state
            new = TRANSITIONS.get((old, event))
            if new is None:
                if old is MachineState.ESTOP:
                    raise MotionAborted(f"machine is in E-STOP ({self._estop_reason}); "
                                        "run reset")
                raise MotionAborted(f"cannot {event.value} while {old.value} ({reason})")
            self._state = new
        self._changed(old, new, reason)
        return new

    def _changed(self, old: MachineState, new: MachineState, reason: str) -> None:
        if new is not old:
            logger.info("machine %s -> %s (%s)", old.value, new.value, reason)
            if self._on_change is not None:
                self._on_change(StateChange(old, new, reason))

    def confirm_homed(self, drives_homed: bool, reason: str, *, homing_done: bool = False) -> bool:
        """Enter HOMED if every drive reports homed and no position is lost; returns whether.

        Args:
            drives_homed: every drive's statusword shows its homed bit.
            homing_done: a homing of every joint just finished: a lost position is found again.
        """
        if homing_done and drives_homed:
            self._position_lost = None
        if not drives_homed or self._position_lost is not None:
            return False
        self.handle(MachineEvent.HOMED, reason)
        return True

    def lose_position(self, why: str) -> None:
        """A drive may have lost its position: not homed until the next homing."""
        self._position_lost = why

    def trip(self, reason: str) -> bool:
        """Latch E-STOP with ``reason``; returns False if it was already latched."""
        with self._lock:
            old = self._state
            if old is MachineState.ESTOP:
                return False
            self._estop_reason = reason
            self._state = TRANSITIONS[(old, MachineEvent.TRIP)]
        self._changed(old, self._state, reason)
        self.estopped.set()
        return True

    def reset(self) -> None:
        """Leave E-STOP (explicit operator action): back to CONNECTED, un-homed."""
        with self._lock:
            old = self._state
            if old is not MachineState.ESTOP:
                return
            self._estop_reason = None
            self._state = TRANSITIONS[(old, MachineEvent.RESET)]
        self._changed(old, self._state, "reset")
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
