"""Machine configuration (``configs/machine.yaml``): node ids, streaming, monitors, homing.

Loaded strictly (unknown keys refused, bounds checked, file and line in every error) into
frozen dataclasses. Lengths in mm, angles in degrees, times in s.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from dockctl.host.configuration.files import find_config
from dockctl.host.configuration.yaml_files import Section, load_yaml_mapping
from dockctl.protocol.cia402 import HomingMethod
from dockctl.protocol.joints import JOINT_NAMES, JOINTS
from dockctl.protocol.timing import SUPPORTED_PERIODS_US

MACHINE_CONFIG = "machine.yaml"  # found by find_config: option, ./configs/, packaged
#: Virtual drive configuration the embedded backend starts with (segment rigid, un-homed).
VIRTUAL_DRIVES_CONFIG = "virtual-drives.yaml"


@dataclass(frozen=True)
class HomingSpec:
    """How one joint homes (CiA 402 homing mode 6).

    Attributes:
        method: 0x6098.
        search_speed: 0x6099:01, mm/s or deg/s.
        latch_speed: 0x6099:02, mm/s or deg/s.
        acceleration: 0x609A, mm/s² or deg/s².
        offset: 0x607C home offset, mm or deg.
        timeout_s: host-side limit for the whole homing of this joint.
    """

    method: HomingMethod
    search_speed: float
    latch_speed: float
    acceleration: float
    offset: float
    timeout_s: float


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
    residual_tolerance_mm: float = 0.2
    encoder_tolerance_mm: float = 0.5
    encoder_tolerance_deg: float = 0.05
    align_tolerance_mm: float = 0.02
    align_tolerance_deg: float = 0.01
    align_max_iterations: int = 3
    align_max_correction_mm: float = 2.0
    align_max_correction_deg: float = 0.2
    measure_timeout_s: float = 120.0


def _fitting(root: Section) -> FittingSettings:
    """The optional ``fitting`` section (defaults when absent)."""
    if not root.has("fitting"):
        return FittingSettings()
    f = root.section("fitting")
    d = FittingSettings()
    out = FittingSettings(
        insertion_speed_mm_s=f.float("insertion_speed_mm_s", d.insertion_speed_mm_s,
                                     above=0.0, maxval=20.0),
        residual_tolerance_mm=f.float("residual_tolerance_mm", d.residual_tolerance_mm,
                                      above=0.0, maxval=10.0),
        encoder_tolerance_mm=f.float("encoder_tolerance_mm", d.encoder_tolerance_mm,
                                     above=0.0, maxval=50.0),
        encoder_tolerance_deg=f.float("encoder_tolerance_deg", d.encoder_tolerance_deg,
                                      above=0.0, maxval=5.0),
        align_tolerance_mm=f.float("align_tolerance_mm", d.align_tolerance_mm,
                                   above=0.0, maxval=5.0),
        align_tolerance_deg=f.float("align_tolerance_deg", d.align_tolerance_deg,
                                    above=0.0, maxval=1.0),
        align_max_iterations=f.int("align_max_iterations", d.align_max_iterations, minval=1),
        align_max_correction_mm=f.float("align_max_correction_mm", d.align_max_correction_mm,
                                        above=0.0, maxval=50.0),
        align_max_correction_deg=f.float("align_max_correction_deg",
                                         d.align_max_correction_deg, above=0.0, maxval=5.0),
        measure_timeout_s=f.float("measure_timeout_s", d.measure_timeout_s,
                                  above=0.0, maxval=3600.0),
    )
    if out.align_max_iterations > 100:
        raise f.error("align_max_iterations", f"{out.align_max_iterations} is above the "
                      "maximum 100")
    f.finish()
    return out


@dataclass(frozen=True)
class MachineConfig:
    """Everything the executor needs besides the mechanism.

    Attributes:
        node_ids: CANopen node id of J1..J8.
        stream_period_s: interpolation period (0x60C2) of the stream.
        lookahead_s: how far ahead of the drives' clock setpoints are sent.
        following_error: per joint, mm/deg: a larger |setpoint − feedback| trips E-STOP.
        rigid_tolerance_mm: allowed change of the support-point distance (2300 mm).
        heartbeat_timeout_periods: a drive heartbeat older than this many producer
            periods is a loss.
        feedback_timeout_s: during a stream, no TPDO1 from a drive for this long is a loss.
        drive_heartbeat_period_s: 0x1017 written to every drive.
        host_heartbeat_period_s: how often the host sends its heartbeat (node 0x7F).
        host_heartbeat_timeout_s: 0x1016:01 written to every drive: no host heartbeat for
            this long stops the drive.
        connect_timeout_s: wait for all heartbeats.
        state_timeout_s: wait for a CiA 402 transition.
        estop_timeout_s: wait for all drives to report quick stop.
        segment_mounted: paired joints (J1/J5 …) always move together.
        homing_sequence: groups of joints homed together, in order.
        homing: per joint.
        final_pose_tolerance_mm / _deg: dock verification.
        plan_start_tolerance_mm / _deg: a given plan's start vs the measured pose.
        jog_max_mm / _deg: largest single jog.
        park_pose: where homing leaves the segment, [x, y, z mm, α, β, γ deg]; None = the
            mechanism's zero pose (every joint at mid-stroke).
        receive_backlog_limit_s: the host handling frames later than this has fallen behind.
        stream_margin_min_s: the drives holding fewer setpoints than this is a host fault.
        hold_after_stop: per joint: after an e-stop stay in QUICK STOP ACTIVE, holding (the
            lifts J3/J7: a de-energised ball screw under the segment's weight back-drives).
        plan_t_max_s, plan_population, plan_iterations: the planner settings of ``dock``
            (``dockctl plan`` keeps the paper's t_max = 450 s for comparison with the paper).
        fitting: ``dock --goal-from`` and ``align`` (defaults when the section is absent).
    """

    node_ids: tuple[int, ...]
    stream_period_s: float
    lookahead_s: float
    following_error: tuple[float, ...]
    rigid_tolerance_mm: float
    heartbeat_timeout_periods: float
    feedback_timeout_s: float
    drive_heartbeat_period_s: float
    host_heartbeat_period_s: float
    host_heartbeat_timeout_s: float
    connect_timeout_s: float
    state_timeout_s: float
    estop_timeout_s: float
    segment_mounted: bool
    homing_sequence: tuple[tuple[int, ...], ...]
    homing: tuple[HomingSpec, ...]
    final_pose_tolerance_mm: float
    final_pose_tolerance_deg: float
    plan_start_tolerance_mm: float
    plan_start_tolerance_deg: float
    jog_max_mm: float
    jog_max_deg: float
    park_pose: tuple[float, ...] | None = None
    receive_backlog_limit_s: float = 0.5
    stream_margin_min_s: float = 0.05
    hold_after_stop: tuple[bool, ...] = (False, False, True, False, False, False, True, False)
    plan_t_max_s: float = 100.0
    plan_population: int = 100
    plan_iterations: int = 150
    fitting: FittingSettings = FittingSettings()

    @property
    def stream_period_us(self) -> int:
        return round(self.stream_period_s * 1e6)

    @property
    def heartbeat_timeout_s(self) -> float:
        return self.heartbeat_timeout_periods * self.drive_heartbeat_period_s


def _joint_index(sec: Section, key: str, name: object) -> int:
    if name not in JOINT_NAMES:
        raise sec.error(key, f"unknown joint {name!r} (J1..J8)")
    return JOINT_NAMES.index(name)  # type: ignore[arg-type]


def _bool(sec: Section, key: str) -> bool:
    value = sec.raw(key)
    if not isinstance(value, bool):
        raise sec.error(key, f"expected true or false, got {value!r}")
    return value


def load_machine_config(path: str | Path | None = None) -> MachineConfig:
    """Read ``configs/machine.yaml``.

    Raises:
        ConfigError: missing file, malformed YAML, unknown key, value out of bounds.
    """
    path = find_config(MACHINE_CONFIG, path, option="--machine").path
    root = Section(load_yaml_mapping(path), path, "")
    node_ids = root.raw("node_ids")
    if not (isinstance(node_ids, list) and len(node_ids) == 8
            and all(isinstance(n, int) and 1 <= n <= 127 for n in node_ids)
            and len(set(node_ids)) == 8):
        raise root.error("node_ids", "needs 8 distinct node ids 1..127 (J1..J8)")
    s = root.section("stream")
    period = s.float("period_s", above=0.0, maxval=0.1)
    if round(period * 1e6) not in SUPPORTED_PERIODS_US:
        raise s.error("period_s", f"{period} s not supported; drives accept "
                      f"{', '.join(str(p / 1e6) for p in SUPPORTED_PERIODS_US)} s")
    lookahead = s.float("lookahead_s", above=2 * period, maxval=1.5)
    s.finish()
    m = root.section("monitors")
    fe_sec = m.section("following_error")
    following = tuple(fe_sec.float(j, above=0.0, maxval=50.0) for j in JOINT_NAMES)
    fe_sec.finish()
    rigid = m.float("rigid_tolerance_mm", above=0.0, maxval=50.0)
    hb_periods = m.float("heartbeat_timeout_periods", minval=1.5, maxval=10.0)
    fb_timeout = m.float("feedback_timeout_s", above=0.0, maxval=5.0)
    backlog = m.float("receive_backlog_limit_s", above=0.0, maxval=lookahead) \
        if m.has("receive_backlog_limit_s") else min(0.5, lookahead / 2)
    margin = m.float("stream_margin_min_s", above=0.0, maxval=lookahead / 2) \
        if m.has("stream_margin_min_s") else 0.05
    m.finish()
    t = root.section("timeouts")
    hb_period = t.float("drive_heartbeat_period_s", minval=0.01, maxval=1.0)
    host_period = t.float("host_heartbeat_period_s", minval=0.01, maxval=1.0)
    host_timeout = t.float("host_heartbeat_timeout_s", minval=2 * host_period, maxval=5.0)
    connect = t.float("connect_s", above=0.0, maxval=60.0)
    state = t.float("state_s", above=0.0, maxval=30.0)
    estop = t.float("estop_s", above=0.0, maxval=5.0)
    t.finish()
    segment_mounted = root.raw("segment_mounted")
    if not isinstance(segment_mounted, bool):
        raise root.error("segment_mounted", f"expected true or false, got {segment_mounted!r}")
    h = root.section("homing")
    seq_raw = h.raw("sequence")
    if not isinstance(seq_raw, list) or not seq_raw:
        raise h.error("sequence", "needs a list of joint groups, e.g. [[J3, J7], [J1, J5]]")
    sequence = []
    for group in seq_raw:
        if not isinstance(group, list) or not group:
            raise h.error("sequence", f"group {group!r} is not a non-empty list of joints")
        sequence.append(tuple(_joint_index(h, "sequence", j) for j in group))
    flat = [j for g in sequence for j in g]
    if sorted(flat) != list(range(8)):
        raise h.error("sequence", "must name every joint J1..J8 exactly once")
    if segment_mounted:
        for g in sequence:
            for j in g:
                pair = JOINTS[j].pair
                if JOINT_NAMES.index(pair) not in g:
                    raise h.error("sequence", f"with segment_mounted, {JOINT_NAMES[j]} must home "
                                  f"together with {pair}")
    specs = []
    joints = h.section("joints")
    for name in JOINT_NAMES:
        js = joints.section(name)
        method_code = js.raw("method")
        try:
            method = HomingMethod(method_code)
        except ValueError:
            raise js.error("method", f"unsupported homing method {method_code!r}; use one of "
                           f"{', '.join(str(m.value) for m in HomingMethod)}") from None
        specs.append(HomingSpec(
            method=method,
            search_speed=js.float("search_speed", above=0.0, maxval=20.0),
            latch_speed=js.float("latch_speed", above=0.0, maxval=20.0),
            acceleration=js.float("acceleration", above=0.0, maxval=11.0),
            offset=js.float("offset", minval=-100.0, maxval=100.0),
            timeout_s=js.float("timeout_s", above=0.0, maxval=600.0),
        ))
        js.finish()
    joints.finish()
    park = None
    if h.has("park_pose"):
        raw = h.raw("park_pose")
        if not (isinstance(raw, list) and len(raw) == 6 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in raw)):
            raise h.error("park_pose", "needs 6 finite numbers [x, y, z mm, α, β, γ deg]")
        park = tuple(float(v) for v in raw)
    h.finish()
    hold = tuple(j in (2, 6) for j in range(8))
    if root.has("stop"):
        st = root.section("stop")
        hs = st.section("hold_after_stop")
        hold = tuple(_bool(hs, name) for name in JOINT_NAMES)
        hs.finish()
        st.finish()
    tol = root.section("tolerances")
    cfg = MachineConfig(
        node_ids=tuple(node_ids),
        stream_period_s=period,
        lookahead_s=lookahead,
        following_error=following,
        rigid_tolerance_mm=rigid,
        heartbeat_timeout_periods=hb_periods,
        feedback_timeout_s=fb_timeout,
        drive_heartbeat_period_s=hb_period,
        host_heartbeat_period_s=host_period,
        host_heartbeat_timeout_s=host_timeout,
        connect_timeout_s=connect,
        state_timeout_s=state,
        estop_timeout_s=estop,
        segment_mounted=segment_mounted,
        homing_sequence=tuple(sequence),
        homing=tuple(specs),
        park_pose=park,
        receive_backlog_limit_s=backlog,
        stream_margin_min_s=margin,
        hold_after_stop=hold,
        final_pose_tolerance_mm=tol.float("final_pose_mm", above=0.0, maxval=10.0),
        final_pose_tolerance_deg=tol.float("final_pose_deg", above=0.0, maxval=5.0),
        plan_start_tolerance_mm=tol.float("plan_start_mm", above=0.0, maxval=10.0),
        plan_start_tolerance_deg=tol.float("plan_start_deg", above=0.0, maxval=5.0),
        jog_max_mm=tol.float("jog_max_mm", above=0.0, maxval=200.0),
        jog_max_deg=tol.float("jog_max_deg", above=0.0, maxval=20.0),
    )
    tol.finish()
    pl = root.section("planning")
    cfg = dataclasses.replace(
        cfg,
        plan_t_max_s=pl.float("t_max_s", above=0.0, maxval=3600.0),
        plan_population=pl.int("population", minval=4),
        plan_iterations=pl.int("iterations", minval=1),
    )
    pl.finish()
    cfg = dataclasses.replace(cfg, fitting=_fitting(root))
    root.finish()
    return cfg
