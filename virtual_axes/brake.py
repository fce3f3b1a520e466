"""The holding brake of an axis: spring-applied, released only while the motor is energised.

A vertical ball-screw axis under load (a lift carrying the segment) is back-driven by the load
whenever its motor is off. Its holding brake is a spring-applied (fail-safe) brake on the motor
shaft: the drive's brake output energises the coil, which opens the brake, only while the power
stage is on; FAULT, SWITCH ON DISABLED, a node reset, a boot or a power loss let the spring
close it. Closing takes ``engage_ticks`` drive ticks, during which the axis is still free
(docs/virtual_axes.md, docs/protocol.md §13 object 0x2050).
"""

from __future__ import annotations


class HoldingBrake:
    """One axis' brake, advanced one drive tick at a time.

    Args:
        fitted: whether the axis has a brake at all (without one nothing ever holds it).
        engage_ticks: drive ticks from the coil switching off to the brake holding (0: at once).
    """

    def __init__(self, fitted: bool, engage_ticks: int) -> None:
        self.fitted = fitted
        self.engage_ticks = max(0, int(engage_ticks))
        #: the brake holds the shaft now (at power-on the spring holds it)
        self.engaged = fitted
        self._ticks_left = 0  # ticks until it holds, counting from the coil switching off

    def release(self) -> None:
        """The power stage is on: the coil is energised and the brake opens at once."""
        if self.fitted:
            self.engaged = False
            self._ticks_left = self.engage_ticks

    def hold_tick(self) -> bool:
        """One drive tick with the power stage off; True if the brake holds the axis in it."""
        if self.engaged or not self.fitted:
            return self.engaged
        if self._ticks_left > 0:
            self._ticks_left -= 1
        if self._ticks_left == 0:
            self.engaged = True
        return False  # it closes at the end of this tick: the axis was free during it

