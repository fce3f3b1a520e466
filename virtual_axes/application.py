"""The CiA 402 application of a drive: statusword, controlword and modes.

A mixin of ``Drive`` (which owns the communication side); its faults, stop ramps and
monitors are ``fault_reactions.FaultReactions``. The rules are docs/protocol.md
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
    OpMode,
    State,
)
from dockctl.protocol.emcy import EmcyCode
from dockctl.virtual_axes.fault_reactions import ABORT_CODES, VOLTAGE_ON, FaultReactions
from dockctl.virtual_axes.homing import HomingProcedure, Phase
from dockctl.virtual_axes.modes import OperatingModes
from dockctl.virtual_axes.objects import int_value
from dockctl.virtual_axes.process_data import K_CONTROLWORD
from dockctl.virtual_axes.ramp import brake

_MODE_VALUES = {m.value: m for m in OpMode}


class Cia402Application(FaultReactions, OperatingModes):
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
            if state in VOLTAGE_ON:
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
        if was_disabled and self.error_code in ABORT_CODES:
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
        if self.error_code in ABORT_CODES:
            self._clear_error()
