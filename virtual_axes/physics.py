"""Physics of one KYCT joint: stepper, transmission, feedback sensor, switches, end stops.

Everything advances in whole drive ticks of ``tick_s``, so a run is reproducible from its
inputs alone. Positions are in *axis units* (``_au``: mm linear, degrees rotary), motor
positions in microsteps, feedback in counts of the sensor.

Model (see docs/virtual_axes.md):

- The step generator takes a demand in feedback counts and converts it to microsteps with
  the drive's *belief* (the step count and sensor count it last agreed on, set at power-up and
  at every enable). The motor follows that microstep demand through a first-order lag
  (``follow_time_constant_s``) limited to ``max_step_rate_hz``; the motor position is a whole
  microstep.
- The true carriage/table position is the power-up position plus the microsteps actually
  taken. Missed steps (an injected stall, or the mechanical end stop) are steps the counter
  made and the mechanics did not.
- Positions are in the drive's counts, whose unit follows the drive's scaling objects
  0x608F/0x6091/0x6092 (protocol.scaling; at power-up the CiA 402 defaults of the EDS, 1 µm per
  count; the host writes 0.0004° per count for a rotary table). The feedback (10 µm grating
  scale, or 2500-line encoder ×4 on the motor) quantises the true position to its lines; it
  starts at an arbitrary count at power-up (steppers and incremental sensors forget where they
  are), so an axis is un-homed after every power-up.
- A de-energised motor makes no steps (``idle``): the axis stays where it is, or, for a lift
  carrying the segment (``backdrive_speed_au_s`` > 0), the load back-drives the ball screw
  downward at that speed until the end stop, unless its holding brake (``brake``,
  virtual_axes.brake) has engaged. Energised, the motor holds its microstep and the brake is
  open.
- Limit switches sit ``limit_overtravel_au`` beyond each end of the stroke; the home switch is
  active on one side of ``home_switch_au`` (positive by default); hard end stops sit beyond the switches.
"""

from __future__ import annotations

import math

from dockctl.virtual_axes.brake import HoldingBrake
from dockctl.virtual_axes.drive_config import AxisConfig, AxisKind, EncoderLocation


