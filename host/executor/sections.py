"""One frozen dataclass per section of ``configs/machine.yaml``, each read by ``from_section``.

Every reader takes the section's :class:`~dockctl.host.configuration.yaml_files.Section`, checks
bounds, refuses unknown keys and names file, line and key on error. Field names carry their
unit; per-joint tuples are in J1..J8 order and in each joint's unit (``_mm_deg``: mm for a
linear joint, degrees for the rotary J4/J8). The homing of one joint is
:class:`dockctl.host.devices.settings.HomingSpec` (the device layer's own type).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dockctl.host.configuration.yaml_files import Section
from dockctl.host.devices.settings import HomingSpec
from dockctl.protocol.joints import JOINT_NAMES, JOINTS
from dockctl.protocol.timing import SUPPORTED_PERIODS_US

DOCK_SELECT = ("margins", "average", "fastest")
"""The rules ``dock`` can execute (configs/machine.yaml ``planning.select``, ``--select``)."""


@dataclass(frozen=True)
class StreamSection:
    """``stream``: interpolation period (0x60C2) and how far ahead setpoints are sent."""

    period_s: float
    lookahead_s: float

    @property
    def period_us(self) -> int:
        return round(self.period_s * 1e6)

    @classmethod
    def from_section(cls, s: Section) -> StreamSection:
        period = s.float("period_s", above=0.0, maxval=0.1)
        if round(period * 1e6) not in SUPPORTED_PERIODS_US:
            raise s.error("period_s", f"{period} s not supported; drives accept "
                          f"{', '.join(str(p / 1e6) for p in SUPPORTED_PERIODS_US)} s")
        lookahead = s.float("lookahead_s", above=2 * period, maxval=1.5)
        s.finish()
        return cls(period, lookahead)


@dataclass(frozen=True)
class MonitorsSection:
    """``monitors``: what trips E-STOP.

    Attributes:
        following_error_mm_deg: per joint, a larger |setpoint − feedback| trips.
        rigid_tolerance_mm: allowed change of the support-point distance (2300 mm).
        heartbeat_timeout_periods: a drive heartbeat older than this many producer periods
            is a loss.
        feedback_timeout_s: during a stream, no TPDO1 from a drive for this long is a loss.
        receive_backlog_limit_s: the host handling frames later than this has fallen behind.
        stream_margin_min_s: the drives holding fewer setpoints than this is a host fault.
    """

    following_error_mm_deg: tuple[float, ...]
    rigid_tolerance_mm: float
    heartbeat_timeout_periods: float
    feedback_timeout_s: float
    receive_backlog_limit_s: float
    stream_margin_min_s: float

    @classmethod
    def from_section(cls, m: Section, lookahead_s: float) -> MonitorsSection:
        """Read ``monitors``; the optional limits are bounded by the stream's lookahead."""
        fe = m.section("following_error")
        following = tuple(fe.float(j, above=0.0, maxval=50.0) for j in JOINT_NAMES)
        fe.finish()
        rigid = m.float("rigid_tolerance_mm", above=0.0, maxval=50.0)
        periods = m.float("heartbeat_timeout_periods", minval=1.5, maxval=10.0)
        feedback = m.float("feedback_timeout_s", above=0.0, maxval=5.0)
        backlog = m.float("receive_backlog_limit_s", above=0.0, maxval=lookahead_s) \
            if m.has("receive_backlog_limit_s") else min(0.5, lookahead_s / 2)
        margin = m.float("stream_margin_min_s", above=0.0, maxval=lookahead_s / 2) \
            if m.has("stream_margin_min_s") else 0.05
        m.finish()
        return cls(following, rigid, periods, feedback, backlog, margin)


@dataclass(frozen=True)
class TimeoutsSection:
    """``timeouts``: heartbeats written to the drives and how long the host waits."""

    drive_heartbeat_period_s: float
    host_heartbeat_period_s: float
    host_heartbeat_timeout_s: float
    connect_s: float
    state_s: float
    estop_s: float

    @classmethod
    def from_section(cls, t: Section) -> TimeoutsSection:
        drive_period = t.float("drive_heartbeat_period_s", minval=0.01, maxval=1.0)
        host_period = t.float("host_heartbeat_period_s", minval=0.01, maxval=1.0)
        out = cls(
            drive_heartbeat_period_s=drive_period,
            host_heartbeat_period_s=host_period,
            host_heartbeat_timeout_s=t.float("host_heartbeat_timeout_s",
                                             minval=2 * host_period, maxval=5.0),
            connect_s=t.float("connect_s", above=0.0, maxval=60.0),
            state_s=t.float("state_s", above=0.0, maxval=30.0),
            estop_s=t.float("estop_s", above=0.0, maxval=5.0),
        )
        t.finish()
        return out


def _joint_index(sec: Section, key: str, name: object) -> int:
    if name not in JOINT_NAMES:
        raise sec.error(key, f"unknown joint {name!r} (J1..J8)")
    return JOINT_NAMES.index(name)  # type: ignore[arg-type]


def _homing_sequence(h: Section, segment_mounted: bool) -> tuple[tuple[int, ...], ...]:
    """``homing.sequence``: groups of joint indices, every joint once, pairs together."""
    raw = h.raw("sequence")
    if not isinstance(raw, list) or not raw:
        raise h.error("sequence", "needs a list of joint groups, e.g. [[J3, J7], [J1, J5]]")
    sequence = []
    for group in raw:
        if not isinstance(group, list) or not group:
            raise h.error("sequence", f"group {group!r} is not a non-empty list of joints")
        sequence.append(tuple(_joint_index(h, "sequence", j) for j in group))
    if sorted(j for g in sequence for j in g) != list(range(len(JOINTS))):
        raise h.error("sequence", "must name every joint J1..J8 exactly once")
    if segment_mounted:
        for g in sequence:
            for j in g:
                pair = JOINTS[j].pair
                if JOINT_NAMES.index(pair) not in g:
                    raise h.error("sequence", f"with segment_mounted, {JOINT_NAMES[j]} must home "
                                  f"together with {pair}")
    return tuple(sequence)


