"""Machine configuration (``configs/machine.yaml``): node ids, streaming, monitors, homing.

Loaded strictly (unknown keys refused, bounds checked, file and line in every error) into
frozen dataclasses. Lengths in mm, angles in degrees, times in s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from dockctl.host.configuration.files import find_config
from dockctl.host.configuration.yaml_files import Section, load_yaml_mapping
from dockctl.host.devices.settings import AxesSettings, HomingSpec
from dockctl.host.executor.sections import (
    HomingSection,
    MonitorsSection,
    PlanningSection,
    StopSection,
    StreamSection,
    TimeoutsSection,
    TolerancesSection,
)
from dockctl.host.fitting import defaults

MACHINE_CONFIG = "machine.yaml"  # found by find_config: option, ./configs/, packaged
#: Virtual drive configuration the embedded backend starts with (segment rigid, un-homed).
VIRTUAL_DRIVES_CONFIG = "virtual-drives.yaml"


#: The largest value of each number of the ``fitting`` section (each must be above 0).
_FITTING_MAXIMA = {
    "insertion_speed_mm_s": 20.0,
    "residual_tolerance_mm": 10.0,
    "encoder_tolerance_mm": 50.0,
    "encoder_tolerance_deg": 5.0,
    "align_tolerance_mm": 5.0,
    "align_tolerance_deg": 1.0,
    "align_max_correction_mm": 50.0,
    "align_max_correction_deg": 5.0,
    "measure_timeout_s": 3600.0,
}


@dataclass(frozen=True)
class FittingSettings:
    """How ``dock --goal-from`` and ``align`` use a measurement (docs/fitting.md).

    Attributes:
        insertion_speed_mm_s: top speed of the final straight insertion along the segment
            axis (jerk-limited by the joints' limits).
        residual_tolerance_mm: a target farther than this from its fit is refused.
        encoder_tolerance_mm, encoder_tolerance_deg: the fitted current pose may differ from
            the encoders' forward kinematics by this much (|Δxyz|, max |Δangle|).
        align_tolerance_mm, align_tolerance_deg: the alignment is done within these.
        align_max_iterations: measurements of one alignment at most.
        align_max_correction_mm, align_max_correction_deg: a larger correction is a fault.
        measure_timeout_s: the measurement command is killed after this long.
    """

    insertion_speed_mm_s: float = 1.0
    residual_tolerance_mm: float = defaults.RESIDUAL_TOLERANCE_MM
    encoder_tolerance_mm: float = defaults.ENCODER_TOLERANCE_MM
    encoder_tolerance_deg: float = defaults.ENCODER_TOLERANCE_DEG
    align_tolerance_mm: float = defaults.ALIGN_TOLERANCE_MM
    align_tolerance_deg: float = defaults.ALIGN_TOLERANCE_DEG
    align_max_iterations: int = defaults.ALIGN_MAX_ITERATIONS
    align_max_correction_mm: float = defaults.ALIGN_MAX_CORRECTION_MM
    align_max_correction_deg: float = defaults.ALIGN_MAX_CORRECTION_DEG
    measure_timeout_s: float = 120.0

    @classmethod
    def from_section(cls, f: Section) -> FittingSettings:
        """The ``fitting`` section (a key left out keeps its default)."""
        d = cls()
        out = cls(
            **{key: f.float(key, getattr(d, key), above=0.0, maxval=maximum)
               for key, maximum in _FITTING_MAXIMA.items()},
            align_max_iterations=f.int("align_max_iterations", d.align_max_iterations,
                                       minval=1),
        )
        if out.align_max_iterations > 100:
            raise f.error("align_max_iterations", f"{out.align_max_iterations} is above the "
                          "maximum 100")
        f.finish()
        return out


@dataclass(frozen=True)
class MachineConfig:
    """Everything the executor needs besides the mechanism: one field per YAML section.

    Attributes:
        node_ids: CANopen node id of J1..J8.
        segment_mounted: paired joints (J1/J5 …) always move together.
        stream, monitors, timeouts, homing, tolerances: the sections of the same name.
        stop: ``stop`` (defaults when absent: the lifts hold).
        planning: the planner settings of ``dock``.
        fitting: ``dock --goal-from`` and ``align`` (defaults when the section is absent).
    """

    node_ids: tuple[int, ...]
    segment_mounted: bool
    stream: StreamSection
    monitors: MonitorsSection
    timeouts: TimeoutsSection
    homing: HomingSection
    tolerances: TolerancesSection
    stop: StopSection = StopSection()
    planning: PlanningSection = PlanningSection()
    fitting: FittingSettings = FittingSettings()

    @property
    def heartbeat_timeout_s(self) -> float:
        """A drive heartbeat older than this is a loss (periods × the drives' 0x1017)."""
        return self.monitors.heartbeat_timeout_periods * self.timeouts.drive_heartbeat_period_s

    def axes_settings(self, strokes_mm_deg: Sequence[float]) -> AxesSettings:
        """The device layer's settings, with the mechanism's half-strokes (0x607D)."""
        return AxesSettings(
            node_ids=self.node_ids,
            strokes_mm_deg=tuple(float(s) for s in strokes_mm_deg),
            homing=self.homing.joints,
            hold_after_stop=self.stop.hold_after_stop,
            following_error_mm_deg=self.monitors.following_error_mm_deg,
            stream_period_s=self.stream.period_s,
            lookahead_s=self.stream.lookahead_s,
            drive_heartbeat_period_s=self.timeouts.drive_heartbeat_period_s,
            host_heartbeat_period_s=self.timeouts.host_heartbeat_period_s,
            host_heartbeat_timeout_s=self.timeouts.host_heartbeat_timeout_s,
            heartbeat_timeout_s=self.heartbeat_timeout_s,
            connect_timeout_s=self.timeouts.connect_s,
            state_timeout_s=self.timeouts.state_s,
        )


def _node_ids(root: Section) -> tuple[int, ...]:
    node_ids = root.raw("node_ids")
    if not (isinstance(node_ids, list) and len(node_ids) == 8
            and all(isinstance(n, int) and 1 <= n <= 127 for n in node_ids)
            and len(set(node_ids)) == 8):
        raise root.error("node_ids", "needs 8 distinct node ids 1..127 (J1..J8)")
    return tuple(node_ids)


def _bool(root: Section, key: str) -> bool:
    value = root.raw(key)
    if not isinstance(value, bool):
        raise root.error(key, f"expected true or false, got {value!r}")
    return value


def load_machine_config(path: str | Path | None = None) -> MachineConfig:
    """Read ``configs/machine.yaml`` (found by :func:`find_config` when ``path`` is None).

    Raises:
        ConfigError: missing file, malformed YAML, unknown key, value out of bounds.
    """
    path = find_config(MACHINE_CONFIG, path, option="--machine").path
    root = Section(load_yaml_mapping(path), path, "")
    node_ids = _node_ids(root)
    stream = StreamSection.from_section(root.section("stream"))
    monitors = MonitorsSection.from_section(root.section("monitors"), stream.lookahead_s)
    timeouts = TimeoutsSection.from_section(root.section("timeouts"))
    segment_mounted = _bool(root, "segment_mounted")
    homing = HomingSection.from_section(root.section("homing"), segment_mounted)
    stop = StopSection.from_section(root.section("stop")) if root.has("stop") \
        else StopSection()
    tolerances = TolerancesSection.from_section(root.section("tolerances"))
    planning = PlanningSection.from_section(root.section("planning"))
    fitting = FittingSettings.from_section(root.section("fitting")) if root.has("fitting") \
        else FittingSettings()
    root.finish()
    return MachineConfig(node_ids=node_ids, segment_mounted=segment_mounted, stream=stream,
                         monitors=monitors, timeouts=timeouts, homing=homing,
                         tolerances=tolerances, stop=stop, planning=planning, fitting=fitting)


__all__ = [
    "MACHINE_CONFIG",
    "VIRTUAL_DRIVES_CONFIG",
    "FittingSettings",
    "HomingSection",
    "HomingSpec",
    "MachineConfig",
    "MonitorsSection",
    "PlanningSection",
    "StopSection",
    "StreamSection",
    "TimeoutsSection",
    "TolerancesSection",
    "load_machine_config",
]
