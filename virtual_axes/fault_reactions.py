"""Faults and their reactions, the e-stop latch, the stop ramps and the monitors of a drive.

A mixin of ``Drive`` through ``Cia402Application`` (docs/protocol.md §8, §10, §11): a fault
latches with its EMCY in the same tick, the abort-connection event (e-stop, host heartbeat
lost) reacts as 0x6007 says and is latched in 0x2060, QUICK STOP ACTIVE and FAULT REACTION
ACTIVE ramp down as 0x605A / 0x605E say, and every tick watches for a stall, an encoder
glitch, a following error (0x6065/0x6066) and the limit switches.
Units: counts, counts/s, counts/s²; time in drive ticks.
"""

from __future__ import annotations

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import (
    DEFAULT_QUICK_STOP_OPTION,
    AbortConnectionOption,
    OpMode,
    State,
)
from dockctl.protocol.emcy import EmcyCode, LimitSwitch
from dockctl.virtual_axes.objects import int_value
from dockctl.virtual_axes.ramp import brake

#: states with the power stage's voltage on
VOLTAGE_ON = frozenset(
    {
        State.SWITCHED_ON,
        State.OPERATION_ENABLED,
        State.QUICK_STOP_ACTIVE,
        State.FAULT_REACTION_ACTIVE,
    }
)
#: states in which the motor follows the demand (a stop ramp starts from the motor there)
_MOVING_STATES = frozenset(
    {State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE}
)
#: the abort-connection events (docs/protocol.md §11)
ABORT_CODES = (EmcyCode.NETWORK_ESTOP, EmcyCode.HOST_HEARTBEAT_LOST)
#: faults after which the position can no longer be trusted (docs/protocol.md §8)
_UNHOMING = (EmcyCode.MOTOR_BLOCKED, EmcyCode.ENCODER_GLITCH)
K_FOLLOWING_ERROR_WINDOW = (od.FOLLOWING_ERROR_WINDOW, 0)
K_FOLLOWING_ERROR_TIME_OUT = (od.FOLLOWING_ERROR_TIME_OUT, 0)


