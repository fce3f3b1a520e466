"""The operating modes of a drive: profile position (1), homing (6), interpolated position (7).

A mixin of ``Drive`` beside ``dockctl.virtual_axes.application`` (docs/protocol.md §7–§9). Each
``_tick_*`` advances the position demand by one drive tick; units are counts, counts/s,
counts/s².
"""

from __future__ import annotations

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import (
    CW_ABS_REL,
    CW_CHANGE_SET_IMMEDIATELY,
    CW_HALT,
    HomingMethod,
    OpMode,
    State,
)
from dockctl.protocol.emcy import EmcyCode, HomingFailure, LimitSwitch
from dockctl.virtual_axes.homing import SHAPES, HomingProcedure, Phase, Signal
from dockctl.virtual_axes.objects import int_value
from dockctl.virtual_axes.process_data import K_CONTROLWORD, K_TARGET
from dockctl.virtual_axes.ramp import approach, brake

_HOMING_METHODS = {m.value: m for m in HomingMethod}
K_PROFILE_DECELERATION = (od.PROFILE_DECELERATION, 0)


class OperatingModes:
    """Profile position, homing and interpolated position; mixed into ``Drive``."""

    # ----------------------------------------------------------------- profile position
    def _new_setpoint(self, controlword: int) -> None:
        target = float(int_value(self.values, K_TARGET))
        if controlword & CW_ABS_REL:
            base = self.pp_target if self.pp_target is not None else self.demand
            target += base
        if not self._within_software_limits(target):
            return
        self.pp_ack = True
        moving = self.pp_target is not None and not self.pp_arrived
        if moving and not controlword & CW_CHANGE_SET_IMMEDIATELY:
            self.pp_pending = target  # single set-point: taken when the running one is reached
            return
        self.pp_target = target
        self.pp_arrived = False
        self.pp_window_ticks = 0

    def _within_software_limits(self, target: float) -> bool:
        """0x607D applies while homed; outside it: fault 0x8612 (detail 1 below, 2 above)."""
        if not self.homed:
            return True
        low = int_value(self.values, (od.SOFTWARE_POSITION_LIMIT, od.SOFTWARE_POSITION_LIMIT_MIN))
        high = int_value(self.values, (od.SOFTWARE_POSITION_LIMIT, od.SOFTWARE_POSITION_LIMIT_MAX))
        if target < low:
            self.fault(EmcyCode.SOFTWARE_LIMIT, LimitSwitch.NEGATIVE.value)
            return False
        if target > high:
            self.fault(EmcyCode.SOFTWARE_LIMIT, LimitSwitch.POSITIVE.value)
            return False
        return True

    def _tick_profile_position(self) -> None:
        v = self.values
        if self.pp_target is None or v.get(K_CONTROLWORD, 0) & CW_HALT:
            if self.demand_velocity == 0.0:  # standing: brake() would change nothing
                self.demand_velocity = 0.0
                return
            decel = float(max(1, int_value(v, K_PROFILE_DECELERATION)))
            self.demand, self.demand_velocity, _ = brake(
                self.demand, self.demand_velocity, decel, self.tick_s
            )
            return
        decel = float(max(1, int_value(v, K_PROFILE_DECELERATION)))
        vmax = float(int_value(v, (od.PROFILE_VELOCITY, 0)))
        limit = int_value(v, (od.MAX_PROFILE_VELOCITY, 0))
        if limit:
            vmax = min(vmax, float(limit))
        if vmax <= 0.0:
            return
        accel = float(max(1, int_value(v, (od.PROFILE_ACCELERATION, 0))))
        if not self.pp_arrived:
            self.demand, self.demand_velocity, arrived = approach(
                self.demand, self.demand_velocity, self.pp_target, vmax, accel, decel, self.tick_s
            )
            if arrived:
                self.pp_arrived = True
                if self.pp_pending is not None:
                    self.pp_target, self.pp_pending = self.pp_pending, None
                    self.pp_arrived = False
                    self.pp_window_ticks = 0
            return
        window = int_value(v, (od.POSITION_WINDOW, 0), 20)
        if abs(self.position_actual - self.pp_target) <= window:
            self.pp_window_ticks += 1
        else:
            self.pp_window_ticks = 0

    # ----------------------------------------------------------------- homing
    def _start_homing(self) -> None:
        """Bit 4 rising in mode 6: whatever a previous homing left, this frame's statusword
        says "homing in progress" (bits 13, 12, 10 = 0, homed bit 15 = 0); the procedure
        starts in the next drive tick, so even an instant method (35/37) or an immediate
        homing error is reported only after that acknowledgement (docs/protocol.md §8)."""
        if self.error_code is EmcyCode.HOMING_FAILED:
            self._clear_error()
        self.homing = None
        self.homing_attained = False
        self.homing_error = False
        self.homed = False
        self.homing_start_pending = True

    def _begin_homing(self) -> None:
        """The first homing tick: check the method and parameters, start the procedure."""
        self.homing_start_pending = False
        method = _HOMING_METHODS.get(int_value(self.values, (od.HOMING_METHOD, 0)))
        search = int_value(self.values, (od.HOMING_SPEEDS, od.HOMING_SPEED_SEARCH_SWITCH))
        latch = int_value(self.values, (od.HOMING_SPEEDS, od.HOMING_SPEED_SEARCH_ZERO))
        accel = int_value(self.values, (od.HOMING_ACCELERATION, 0))
        if method is None or not (search > 0 and latch > 0 and accel > 0):
            self._homing_failed(HomingFailure.UNSUPPORTED_METHOD)
            return
        shape = SHAPES.get(method)
        signal_now = self._signal(shape.signal) if shape is not None else False
        self.homing = HomingProcedure(method, float(search), float(latch), float(accel), signal_now)
        p = self.physics
        stroke = (p.pos_stop_au - p.neg_stop_au) * p.counts_per_au
        timeout_ms = int_value(self.values, (od.HOMING_TIMEOUT, 0))
        if timeout_ms:
            self._homing_deadline = self.drive_ticks + round(timeout_ms * 1000 / self.tick_us)
        else:  # 0x2040 = 0: three strokes at the search speed plus the slow latch (§8)
            self._homing_deadline = self.drive_ticks + int(
                (3 * stroke / search + 4 * stroke / latch / 100 + 8 * search / accel + 2)
                * self.tick_hz
            )
        if self.homing.phase is Phase.ATTAINED:
            self._homing_done(self.position_actual)

    def _homing_failed(self, reason: HomingFailure) -> None:
        """Homing error (CiA 402): stop, statusword bit 13, EMCY 0xFF20; no FAULT."""
        if self.homing is not None:
            self.homing.phase = Phase.ERROR
        self.homing_error = True
        self.error_code = EmcyCode.HOMING_FAILED
        self._emcy(EmcyCode.HOMING_FAILED, reason.value)

    def _signal(self, signal: Signal) -> bool:
        p = self.physics
        if signal is Signal.HOME:
            return p.home_switch
        if signal is Signal.NEGATIVE_LIMIT:
            return p.neg_limit
        if signal is Signal.POSITIVE_LIMIT:
            return p.pos_limit
        return False

    def _homing_done(self, latched_counts: int) -> None:
        """CiA 402: zero = home position + home offset, so the home position reads −0x607C."""
        home_offset = int_value(self.values, (od.HOME_OFFSET, 0))
        new_offset = -home_offset - (latched_counts - self.offset_counts)
        shift = new_offset - self.offset_counts
        self.offset_counts = new_offset
        self.demand += shift
        self.homed = True
        self.homing_attained = True

    def _tick_homing(self) -> None:
        if self.homing_start_pending:
            self._begin_homing()
        procedure = self.homing
        accel = float(max(1, int_value(self.values, (od.HOMING_ACCELERATION, 0))))
        if procedure is None:  # interrupted or not started: stand still
            self.demand, self.demand_velocity, _ = brake(
                self.demand, self.demand_velocity, accel, self.tick_s
            )
            return
        if self.values.get(K_CONTROLWORD, 0) & CW_HALT and procedure.phase not in (
            Phase.ATTAINED,
            Phase.ERROR,
        ):
            self.homing = None  # interrupted, as bit 4 falling: no EMCY, 0,0,1 at standstill
            return
        p = self.physics
        signal = self._signal(procedure.signal)
        # a limit switch ends the homing only in the direction of travel: an axis resting on
        # one switch (a de-energised lift that sank onto its lower switch) homes away from it
        heading = (self.demand_velocity > 0) - (self.demand_velocity < 0) or procedure.heading
        other = (p.neg_limit and procedure.signal is not Signal.NEGATIVE_LIMIT and heading < 0) or (
            p.pos_limit and procedure.signal is not Signal.POSITIVE_LIMIT and heading > 0
        )
        before = procedure.phase
        self.demand, self.demand_velocity = procedure.tick(
            self.demand, self.demand_velocity, signal, other, self.position_actual, self.tick_s
        )
        phase = procedure.phase
        if before is Phase.LATCH and procedure.latched_counts is not None:
            self._homing_done(procedure.latched_counts)
            self.homing_attained = True  # attained; bit 10 follows at standstill
        if phase is Phase.ERROR and before is not Phase.ERROR:
            self._homing_failed(HomingFailure.SWITCH_NOT_FOUND)
        elif self.drive_ticks > self._homing_deadline and phase not in (
            Phase.ATTAINED,
            Phase.ERROR,
            Phase.STOP_AFTER_LATCH,
        ):
            self._homing_failed(HomingFailure.TIMEOUT)

    # ----------------------------------------------------------------- interpolated position
    def _on_setpoint(self, position: int, slot: int | None, flags: int) -> None:
        accepting = (
            self.mode is OpMode.INTERPOLATED_POSITION and self.sm.state is State.OPERATION_ENABLED
        )
        if accepting and not self._within_software_limits(float(position)):
            return
        event = self.ip.push(position, slot, flags, accepting)
        if event is not None:
            self.fault(event.code, slot=event.slot)

    def _tick_ip(self) -> None:
        position, event = self.ip.demand(self.drive_ticks)
        if event is not None:
            self.fault(event.code, slot=event.slot)
            return
        if position is None:  # armed, not started, or not armed: stand still
            self.demand_lag = 0.0
            self.demand, self.demand_velocity, _ = brake(
                self.demand, self.demand_velocity, self._quick_stop_decel(), self.tick_s
            )
            return
        # 0x607F caps the demand's speed as in profile position: a jump in the setpoints is
        # followed at that speed (the demand lags, the host sees a following error), never at
        # the speed one slot's jump implies (docs/protocol.md §9, drive rule 7)
        step = position - self.demand
        limit = int_value(self.values, (od.MAX_PROFILE_VELOCITY, 0))
        if limit:
            most = limit * self.tick_s
            step = min(most, max(-most, step))
        self.demand_velocity = step * self.tick_hz
        self.demand += step
        self.demand_lag = position - self.demand