def _park_pose(h: Section) -> tuple[float, ...] | None:
    if not h.has("park_pose"):
        return None
    raw = h.raw("park_pose")
    if not (isinstance(raw, list) and len(raw) == 6 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in raw)):
        raise h.error("park_pose", "needs 6 finite numbers [x, y, z mm, yaw, pitch, roll deg]")
    return tuple(float(v) for v in raw)


@dataclass(frozen=True)
class HomingSection:
    """``homing``: the order of the groups, each joint's homing, where homing leaves the segment.

    Attributes:
        sequence: groups of joint indices (0..7) homed together, in order.
        joints: per joint.
        park_pose: [x, y, z mm, yaw, pitch, roll deg] after homing; None = the mechanism's zero pose
            (every joint at mid-stroke).
    """

    sequence: tuple[tuple[int, ...], ...]
    joints: tuple[HomingSpec, ...]
    park_pose: tuple[float, ...] | None = None

    @classmethod
    def from_section(cls, h: Section, segment_mounted: bool) -> HomingSection:
        sequence = _homing_sequence(h, segment_mounted)
        js = h.section("joints")
        specs = tuple(HomingSpec.from_section(js.section(name)) for name in JOINT_NAMES)
        js.finish()
        park = _park_pose(h)
        h.finish()
        return cls(sequence, specs, park)


@dataclass(frozen=True)
class StopSection:
    """``stop`` (optional): which joints hold after an e-stop, and how a stop is verified.

    Default: the lifts (J3/J7: a de-energised ball screw under the segment's weight
    back-drives) stay in QUICK STOP ACTIVE, holding; the others are released. After every
    stop each joint's TPDO1 positions are watched for ``hold_window_s`` (frame time): a joint
    whose positions spread more than ``still_mm`` / ``still_deg`` in that window is NOT HELD.
    """

    hold_after_stop: tuple[bool, ...] = tuple(j.carries_load for j in JOINTS)
    hold_window_s: float = 0.5
    still_mm: float = 0.02
    still_deg: float = 0.005

    @classmethod
    def from_section(cls, st: Section) -> StopSection:
        hs = st.section("hold_after_stop")
        hold = []
        for name in JOINT_NAMES:
            value = hs.raw(name)
            if not isinstance(value, bool):
                raise hs.error(name, f"expected true or false, got {value!r}")
            hold.append(value)
        hs.finish()
        d = cls()
        out = cls(tuple(hold),
                  hold_window_s=st.float("hold_window_s", d.hold_window_s, minval=0.1,
                                         maxval=10.0),
                  still_mm=st.float("still_mm", d.still_mm, above=0.0, maxval=1.0),
                  still_deg=st.float("still_deg", d.still_deg, above=0.0, maxval=1.0))
        st.finish()
        return out


@dataclass(frozen=True)
class TolerancesSection:
    """``tolerances``: dock verification, a given plan's start vs the measured pose, jogs."""

    final_pose_mm: float
    final_pose_deg: float
    plan_start_mm: float
    plan_start_deg: float
    jog_max_mm: float
    jog_max_deg: float

    @classmethod
    def from_section(cls, tol: Section) -> TolerancesSection:
        out = cls(
            final_pose_mm=tol.float("final_pose_mm", above=0.0, maxval=10.0),
            final_pose_deg=tol.float("final_pose_deg", above=0.0, maxval=5.0),
            plan_start_mm=tol.float("plan_start_mm", above=0.0, maxval=10.0),
            plan_start_deg=tol.float("plan_start_deg", above=0.0, maxval=5.0),
            jog_max_mm=tol.float("jog_max_mm", above=0.0, maxval=200.0),
            jog_max_deg=tol.float("jog_max_deg", above=0.0, maxval=20.0),
        )
        tol.finish()
        return out


@dataclass(frozen=True)
class PlanningSection:
    """``planning``: how ``dock`` plans (``dockctl plan`` keeps the paper's t_max = 450 s).

    ``select`` is the dock's rule (``margins``: the fastest shape timed so that every joint's
    peak |v|, |a|, |jerk| stay within ``*_fraction`` of its limits; ``average``: the paper's
    eq. 31; ``fastest``: at the limits themselves), docs/planner.md.
    """

    t_max_s: float = 100.0
    population: int = 100
    iterations: int = 150
    select: str = "margins"
    velocity_fraction: float = 1.0
    accel_fraction: float = 0.9
    jerk_fraction: float = 0.8

    @classmethod
    def from_section(cls, pl: Section) -> PlanningSection:
        d = cls()
        out = cls(
            t_max_s=pl.float("t_max_s", above=0.0, maxval=3600.0),
            population=pl.int("population", minval=4),
            iterations=pl.int("iterations", minval=1),
            select=pl.str("select", d.select, choices=DOCK_SELECT),
            velocity_fraction=pl.float("velocity_fraction", d.velocity_fraction, above=0.0,
                                       maxval=1.0),
            accel_fraction=pl.float("accel_fraction", d.accel_fraction, above=0.0, maxval=1.0),
            jerk_fraction=pl.float("jerk_fraction", d.jerk_fraction, above=0.0, maxval=1.0),
        )
        pl.finish()
        return out