class FaultReactions:
    """Faults, the abort-connection reaction, stop ramps and monitors; mixed into ``Drive``."""

    # ----------------------------------------------------------------- faults and reactions
    def fault(self, code: EmcyCode, detail: int = 0, slot: int | None = None) -> None:
        """Latch a fault: transition 13, 0x603F, EMCY in the same tick, the fault reaction."""
        moving = self.sm.state in _MOVING_STATES
        if self.sm.fault() is None:
            return
        self.error_code = code
        self._stop_modes()
        if moving:
            self._stop_from_motor()
        if code in _UNHOMING:
            self.homed = False
        self._emcy(code, detail, slot)

    def _abort_connection(self, code: EmcyCode, detail: int = 0) -> None:
        """0x6007 reaction to an e-stop NMT command or the loss of the host heartbeat."""
        option = int_value(self.values, (od.ABORT_CONNECTION_OPTION_CODE, 0), 3)
        powered = self.sm.state in VOLTAGE_ON  # only then is there something to stop
        if powered or code is EmcyCode.NETWORK_ESTOP:
            self._latch_estop(code, detail)  # an e-stop frame always; a lost host if it stopped
        self.ip.disable()
        if option == AbortConnectionOption.FAULT.value:
            if powered:
                self.fault(code, detail)
            return
        if option == AbortConnectionOption.NO_ACTION.value:
            if powered:
                self._emcy(code, detail)
            return
        if option == AbortConnectionOption.DISABLE_VOLTAGE.value:
            number = self.sm.disable_voltage()
        else:
            number = self.sm.quick_stop()  # 11 from OPERATION ENABLED, 7 / 10 below it
        if number is not None:
            self._on_transition(number)
        if not powered:
            return  # no EMCY from a drive whose power stage was off (docs §11)
        if self.error_code is EmcyCode.NO_ERROR or self.error_code in ABORT_CODES:
            self.error_code = code
        self._emcy(code, detail)

    def _latch_estop(self, code: EmcyCode, detail: int) -> None:
        """0x2060 (docs/protocol.md §11): the first abort-connection event since the host last
        cleared it; it changes no behaviour, the host reads it."""
        v = self.values
        if int_value(v, (od.ESTOP_LATCH, od.ESTOP_LATCH_CAUSE)):
            return
        v[(od.ESTOP_LATCH, od.ESTOP_LATCH_CAUSE)] = code.value
        v[(od.ESTOP_LATCH, od.ESTOP_LATCH_DETAIL)] = detail & 0xFF
        v[(od.ESTOP_LATCH, od.ESTOP_LATCH_PRIOR_ERROR)] = int(self.error_code.value)
        self.estop_latch_tick = self.drive_ticks

    def _clear_estop_latch(self) -> None:
        v = self.values
        for sub in (od.ESTOP_LATCH_CAUSE, od.ESTOP_LATCH_DETAIL, od.ESTOP_LATCH_PRIOR_ERROR):
            v[(od.ESTOP_LATCH, sub)] = 0
        self.estop_latch_tick = None

    @property
    def estop_latch_age_ms(self) -> int:
        """0x2060:03: ms since the latched event by the drive clock (0 when none)."""
        if self.estop_latch_tick is None:
            return 0
        return min(0xFFFF_FFFF, (self.drive_ticks - self.estop_latch_tick) * self.tick_us // 1000)

    # ----------------------------------------------------------------- stop ramps
    def _quick_stop_option(self) -> int:
        return int_value(self.values, (od.QUICK_STOP_OPTION_CODE, 0), DEFAULT_QUICK_STOP_OPTION.value)

    def _quick_stop_decel(self) -> float:
        return float(max(1, int_value(self.values, (od.QUICK_STOP_DECELERATION, 0))))

    def _tick_stop(self, state: State) -> None:
        """QUICK STOP ACTIVE (0x605A) or FAULT REACTION ACTIVE (0x605E) ramps."""
        if state is State.QUICK_STOP_ACTIVE:
            option = self._quick_stop_option()
            if option in (1, 5):
                decel = float(max(1, int_value(self.values, (od.PROFILE_DECELERATION, 0))))
            else:
                decel = self._quick_stop_decel()
        else:
            option = int_value(self.values, (od.FAULT_REACTION_OPTION_CODE, 0), 2)
            decel = self._quick_stop_decel()
        if option == 0:  # disable drive function: the stepper stops at once
            self.demand_velocity = 0.0
            stopped = True
        else:
            self.demand, self.demand_velocity, stopped = brake(
                self.demand, self.demand_velocity, decel, self.tick_s
            )
        if not stopped:
            return
        if state is State.QUICK_STOP_ACTIVE:
            if self.sm.quick_stop_done(option) is not None:
                self._stop_modes()  # automatic 12 (0x605A = 2): a latched e-stop stays latched
        else:
            self.sm.fault_reaction_done()  # transition 14

    # ----------------------------------------------------------------- monitors
    def _monitor(self) -> None:
        """Stall / glitch detection, following error (0x6065/0x6066), limit switches."""
        p = self.physics
        raw = p.raw_counts
        jump = abs(raw - self._prev_raw)
        self._prev_raw = raw
        state = self.sm.state
        if state is not State.OPERATION_ENABLED:
            self.fe_ticks = 0
            self._limits()
            return
        if jump > self._glitch_threshold:
            self.fault(EmcyCode.ENCODER_GLITCH)
            return
        if abs(p.belief_error_counts()) > self._stall_threshold:
            self.fault(EmcyCode.MOTOR_BLOCKED)
            return
        # against what the slots ask: a demand held back by 0x607F is a following error too
        error = self.demand + self.demand_lag - (raw + self.offset_counts)
        window = int_value(self.values, K_FOLLOWING_ERROR_WINDOW, 0xFFFF_FFFF)
        if window != 0xFFFF_FFFF and abs(error) > window:
            self.fe_ticks += 1
            timeout_ms = int_value(self.values, K_FOLLOWING_ERROR_TIME_OUT)
            if self.fe_ticks * self.tick_us > timeout_ms * 1000:
                self.fault(EmcyCode.FOLLOWING_ERROR)
                return
        else:
            self.fe_ticks = 0
        self._limits()

    def _limits(self) -> None:
        p = self.physics
        if not (p.neg_limit or p.pos_limit or self._pos_limit_before or self._neg_limit_before):
            self.internal_limit = False  # no switch active, none was: what follows would do
            return
        pos_edge = p.pos_limit and not self._pos_limit_before
        neg_edge = p.neg_limit and not self._neg_limit_before
        self._pos_limit_before = p.pos_limit
        self._neg_limit_before = p.neg_limit
        if not (p.neg_limit or p.pos_limit):
            self.internal_limit = False
            return
        self.internal_limit = True
        if self.sm.state is not State.OPERATION_ENABLED:
            return
        if self.homing is not None and self.mode is OpMode.HOMING:
            return  # the homing procedure decides (its own switch, or a homing error)
        # a switch that trips, or moving further into an active one, is a fault; standing on
        # it after a fault reset or moving out of it is not
        if p.pos_limit and (pos_edge or self.demand_velocity > 0.0):
            self.fault(EmcyCode.POSITIVE_LIMIT_SWITCH, LimitSwitch.POSITIVE.value)
        elif p.neg_limit and (neg_edge or self.demand_velocity < 0.0):
            self.fault(EmcyCode.NEGATIVE_LIMIT_SWITCH, LimitSwitch.NEGATIVE.value)
