"""The objects side of a drive: identity, scaling (0x608F/0x6091/0x6092), physics objects
(0x2030) and fault injection (0x2020).

A mixin of ``Drive`` (docs/protocol.md §4, §12, §13). The drive powers up with the EDS
(CiA 402) scaling and follows what the host writes: the physics rescales its counts.
"""

from __future__ import annotations

from canopen.sdo import SdoAbortedError

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import QuickStopOption
from dockctl.protocol.errors import ScalingError
from dockctl.protocol.joints import IDENTITY
from dockctl.protocol.scaling import AxisScaling
from dockctl.virtual_axes.drive_config import AxisKind
from dockctl.virtual_axes.objects import (
    ABORT_INVALID_VALUE,
    ABORT_VALUE_TOO_LOW,
    ABORT_WRONG_STATE,
    int_value,
)

SUPPORTED_QUICK_STOP_OPTIONS = frozenset(o.value for o in QuickStopOption)
#: 0x608F:01/02, 0x6091:01/02, 0x6092:01/02 in AxisScaling's field order
SCALING_KEYS = (
    (od.POSITION_ENCODER_RESOLUTION, od.POSITION_ENCODER_RESOLUTION_INCREMENTS),
    (od.POSITION_ENCODER_RESOLUTION, od.POSITION_ENCODER_RESOLUTION_MOTOR_REVOLUTIONS),
    (od.GEAR_RATIO, od.GEAR_RATIO_MOTOR_REVOLUTIONS),
    (od.GEAR_RATIO, od.GEAR_RATIO_SHAFT_REVOLUTIONS),
    (od.FEED_CONSTANT, od.FEED_CONSTANT_FEED),
    (od.FEED_CONSTANT, od.FEED_CONSTANT_SHAFT_REVOLUTIONS),
)


class InjectedCrash(RuntimeError):
    """A deliberate crash of the drive loop (fault injection 0x2020:08 / ``Faults.crash``)."""


class DriveObjects:
    """Identity, scaling, physics objects and fault injection; mixed into ``Drive``."""

    def _set_monitor_thresholds(self) -> None:
        p = self.physics
        # feedback faster than the step generator can move, plus two lines: an encoder glitch
        self._glitch_threshold = p.max_steps_per_tick / p.steps_per_count + 2 * p.quantum_counts
        # sensor and step count disagree by more than 64 microsteps: the motor is blocked
        self._stall_threshold = max(4 * p.quantum_counts, 64 / p.steps_per_count)

    def _scaling(self) -> AxisScaling:
        """The count unit the scaling objects 0x608F/0x6091/0x6092 give now.

        Raises:
            ScalingError: a value is 0 (or not an UNSIGNED32).
        """
        v = self.values
        return AxisScaling(
            self.axis.kind,
            *(int_value(v, key) for key in SCALING_KEYS),
        )

    def _on_scaling(self, key: tuple[int, int], value: int, previous: int) -> None:
        """A scaling object written: the drive's counts follow (docs/protocol.md §12)."""
        if self.sm.power_enabled:
            self.values[key] = previous
            raise SdoAbortedError(ABORT_WRONG_STATE)  # not while the motor is energised
        try:
            scaling = self._scaling()
        except ScalingError as err:
            self.values[key] = previous
            raise SdoAbortedError(ABORT_VALUE_TOO_LOW) from err
        ratio = self.physics.rescale(scaling.counts_per_unit)
        self.offset_counts = round(self.offset_counts * ratio)
        self.demand = float(self.position_actual)
        self.demand_velocity = 0.0
        self._prev_raw = self.physics.raw_counts
        self._velocity_raw = self.physics.raw_counts
        self._set_monitor_thresholds()
        self._apply_physics_objects()

    def _apply_axis_objects(self) -> None:
        """Identity and physics objects of this joint (the EDS holds a linear one). The
        scaling objects keep their CiA 402 defaults: the host writes them (§12)."""
        axis = self.axis
        v = self.values
        identity = IDENTITY[axis.kind]
        v[(od.IDENTITY, od.IDENTITY_VENDOR_ID)] = identity.vendor_id
        v[(od.IDENTITY, od.IDENTITY_PRODUCT_CODE)] = identity.product_code
        v[(od.IDENTITY, od.IDENTITY_REVISION)] = identity.revision
        v[(od.IDENTITY, od.IDENTITY_SERIAL)] = axis.node_id
        # the holding brake is hardware: it survives a reset node (docs/protocol.md §13)
        v[(od.HOLDING_BRAKE, od.HB_FITTED)] = 1 if axis.brake_fitted else 0
        v[(od.HOLDING_BRAKE, od.HB_ENGAGE_TIME_MS)] = (
            round(axis.brake_engage_time_s * 1000) if axis.brake_fitted else 0
        )
        self._apply_physics_objects()

    def _apply_physics_objects(self) -> None:
        """0x2030: the simulated mechanics in the drive's current counts."""
        axis = self.axis
        v = self.values
        rotary = axis.kind is AxisKind.ROTARY
        p = self.physics
        cpa = p.counts_per_au
        v[(od.AXIS_PHYSICS, od.AP_NEGATIVE_LIMIT_SWITCH_COUNTS)] = round(p.neg_limit_au * cpa)
        v[(od.AXIS_PHYSICS, od.AP_POSITIVE_LIMIT_SWITCH_COUNTS)] = round(p.pos_limit_au * cpa)
        v[(od.AXIS_PHYSICS, od.AP_HOME_SWITCH_COUNTS)] = round(axis.home_switch_au * cpa)
        v[(od.AXIS_PHYSICS, od.AP_FULL_STEPS_PER_REV)] = axis.full_steps_per_rev
        v[(od.AXIS_PHYSICS, od.AP_MICROSTEPS)] = axis.microsteps
        v[(od.AXIS_PHYSICS, od.AP_MAX_STEP_RATE)] = round(axis.max_step_rate_hz)
        v[(od.AXIS_PHYSICS, od.AP_FEEDBACK_QUANTUM_COUNTS)] = p.quantum_counts
        v[(od.AXIS_PHYSICS, od.AP_AXIS_KIND)] = 1 if rotary else 0

    # ================================================================= fault injection (OD)
    def _on_fault_injection(self, subindex: int, value) -> None:
        p = self.physics
        if subindex == od.FI_HEARTBEAT_PAUSED:
            self.heartbeat.paused = bool(value)
        elif subindex == od.FI_STALL:
            p.inject_stall(10**9 if value else 0)
            if not value:
                p.stall_ticks = 0
        elif subindex == od.FI_ENCODER_GLITCH_COUNTS:
            p.inject_encoder_glitch(int(value), 0)
        elif subindex == od.FI_LIMIT_SWITCH_TRIP:
            p.force_limit(False, bool(int(value) & 1))
            p.force_limit(True, bool(int(value) & 2))
        elif subindex == od.FI_MUTE:
            if value:
                self._mute_pending = True  # after the SDO acknowledgement has gone out
        elif subindex == od.FI_CRASH:
            self.crash_pending = bool(value)  # in the next tick, after the acknowledgement
        elif subindex not in (od.FI_DROP_SETPOINTS, od.FI_DELAY_SETPOINTS_MS):
            raise SdoAbortedError(ABORT_INVALID_VALUE)

    @property
    def drop_setpoints(self) -> bool:
        return bool(self.values.get((od.FAULT_INJECTION, od.FI_DROP_SETPOINTS), 0))

    @property
    def delay_setpoints_s(self) -> float:
        return int_value(self.values, (od.FAULT_INJECTION, od.FI_DELAY_SETPOINTS_MS)) / 1000.0
