"""CiA 402 homing mode (6): the methods this drive supports and their tick-by-tick procedure.

Supported methods (CiA 402-2, section 'homing mode'):

- 17 / 18: negative / positive limit switch. Search towards the switch until it is active,
  then leave it at latch speed; home is where it turns inactive.
- 19 / 20: positive home switch (active above its edge); home at the edge, the final
  approach ending on the inactive (19) or active (20) side.
- 21 / 22: negative home switch (active below its edge), home on the inactive (21) or active
  (22) side. They need the switch wired that way (config ``home_switch_side: negative``);
  with a positive switch they run into a limit switch and end in a homing error.
- 35 / 37: current position (37 is the number of 35 in newer editions of the standard).

A search runs at the search speed (0x6099:1) with the homing acceleration (0x609A) until the
edge is crossed, stops, comes back if it ended on the wrong side, and crosses the edge a last
time at the latch speed (0x6099:2) in the final direction; the feedback count of the tick in
which the switch changes is the home position. Units are drive position units (counts).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from dockctl.protocol.cia402 import HomingMethod
from dockctl.virtual_axes.ramp import brake, cruise


class Signal(enum.Enum):
    """Which input a method homes on."""

    NEGATIVE_LIMIT = "negative limit"
    POSITIVE_LIMIT = "positive limit"
    HOME = "home"
    NONE = "none"


@dataclass(frozen=True)
class MethodShape:
    """The geometry of an edge-homing method.

    Attributes:
        signal: the input.
        active_dir: +1 if the input becomes active moving positive, else -1.
        final_dir: direction of the last, slow crossing of the edge.
    """

    signal: Signal
    active_dir: int
    final_dir: int


SHAPES = {
    HomingMethod.NEGATIVE_LIMIT_SWITCH: MethodShape(Signal.NEGATIVE_LIMIT, -1, +1),
    HomingMethod.POSITIVE_LIMIT_SWITCH: MethodShape(Signal.POSITIVE_LIMIT, +1, -1),
    # 19: home switch active above the edge, last crossing moving negative (ends inactive)
    HomingMethod.POSITIVE_HOME_SWITCH_NEGATIVE_EDGE: MethodShape(Signal.HOME, +1, -1),
    HomingMethod.POSITIVE_HOME_SWITCH_POSITIVE_EDGE: MethodShape(Signal.HOME, +1, +1),
    # 21: home switch active below the edge, last crossing moving positive (ends inactive)
    HomingMethod.NEGATIVE_HOME_SWITCH_POSITIVE_EDGE: MethodShape(Signal.HOME, -1, +1),
    HomingMethod.NEGATIVE_HOME_SWITCH_NEGATIVE_EDGE: MethodShape(Signal.HOME, -1, -1),
}


class Phase(enum.Enum):
    """Where a homing procedure is."""

    SEARCH = "search"  # towards the edge at search speed
    STOP_AFTER_SEARCH = "stop after search"
    BACK = "back"  # back across the edge at search speed (ended on the wrong side)
    STOP_AFTER_BACK = "stop after back"
    LATCH = "latch"  # the final crossing at latch speed
    STOP_AFTER_LATCH = "stop after latch"
    ATTAINED = "attained"
    ERROR = "error"


class HomingProcedure:
    """One run of a homing method, advanced by ``tick``.

    Args:
        method: the method from 0x6098.
        search_speed, latch_speed: counts/s (> 0).
        accel: counts/s² (> 0).
        signal_active: the state of the method's input at the start.
    """

    def __init__(
        self,
        method: HomingMethod,
        search_speed: float,
        latch_speed: float,
        accel: float,
        signal_active: bool,
    ) -> None:
        self.method = method
        self.search_speed = search_speed
        self.latch_speed = latch_speed
        self.accel = accel
        self.latched_counts: int | None = None
        self.error_reason = ""
        shape = SHAPES.get(method)
        self.shape = shape
        if shape is None:  # current position: nothing moves
            self.phase = Phase.ATTAINED
            return
        self.required_start = shape.final_dir == -shape.active_dir  # active before the latch
        self._last_signal = signal_active
        self.phase = Phase.SEARCH
        # cross the edge from wherever we are
        self._direction = -shape.active_dir if signal_active else shape.active_dir

    @property
    def heading(self) -> int:
        """The direction this procedure drives the axis next (+1/-1; 0 when it is done)."""
        if self.shape is None or self.phase in (Phase.ATTAINED, Phase.ERROR):
            return 0
        return self.shape.final_dir if self.phase is Phase.LATCH else self._direction

    @property
    def signal(self) -> Signal:
        return Signal.NONE if self.shape is None else self.shape.signal

    def tick(
        self,
        position: float,
        velocity: float,
        signal_active: bool,
        other_limit: bool,
        actual_counts: int,
        dt_s: float,
    ) -> tuple[float, float]:
        """Advance one tick; returns the new demand ``(position, velocity)``.

        Args:
            position, velocity: current demand (counts, counts/s).
            signal_active: the method's input now.
            other_limit: a limit switch that is not the method's input is active in the
                direction of travel (one behind the axis, e.g. a lift resting on its lower
                switch while homing upwards, does not count).
            actual_counts: position actual value (latched at the edge).
        """
        phase = self.phase
        if phase in (Phase.ATTAINED, Phase.ERROR):
            return brake(position, velocity, self.accel, dt_s)[:2]
        if other_limit and phase is not Phase.STOP_AFTER_LATCH:
            self.phase = Phase.ERROR
            self.error_reason = "limit switch reached while searching the home edge"
            return brake(position, velocity, self.accel, dt_s)[:2]
        if phase is Phase.SEARCH or phase is Phase.BACK:
            if signal_active != self._last_signal:
                self._last_signal = signal_active
                self.phase = (
                    Phase.STOP_AFTER_SEARCH if phase is Phase.SEARCH else Phase.STOP_AFTER_BACK
                )
            else:
                return cruise(
                    position, velocity, self._direction * self.search_speed, self.accel, dt_s
                )
        if self.phase in (Phase.STOP_AFTER_SEARCH, Phase.STOP_AFTER_BACK, Phase.STOP_AFTER_LATCH):
            position, velocity, stopped = brake(position, velocity, self.accel, dt_s)
            if stopped:
                if self.phase is Phase.STOP_AFTER_LATCH:
                    self.phase = Phase.ATTAINED
                elif signal_active == self.required_start:
                    self.phase = Phase.LATCH
                    self._last_signal = signal_active
                else:
                    self.phase = Phase.BACK
                    self._direction = -self.shape.final_dir
                    self._last_signal = signal_active
            return position, velocity
        # Phase.LATCH
        if signal_active != self._last_signal:
            self.latched_counts = actual_counts
            self.phase = Phase.STOP_AFTER_LATCH
            return brake(position, velocity, self.accel, dt_s)[:2]
        return cruise(position, velocity, self.shape.final_dir * self.latch_speed, self.accel, dt_s)
