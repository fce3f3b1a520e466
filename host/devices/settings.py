"""What the device layer needs to know: the drives' own settings, independent of any config file.

:class:`AxesSettings` is everything :class:`dockctl.host.devices.axes.Axes` writes to the drives
or waits for (node ids, strokes, homing, heartbeats, buffer, timeouts). The executor builds it
from its machine configuration; the devices never see that configuration.
Per-joint values are in the joint's unit (mm for a linear joint, degrees for the rotary J4/J8),
hence the ``_mm_deg`` in their names.
"""

from __future__ import annotations

from dataclasses import dataclass

from dockctl.host.configuration.yaml_files import Section
from dockctl.protocol.cia402 import HomingMethod
from dockctl.protocol.timing import DEFAULT_BUFFER_SIZE, slots_for


@dataclass(frozen=True)
class HomingSpec:
    """How one joint homes (CiA 402 homing mode 6).

    Attributes:
        method: 0x6098.
        search_speed_mm_deg_s: 0x6099:01, mm/s or deg/s.
        latch_speed_mm_deg_s: 0x6099:02, mm/s or deg/s.
        acceleration_mm_deg_s2: 0x609A, mm/s² or deg/s².
        offset_mm_deg: 0x607C home offset, mm or deg.
        timeout_s: host-side limit for the whole homing of this joint.
    """

    method: HomingMethod
    search_speed_mm_deg_s: float
    latch_speed_mm_deg_s: float
    acceleration_mm_deg_s2: float
    offset_mm_deg: float
    timeout_s: float

    @classmethod
    def from_section(cls, js: Section) -> HomingSpec:
        """One joint's mapping of ``homing.joints`` (keys ``method``, ``search_speed`` ...).

        Raises:
            ConfigError: unknown method or key, a value out of bounds (file:line:key).
        """
        method_code = js.raw("method")
        try:
            method = HomingMethod(method_code)
        except ValueError:
            raise js.error("method", f"unsupported homing method {method_code!r}; use one of "
                           f"{', '.join(str(m.value) for m in HomingMethod)}") from None
        spec = cls(
            method=method,
            search_speed_mm_deg_s=js.float("search_speed", above=0.0, maxval=20.0),
            latch_speed_mm_deg_s=js.float("latch_speed", above=0.0, maxval=20.0),
            acceleration_mm_deg_s2=js.float("acceleration", above=0.0, maxval=11.0),
            offset_mm_deg=js.float("offset", minval=-100.0, maxval=100.0),
            timeout_s=js.float("timeout_s", above=0.0, maxval=600.0),
        )
        js.finish()
        return spec


@dataclass(frozen=True)
class AxesSettings:
    """The eight drives' settings, J1..J8 order in every per-joint tuple.

    Attributes:
        node_ids: CANopen node id of each joint.
        strokes_mm_deg: half-stroke of each joint (0x607D = ±stroke around the zero pose).
        homing: how each joint homes.
        hold_after_stop: per joint, stay in QUICK STOP ACTIVE (holding) after a stop.
        following_error_mm_deg: 0x6065 following error window of each joint.
        stream_period_s: interpolation period 0x60C2 (also the TPDO1 event timer).
        lookahead_s: how far ahead setpoints are sent (sizes the buffer 0x60C4:02).
        drive_heartbeat_period_s: 0x1017 of every drive.
        host_heartbeat_period_s: how often the host sends its heartbeat.
        host_heartbeat_timeout_s: 0x1016:01 of every drive.
        heartbeat_timeout_s: a drive heartbeat older than this (bus time) is a loss.
        connect_timeout_s: wait for all heartbeats.
        state_timeout_s: wait for a CiA 402 or NMT transition.
    """

    node_ids: tuple[int, ...]
    strokes_mm_deg: tuple[float, ...]
    homing: tuple[HomingSpec, ...]
    hold_after_stop: tuple[bool, ...]
    following_error_mm_deg: tuple[float, ...]
    stream_period_s: float
    lookahead_s: float
    drive_heartbeat_period_s: float
    host_heartbeat_period_s: float
    host_heartbeat_timeout_s: float
    heartbeat_timeout_s: float
    connect_timeout_s: float
    state_timeout_s: float

    @property
    def stream_period_us(self) -> int:
        return round(self.stream_period_s * 1e6)

    @property
    def buffer_slots(self) -> int:
        """The interpolation buffer size written to every drive (0x60C4:02)."""
        return max(DEFAULT_BUFFER_SIZE, 2 * slots_for(self.lookahead_s, self.stream_period_us))