class AxisPhysics:
    """Ground truth and sensors of one joint, advanced one drive tick at a time.

    Args:
        config: the joint's mechanics.
        tick_s: length of one drive tick in seconds.
        counts_per_au: the drive's count unit (from its scaling objects), counts per mm/deg.
    """

    def __init__(self, config: AxisConfig, tick_s: float, counts_per_au: float) -> None:
        self.config = config
        self.tick_s = tick_s
        self.au_per_step = config.au_per_microstep
        self.resolution_au = config.feedback_resolution_au
        self.set_unit(counts_per_au)
        self._backdrive_au = config.backdrive_speed_au_s * tick_s
        self.max_steps_per_tick = config.max_step_rate_hz * tick_s
        self._lag_gain = tick_s / (config.follow_time_constant_s + tick_s)
        self.neg_limit_au = config.stroke_min_au - config.limit_overtravel_au
        self.pos_limit_au = config.stroke_max_au + config.limit_overtravel_au
        self.neg_stop_au = self.neg_limit_au - config.hard_stop_overtravel_au
        self.pos_stop_au = self.pos_limit_au + config.hard_stop_overtravel_au
        self.true_position_au = config.initial_position_au
        #: the holding brake (hardware: a node reset or power-up does not change it)
        self.brake = HoldingBrake(
            config.brake_fitted, round(config.brake_engage_time_s / tick_s)
        )
        # fault injection state
        self.forced_neg_limit = False
        self.forced_pos_limit = False
        self.stall_ticks = 0
        self.steps_to_miss = 0
        self.glitch_counts = 0
        self.glitch_ticks = 0
        self.power_up(config.power_up_counts)

    # ----------------------------------------------------------------------------- lifecycle
    def set_unit(self, counts_per_au: float) -> None:
        """Set the drive's count unit without keeping the reported count (power-up)."""
        self.counts_per_au = counts_per_au
        #: position counts per feedback line (10 for the 10 µm scale at 1 count = 1 µm)
        self.counts_per_line = self.resolution_au * counts_per_au
        self.quantum_counts = max(1, round(self.counts_per_line))
        self.steps_per_count = 1.0 / (counts_per_au * self.au_per_step)

    def rescale(self, counts_per_au: float) -> float:
        """The drive's count unit changed (0x608F/0x6091/0x6092 written).

        The feedback keeps reporting the same physical position, now in the new unit.

        Returns:
            new counts per old count (the drive scales its own count-valued state by it).
        """
        ratio = counts_per_au / self.counts_per_au
        plain = self.raw_counts - self.glitch_counts
        self.set_unit(counts_per_au)
        lines = self._lines(self.true_position_au)
        self._count_base = round(plain * ratio) - round(lines * self.counts_per_line)
        self.glitch_counts = round(self.glitch_counts * ratio)
        self._update_sensors()
        self.rereference()
        return ratio

    def power_up(self, counts_at_power_up: int) -> None:
        """Forget the motor and sensor positions; the mechanics stay where they are.

        Args:
            counts_at_power_up: the (arbitrary) feedback count reported at the current
                physical position.
        """
        self._origin_au = self.true_position_au
        self._steps_taken = 0  # microsteps the mechanics followed since power-up
        self.step_count = 0  # microsteps the step generator made since power-up
        self.motor_steps_f = 0.0
        self.motor_velocity_steps_s = 0.0
        self._count_base = counts_at_power_up - round(
            self._lines(self._origin_au) * self.counts_per_line
        )
        self.raw_counts = counts_at_power_up
        self.rereference()
        self._update_sensors()

    def rereference(self) -> None:
        """Make the step generator's belief agree with the sensor (done on every enable)."""
        self._belief_steps = self.step_count
        self._belief_counts = self.raw_counts

    def belief_error_counts(self) -> float:
        """Sensor minus what the step count says (missed steps, a stall, a glitch), counts."""
        expected = (
            self._belief_counts + (self.step_count - self._belief_steps) / self.steps_per_count
        )
        return self.raw_counts - expected

    def motor_state_counts(self) -> tuple[float, float]:
        """Where the motor is and how fast it turns, in raw feedback counts and counts/s, as
        the step generator believes it (the inverse of :meth:`counts_to_steps`)."""
        position = self._belief_counts + (
            self.motor_steps_f - self._belief_steps) / self.steps_per_count
        return position, self.motor_velocity_steps_s / self.steps_per_count

    def counts_to_steps(self, raw_counts: float) -> float:
        """The microstep count the drive believes corresponds to a raw feedback count."""
        return self._belief_steps + (raw_counts - self._belief_counts) * self.steps_per_count

    # ----------------------------------------------------------------------------- the tick
    def tick(self, demand_raw_counts: float) -> None:
        """Advance one drive tick towards a demand given in raw feedback counts."""
        if self.brake.fitted:
            self.brake.release()  # energised: the brake output opens the brake
        target = (
            self._belief_steps + (demand_raw_counts - self._belief_counts) * self.steps_per_count
        )
        motor = self.motor_steps_f
        if target == motor:  # at rest on the demand: no step, what the general case gives
            self.motor_velocity_steps_s = 0.0
            if self.glitch_ticks:
                self._update_sensors()
            if self.stall_ticks or self.glitch_ticks:
                self._count_glitch()
            return
        delta = (target - motor) * self._lag_gain
        if abs(target - motor) < 1.0:
            delta = target - motor  # settle onto the last microstep
        limit = self.max_steps_per_tick
        if delta > limit:
            delta = limit
        elif delta < -limit:
            delta = -limit
        motor += delta
        self.motor_steps_f = motor
        self.motor_velocity_steps_s = delta / self.tick_s
        new_count = round(motor)
        steps = new_count - self.step_count
        if steps:
            self.step_count = new_count
            self._move_mechanics(steps)
        elif self.glitch_ticks:
            self._update_sensors()
        if self.stall_ticks or self.glitch_ticks:
            self._count_glitch()

    def idle(self) -> None:
        """One drive tick with the motor de-energised: no step is made (whatever the sensor
        says); a loaded lift back-drives downward to its end stop until its brake holds."""
        self.motor_velocity_steps_s = 0.0
        drop = self._backdrive_au
        held = self.brake.hold_tick()
        if drop > 0.0 and not held and self.true_position_au > self.neg_stop_au:
            position = max(self.neg_stop_au, self.true_position_au - drop)
            # the screw turns the rotor: the mechanics move without a commanded step
            self._origin_au += position - self.true_position_au
            self.true_position_au = position
            self._update_sensors()
        elif self.glitch_ticks:
            self._update_sensors()
        self._count_glitch()

    def _move_mechanics(self, steps: int) -> None:
        if self.stall_ticks > 0:
            return  # the rotor slips: every commanded step is lost
        if self.steps_to_miss > 0:
            swallowed = min(self.steps_to_miss, abs(steps))
            self.steps_to_miss -= swallowed
            steps -= swallowed if steps > 0 else -swallowed
            if not steps:
                return
        taken = self._steps_taken + steps
        position = self._origin_au + taken * self.au_per_step
        if position > self.pos_stop_au or position < self.neg_stop_au:
            return  # against the mechanical end stop: the motor stalls
        self._steps_taken = taken
        self.true_position_au = position
        self._update_sensors()

    def _count_glitch(self) -> None:
        if self.stall_ticks > 0:
            self.stall_ticks -= 1
        if self.glitch_ticks > 0:
            self.glitch_ticks -= 1
            if self.glitch_ticks == 0:
                self.glitch_counts = 0
                self._update_sensors()

    def _lines(self, position_au: float) -> int:
        return math.floor(position_au / self.resolution_au + 1e-9)

    def _update_sensors(self) -> None:
        position = self.true_position_au
        self.raw_counts = (
            round(self._lines(position) * self.counts_per_line)
            + self._count_base
            + self.glitch_counts
        )
        self.neg_limit = position <= self.neg_limit_au or self.forced_neg_limit
        self.pos_limit = position >= self.pos_limit_au or self.forced_pos_limit
        above = position >= self.config.home_switch_au
        self.home_switch = above if self.config.home_switch_positive else not above

    # ----------------------------------------------------------------------------- faults
    def inject_stall(self, ticks: int) -> None:
        """For ``ticks`` drive ticks the rotor slips: steps are counted but nothing moves."""
        self.stall_ticks = max(self.stall_ticks, int(ticks))

    def inject_missed_steps(self, steps: int) -> None:
        """The next ``steps`` microsteps of any motion are lost (a short stall)."""
        self.steps_to_miss += int(steps)

    def inject_encoder_glitch(self, counts: int, ticks: int) -> None:
        """Add ``counts`` to the feedback for ``ticks`` drive ticks (``ticks`` ≤ 0: for good,
        on top of any earlier lasting glitch: every write is a jump)."""
        lasting = self.glitch_counts if self.glitch_ticks == 0 else 0
        self.glitch_counts = lasting + int(counts)
        self.glitch_ticks = int(ticks) if ticks > 0 else 0
        self._update_sensors()

    def force_limit(self, positive: bool, active: bool) -> None:
        """Force a limit switch input active (a trip) or back to its physical state."""
        if positive:
            self.forced_pos_limit = active
        else:
            self.forced_neg_limit = active
        self._update_sensors()

    # ----------------------------------------------------------------------------- truth
    @property
    def motor_angle_deg(self) -> float:
        """Motor shaft angle since power-up (what a motor-side encoder sees)."""
        return self._steps_taken * 360.0 / self.config.microsteps_per_motor_rev

    def describe(self) -> str:
        cfg = self.config
        where = ""
        if cfg.kind is AxisKind.ROTARY:
            where = " encoder on the " + (
                "motor" if cfg.encoder_location is EncoderLocation.MOTOR else "table"
            )
        return (
            f"{cfg.name}: {cfg.kind.value}, {self.au_per_step:.6g} {cfg.unit}/microstep, "
            f"{self.resolution_au:.6g} {cfg.unit}/feedback line ({self.quantum_counts} counts)"
            f"{where}"
        )
