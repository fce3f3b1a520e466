"""The CiA 402 power state machine of one drive (CiA 402-2 / IEC 61800-7-201, figure 'state machine').

States, controlword commands and transition numbers use the standard's words. The machine is
pure logic: it tells the drive which transition happened, and the drive starts the matching
reaction (ramp down, power off). Quick stop option codes (0x605A) follow the standard:
0 disable drive function, 1 slow-down ramp, 2 quick-stop ramp, 3/4 treated as 2 (a stepper has
no current or voltage limit to ramp on), then switch on disabled; 5–8 the same ramps but stay in
quick stop active.
"""

from __future__ import annotations

from dockctl.protocol.cia402 import (
    CW_FAULT_RESET,
    TRANSITIONS,
    Command,
    State,
    command_from_controlword,
)

__all__ = ["Command", "State", "StateMachine", "decode_command"]


def decode_command(controlword: int, previous_controlword: int) -> Command | None:
    """The command in a controlword, with fault reset only on the rising edge of bit 7.

    While bit 7 stays high nothing else is decoded (the standard leaves this to the drive).
    """
    if controlword & CW_FAULT_RESET:
        if previous_controlword & CW_FAULT_RESET:
            return None
        return Command.FAULT_RESET
    return command_from_controlword(controlword)


class StateMachine:
    """CiA 402 power state machine; ``transitions`` records the last transition numbers."""

    def __init__(self) -> None:
        self.state = State.NOT_READY_TO_SWITCH_ON  # transition 0: power on, self-test
        self.transitions: list[int] = [0]
        self._previous_controlword = 0

    def _go(self, number: int, state: State) -> int:
        self.state = state
        self.transitions.append(number)
        del self.transitions[:-32]
        return number

    def initialised(self) -> int:
        """Self-test and initialisation done: transition 1 (automatic)."""
        return self._go(1, State.SWITCH_ON_DISABLED)

    def on_controlword(self, controlword: int, quick_stop_option_code: int) -> int | None:
        """Apply a controlword; return the (last) transition taken, or ``None``."""
        command = decode_command(controlword, self._previous_controlword)
        self._previous_controlword = controlword
        if command is None:
            return None
        state = self.state
        if state is State.READY_TO_SWITCH_ON and command is Command.ENABLE_OPERATION:
            # "switch on + enable operation": transitions 3 and 4 in one go
            self._go(3, State.SWITCHED_ON)
            return self._go(4, State.OPERATION_ENABLED)
        if (
            state is State.QUICK_STOP_ACTIVE
            and command is Command.ENABLE_OPERATION
            and quick_stop_option_code < 5
        ):
            return None  # transition 16 exists only for option codes 5-8
        found = TRANSITIONS.get((state, command))
        if found is None:
            return None
        target, number = found
        return self._go(number, target)

    def quick_stop(self) -> int | None:
        """Quick stop requested by the drive itself (abort connection, e-stop): transition 11
        from operation enabled, 7 / 10 from ready to switch on / switched on, else none."""
        if self.state is State.OPERATION_ENABLED:
            return self._go(11, State.QUICK_STOP_ACTIVE)
        if self.state is State.READY_TO_SWITCH_ON:
            return self._go(7, State.SWITCH_ON_DISABLED)
        if self.state is State.SWITCHED_ON:
            return self._go(10, State.SWITCH_ON_DISABLED)
        return None

    def disable_voltage(self) -> int | None:
        """Disable voltage requested by the drive itself: transitions 7, 9, 10 or 12."""
        numbers = {
            State.READY_TO_SWITCH_ON: 7,
            State.OPERATION_ENABLED: 9,
            State.SWITCHED_ON: 10,
            State.QUICK_STOP_ACTIVE: 12,
        }
        number = numbers.get(self.state)
        return None if number is None else self._go(number, State.SWITCH_ON_DISABLED)

    def quick_stop_done(self, quick_stop_option_code: int) -> int | None:
        """The quick stop ramp has ended: transition 12 for option codes 0–4."""
        if self.state is State.QUICK_STOP_ACTIVE and quick_stop_option_code <= 4:
            return self._go(12, State.SWITCH_ON_DISABLED)
        return None

    def fault(self) -> int | None:
        """A fault occurred: transition 13 from any state except the fault states."""
        if self.state in (State.FAULT_REACTION_ACTIVE, State.FAULT):
            return None
        return self._go(13, State.FAULT_REACTION_ACTIVE)

    def fault_reaction_done(self) -> int | None:
        """The fault reaction (ramp down, power off) has ended: transition 14."""
        if self.state is State.FAULT_REACTION_ACTIVE:
            return self._go(14, State.FAULT)
        return None

    @property
    def power_enabled(self) -> bool:
        """Whether the motor is energised and follows the demand."""
        return self.state in (
            State.OPERATION_ENABLED,
            State.QUICK_STOP_ACTIVE,
            State.FAULT_REACTION_ACTIVE,
        )
