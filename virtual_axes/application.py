"""The CiA 402 application of a drive: statusword, controlword, modes, faults and monitors.

A mixin of ``Drive`` (which owns the communication side). The rules are docs/protocol.md
§6–§11: state machine reactions, profile position (1), homing (6), interpolated position (7),
the EMCY codes and their reactions, the abort-connection event (e-stop, host heartbeat lost).
Units: counts, counts/s, counts/s²; time in drive ticks.
"""

from __future__ import annotations

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import (
    CW_ENABLE_VOLTAGE,
    CW_FAULT_RESET,
    CW_HALT,
    CW_NEW_SETPOINT,
    STATE_STATUSWORD_BITS,
    SW_BRAKE_ENGAGED,
    SW_FOLLOWING_ERROR,
    SW_HOMED,
    SW_HOMING_ATTAINED,
    SW_HOMING_ERROR,
    SW_INTERNAL_LIMIT_ACTIVE,
    SW_IP_MODE_ACTIVE,
    SW_REMOTE,
    SW_SETPOINT_ACKNOWLEDGE,
    SW_TARGET_REACHED,
    SW_VOLTAGE_ENABLED,
    DEFAULT_QUICK_STOP_OPTION,
    AbortConnectionOption,
    HomingMethod,
    OpMode,
    State,
)
from dockctl.protocol.emcy import EmcyCode, LimitSwitch
from dockctl.virtual_axes.homing import HomingProcedure, Phase
from dockctl.virtual_axes.modes import OperatingModes
from dockctl.virtual_axes.objects import int_value
from dockctl.virtual_axes.process_data import K_CONTROLWORD, K_TARGET
from dockctl.virtual_axes.ramp import brake

_VOLTAGE_ON = frozenset(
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
_MODE_VALUES = {m.value: m for m in OpMode}
_HOMING_METHODS = {m.value: m for m in HomingMethod}
_ABORT_CODES = (EmcyCode.NETWORK_ESTOP, EmcyCode.HOST_HEARTBEAT_LOST)
#: faults after which the position can no longer be trusted (docs/protocol.md §8)
_UNHOMING = (EmcyCode.MOTOR_BLOCKED, EmcyCode.ENCODER_GLITCH)
K_FOLLOWING_ERROR_WINDOW = (od.FOLLOWING_ERROR_WINDOW, 0)
K_FOLLOWING_ERROR_TIME_OUT = (od.FOLLOWING_ERROR_TIME_OUT, 0)


class Cia402Application(OperatingModes):
    """State reactions and operating modes; mixed into ``virtual_axes.drive.Drive``."""

    # ----------------------------------------------------------------- reset of the app state
    def _reset_application(self) -> None:
        self.offset_counts = 0  # position actual = raw feedback + offset
        #: how far the slots' interpolated position is ahead of a demand held to 0x607F (mode 7)
        self.demand_lag = 0.0
        self.homed = False
        self.mode = OpMode.NO_MODE
        self.demand = float(self.physics.raw_counts)
        self.demand_velocity = 0.0
        self.pp_target: float | None = None
        self.pp_pending: float | None = None
        self.pp_ack = False
        self.pp_arrived = True
        self.pp_window_ticks = 0
        self.homing: HomingProcedure | None = None
        self.homing_start_pending = False  # bit 4 rose: the procedure starts next tick
        self.homing_error = False
        self.homing_attained = False
        self.error_code = EmcyCode.NO_ERROR
        self.fe_ticks = 0
        self.internal_limit = False
        self._pos_limit_before = self.physics.pos_limit
        self._neg_limit_before = self.physics.neg_limit
        self._prev_raw = self.physics.raw_counts
        self.velocity_actual = 0
        self.previous_controlword = 0
        self.ramp_down = False  # decelerating after transition 5 or 8
        self.estop_latch_tick: int | None = None  # drive tick of the latched 0x2060 event

    # ----------------------------------------------------------------- observed values
    @property
    def position_actual(self) -> int:
        """0x6064 in counts: the feedback sensor plus the homing offset."""
        return self.physics.raw_counts + self.offset_counts

    @property
    def following_error(self) -> int:
        """0x60F4 in counts: position demand minus position actual."""
        return round(self.demand) - self.position_actual

    _statusword_state: State | None = None
    _statusword_base = 0

    @property
    def statusword(self) -> int:
        """0x6041 (docs/protocol.md §6): state bits, voltage, remote, homed, mode bits."""
        state = self.sm.state
        if state is not self._statusword_state:
            # the state's bits, worked out when the state changes (enum keys hash in Python)
            word = STATE_STATUSWORD_BITS[state] | SW_REMOTE
            if state in _VOLTAGE_ON:
                word |= SW_VOLTAGE_ENABLED
            self._statusword_base = word
            self._statusword_state = state
        word = self._statusword_base
        if self.homed:
            word |= SW_HOMED
        if self.internal_limit:
            word |= SW_INTERNAL_LIMIT_ACTIVE
        if self.physics.brake.engaged:
            word |= SW_BRAKE_ENGAGED
        if state is State.QUICK_STOP_ACTIVE:
            if self.demand_velocity == 0.0:
                word |= SW_TARGET_REACHED
            return word
        if state is not State.OPERATION_ENABLED:
            return word
        mode = self.mode
        if mode is OpMode.PROFILE_POSITION:
            if self.pp_ack:
                word |= SW_SETPOINT_ACKNOWLEDGE
            if self._pp_target_reached():
                word |= SW_TARGET_REACHED
            if self.fe_ticks:
                word |= SW_FOLLOWING_ERROR
        elif mode is OpMode.HOMING:
            if self.homing_attained:
                word |= SW_HOMING_ATTAINED
            if self.homing_error:
                word |= SW_HOMING_ERROR
            running = self.homing_start_pending or (
                self.homing is not None and self.homing.phase not in (Phase.ATTAINED, Phase.ERROR)
            )
            if not running and self.demand_velocity == 0.0:
                word |= SW_TARGET_REACHED
        elif mode is OpMode.INTERPOLATED_POSITION:
            ip = self.ip
            if ip.enabled and not ip.finished:
                word |= SW_IP_MODE_ACTIVE
            elif self.demand_velocity == 0.0:
                word |= SW_TARGET_REACHED  # END applied, or not streaming
            if self.fe_ticks:
                word |= SW_FOLLOWING_ERROR
        elif self.demand_velocity == 0.0:
            word |= SW_TARGET_REACHED
        return word

    def _pp_target_reached(self) -> bool:
        halted = self.values.get(K_CONTROLWORD, 0) & CW_HALT
        if halted:
            return self.demand_velocity == 0.0
        if not self.pp_arrived or self.pp_target is None:
            return self.pp_target is None and self.demand_velocity == 0.0
        window_time_ms = int_value(self.values, (od.POSITION_WINDOW_TIME, 0))
        return (
            self.pp_window_ticks * self.tick_us >= window_time_ms * 1000
            and self.pp_window_ticks > 0
        )

    # ----------------------------------------------------------------- controlword and mode
    def _on_mode(self, value: int) -> bool:
        """0x6060 written; returns False for an unsupported mode (the frame is discarded)."""
        mode = _MODE_VALUES.get(value)
        if mode is None:
            self.ip.discarded += 1
            return False
        if mode is self.mode:
            return True
        self.homing = None  # a mode change stops homing and pp; the ip buffer is cleared
        self.homing_start_pending = False
        self.ip.disable()
        self.mode = mode
        self.pp_target = None
        self.pp_pending = None
        self.pp_arrived = True
        self.homing_attained = self.homed and mode is OpMode.HOMING
        self.homing_error = False
        return True

    def _on_controlword(self, controlword: int) -> None:
        previous = self.previous_controlword
        self.previous_controlword = controlword
        qs_option = self._quick_stop_option()
        was_disabled = self.sm.state is State.SWITCH_ON_DISABLED
        number = self.sm.on_controlword(controlword, qs_option)
        if number is not None:
            self._on_transition(number)
        if was_disabled and self.error_code in _ABORT_CODES:
            # docs/protocol.md §11: in SWITCH ON DISABLED the host's disable voltage (bit 1 = 0),
            # fault reset (bit 7 rising) or shutdown (transition 2) clears a latched e-stop
            reset = controlword & CW_FAULT_RESET and not previous & CW_FAULT_RESET
            if not controlword & CW_ENABLE_VOLTAGE or reset or number == 2:
                self._clear_abort_condition()
        rising = controlword & CW_NEW_SETPOINT and not previous & CW_NEW_SETPOINT
        falling = previous & CW_NEW_SETPOINT and not controlword & CW_NEW_SETPOINT
        enabled = self.sm.state is State.OPERATION_ENABLED
        mode = self.mode
        if mode is OpMode.PROFILE_POSITION:
            if rising and enabled:
                self._new_setpoint(controlword)
            elif falling:
                self.pp_ack = False
        elif mode is OpMode.HOMING:
            if rising and enabled:
                self._start_homing()
            elif falling and (
                self.homing_start_pending
                or self.homing is not None
                and self.homing.phase not in (Phase.ATTAINED, Phase.ERROR)
            ):
                self.homing = None  # interrupted: decelerate, status 0,0,1
                self.homing_start_pending = False
        elif mode is OpMode.INTERPOLATED_POSITION:
            if rising and enabled:
                self.ip.arm()
            elif falling:
                self.ip.disable()

    def _on_transition(self, number: int) -> None:
        if number in (4, 16):  # entering OPERATION ENABLED: no jump, fresh buffer
            self.physics.rereference()
            self.demand = float(self.position_actual)
            self.demand_velocity = 0.0
            self.demand_lag = 0.0
            self.pp_target = None
            self.pp_pending = None
            self.pp_arrived = True
            self.fe_ticks = 0
            self.ip.disable()
            if number == 16:
                self._clear_abort_condition()
        elif number == 15:  # fault reset
            self._clear_error()
        elif number == 12:
            self._clear_abort_condition()
            self._stop_modes()
        elif number in (5, 8):
            self._stop_modes()
            self.ramp_down = self.demand_velocity != 0.0  # ramp at 0x6084, then power off
        elif number in (7, 9, 10, 11, 13):
            self._stop_modes()
            if number == 11:
                self._stop_from_motor()

    def _stop_from_motor(self) -> None:
        """A stop ramp (quick stop, fault reaction) starts no faster than the motor turns: a
        demand that ran ahead of a motor at its step-rate limit is braked from the motor's
        speed, not from a speed the axis never had (which ran the motor on for the demand's
        whole stopping distance), and a demand already at rest stays at rest."""
        _, motor = self.physics.motor_state_counts()
        demand = self.demand_velocity
        if demand * motor <= 0.0:
            self.demand_velocity = 0.0
        elif abs(motor) < abs(demand):
            self.demand_velocity = motor

    def _stop_modes(self) -> None:
        self.demand_lag = 0.0
        self.homing = None
        self.homing_start_pending = False
        self.ip.disable()
        self.pp_target = None
        self.pp_pending = None

    def _clear_error(self) -> None:
        if self.error_code is not EmcyCode.NO_ERROR:
            self.error_code = EmcyCode.NO_ERROR
            self._emcy(EmcyCode.NO_ERROR)

    def _clear_abort_condition(self) -> None:
        if self.error_code in _ABORT_CODES:
            self._clear_error()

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
        powered = self.sm.state in _VOLTAGE_ON  # only then is there something to stop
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
        if self.error_code is EmcyCode.NO_ERROR or self.error_code in _ABORT_CODES:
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
