"""Connect-time configuration of a drive: written by SDO, every value read back.

The host does not trust what a drive powered up with (docs/protocol.md §4, §12): it checks the
identity (vendor, product code, revision of the joint's product), writes the joint's scaling
(0x608F / 0x6091 / 0x6092: a rotary table at the wrong scaling would turn 2.5x too far), the
software position limits 0x607D = the joint's stroke, the quick-stop option 0x605A (6 = ramp
and stay in QUICK STOP ACTIVE, holding, for the lifts), the heartbeat times, the interpolation
period, buffer and monitors, and reads each one back. A mismatch is one line naming the drive,
the object, what was expected and what was found (exit 4), before anything is enabled.

Values a drive already holds are not written again: the scaling objects may only be written
while the power stage is off, and a lift holding after an e-stop must stay energised.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from importlib import resources

import canopen
from dockctl.host.devices.drive import RemoteDrive
from dockctl.host.devices.settings import AxesSettings
from dockctl.host.errors import BusError
from dockctl.protocol import objects as od
from dockctl.protocol.cobid import HOST_NODE_ID
from dockctl.protocol.errors import EncodeError
from dockctl.protocol.joints import JOINTS, Joint
from dockctl.protocol.timing import DEFAULT_SYNC_CYCLE_US, InterpolationPeriod, period_writes

logger = logging.getLogger(__name__)

EDS_PATH = str(resources.files("dockctl.protocol") / "kyct_drive.eds")
SDO_TIMEOUT_S = 1.0
SDO_RETRIES = 3


@dataclass(frozen=True)
class Setting:
    """One object the host writes (or only checks) at connect.

    Attributes:
        index, subindex: the object.
        value: the raw integer the drive must hold.
        what: its name in messages.
        check_only: read and compare, never write (identity).
    """

    index: int
    subindex: int
    value: int
    what: str
    check_only: bool = False

    @property
    def address(self) -> str:
        return f"0x{self.index:04X}:{self.subindex:02X}"


class SdoAccess:
    """Reads and writes of one drive with messages that say what happened.

    Args:
        joint: the joint (its name and node id appear in every message).
        node: python-canopen's RemoteNode of the drive.
        timeout_s: the SDO response time limit.
    """

    def __init__(self, joint: Joint, node: canopen.RemoteNode, node_id: int,
                 timeout_s: float) -> None:
        self.joint, self.node, self.node_id, self.timeout_s = joint, node, node_id, timeout_s

    def _error(self, what: str, address: str, err: Exception, started: float) -> BusError:
        name = f"{self.joint.name} (node {self.node_id})"
        text = str(err)
        if "instead" in text:  # python-canopen took a late answer for the wrong request
            return BusError(f"{name} answered {address} late (after "
                            f"{time.monotonic() - started:.1f} s, the limit is "
                            f"{self.timeout_s:g} s): {what}")
        if isinstance(err, canopen.SdoCommunicationError):
            return BusError(f"{name} did not answer {address} within {self.timeout_s:g} s "
                            f"({what})")
        return BusError(f"{name} refused {address} ({what}): {text}")

    def _variable(self, setting: Setting) -> canopen.sdo.Variable:
        var = self.node.sdo[setting.index]
        return var if isinstance(var, canopen.sdo.Variable) else var[setting.subindex]

    def write(self, setting: Setting) -> None:
        started = time.monotonic()
        var = self._variable(setting)
        try:
            var.raw = setting.value
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            raise self._error(f"write {setting.what} = {setting.value}", setting.address, err,
                              started) from err

    def value(self, setting: Setting) -> int:
        """The value the drive holds now (signed or not as the object dictionary says)."""
        started = time.monotonic()
        var = self._variable(setting)
        try:
            return int(var.raw)
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            raise self._error(f"read {setting.what}", setting.address, err, started) from err


def apply(access: SdoAccess, settings: list[Setting]) -> list[str]:
    """Check, write where different and read back every setting; returns what was written.

    Raises:
        BusError: a refused write, no answer, or a value that does not read back.
    """
    written = []
    for s in settings:
        found = access.value(s)
        if found == s.value:
            continue
        name = f"{access.joint.name} (node {access.node_id})"
        if s.check_only:
            raise BusError(f"{name}: {s.address} {s.what} is {found}, expected {s.value} "
                           f"({access.joint.product})")
        access.write(s)
        back = access.value(s)
        if back != s.value:
            raise BusError(f"{name}: {s.address} {s.what} reads back {back} after writing "
                           f"{s.value}")
        written.append(s.address)
    return written


def set_interpolation_period(access: SdoAccess, period_us: int) -> list[str]:
    """0x60C2 to ``period_us``, one sub-index at a time in an order that keeps every
    intermediate period supported (docs/protocol.md §4), each read back.

    Raises:
        BusError: the drive's encoding cannot reach the period, a refused write, no answer.
    """
    units_s = Setting(od.INTERPOLATION_TIME_PERIOD, od.INTERPOLATION_TIME_UNITS, 0,
                      "interpolation period units")
    index_s = Setting(od.INTERPOLATION_TIME_PERIOD, od.INTERPOLATION_TIME_INDEX, 0,
                      "interpolation period index")
    units, index = access.value(units_s), access.value(index_s)
    name = f"{access.joint.name} (node {access.node_id})"
    try:
        writes = period_writes(units, index, period_us)
    except EncodeError as err:
        raise BusError(f"{name}: {err}") from err
    written = []
    for sub, value in writes:
        s = units_s if sub == od.INTERPOLATION_TIME_UNITS else index_s
        s = Setting(s.index, s.subindex, value, s.what)
        access.write(s)
        if access.value(s) != value:
            raise BusError(f"{name}: {s.address} {s.what} does not read back {value}")
        written.append(s.address)
    units, index = access.value(units_s), access.value(index_s)
    if InterpolationPeriod(units, index).period_us != period_us:
        raise BusError(f"{name}: 0x60C2 reads {units} x 10^{index} s, expected {period_us} µs")
    return written


def sdo_error(drive: RemoteDrive, what: str, err: Exception) -> BusError:
    """One line naming the drive and the SDO access that failed."""
    return BusError(f"{drive.joint} (node {drive.node_id}): SDO {what} failed: {err}")


class SdoConfiguration:
    """The SDO clients of the eight drives, their identity check and connect-time settings.

    Mixed into :class:`dockctl.host.devices.axes.Axes`.
    """

    link: canopen.Network
    settings: AxesSettings
    drives: list[RemoteDrive]
    nodes: list[canopen.RemoteNode]

    def attach_nodes(self) -> None:
        """Create the SDO clients (python-canopen RemoteNodes from the EDS) once."""
        if self.nodes:
            return
        for d in self.drives:
            node = self.link.add_node(d.node_id, EDS_PATH) if d.node_id not in self.link \
                else self.link[d.node_id]
            # python-canopen's 0.3 s / 1 retry is tight for a loaded host on udp_multicast
            node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT_S
            node.sdo.MAX_RETRIES = SDO_RETRIES
            self.nodes.append(node)

    def check_identity(self) -> None:
        """Every drive a KYCT CiA 402 drive (0x1018:01 vendor, 0x1000 device type).

        Raises:
            BusError: a drive did not answer, or is not a KYCT drive.
        """
        for d, node in zip(self.drives, self.nodes, strict=True):
            try:
                vendor = node.sdo[od.IDENTITY][od.IDENTITY_VENDOR_ID].raw
                device_type = node.sdo[od.DEVICE_TYPE].raw
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
                raise sdo_error(d, "identity read", err) from err
            if vendor != od.KYCT_VENDOR_ID or device_type != od.DEVICE_TYPE_CIA402_STEPPER:
                raise BusError(f"{d.joint} (node {d.node_id}) is not a KYCT CiA 402 drive "
                               f"(vendor 0x{vendor:08X}, device type 0x{device_type:08X})")

    def drive_settings(self, j: int) -> list[Setting]:
        """What joint ``j``'s drive must hold before it is enabled (docs/protocol.md §12)."""
        joint, d, st = JOINTS[j], self.drives[j], self.settings
        ident = joint.identity
        stroke = d.scaling.to_counts(st.strokes_mm_deg[j])
        out = [
            Setting(od.IDENTITY, od.IDENTITY_VENDOR_ID, ident.vendor_id, "vendor id", True),
            Setting(od.IDENTITY, od.IDENTITY_PRODUCT_CODE, ident.product_code, "product code",
                    True),
            Setting(od.IDENTITY, od.IDENTITY_REVISION, ident.revision, "revision", True),
        ]
        out += [Setting(index, sub, value, "scaling")
                for (index, sub), value in joint.scaling.objects().items()]
        out += [
            Setting(od.SOFTWARE_POSITION_LIMIT, od.SOFTWARE_POSITION_LIMIT_MIN, -stroke,
                    "software position limit (min)"),
            Setting(od.SOFTWARE_POSITION_LIMIT, od.SOFTWARE_POSITION_LIMIT_MAX, stroke,
                    "software position limit (max)"),
            # 6: ramp, then stay in QUICK STOP ACTIVE, energised. Every drive holds after a
            # stop; the host itself releases the joints without hold_after_stop once it has
            # seen them stand still. A drive that lost its host keeps holding.
            Setting(od.QUICK_STOP_OPTION_CODE, 0, 6, "quick stop option code"),
            Setting(od.PRODUCER_HEARTBEAT_TIME, 0, round(st.drive_heartbeat_period_s * 1000),
                    "producer heartbeat time"),
            Setting(od.CONSUMER_HEARTBEAT_TIME, 1,
                    HOST_NODE_ID << 16 | round(st.host_heartbeat_timeout_s * 1000),
                    "consumer heartbeat time (host)"),
            Setting(od.FOLLOWING_ERROR_WINDOW, 0,
                    d.scaling.to_counts(st.following_error_mm_deg[j]), "following error window"),
            # docs/protocol.md §9, host rule 1: buffer >= lookahead + margin, TPDO1 each
            # period, SYNC cycle.
            Setting(od.INTERPOLATION_DATA_CONFIGURATION, od.IP_BUFFER_ACTUAL_SIZE,
                    st.buffer_slots, "interpolation buffer size"),
            Setting(od.TPDO_COMM_BASE, od.PDO_COMM_EVENT_TIMER,
                    max(1, round(st.stream_period_s * 1000)), "TPDO1 event timer"),
            Setting(od.COMMUNICATION_CYCLE_PERIOD, 0, DEFAULT_SYNC_CYCLE_US, "SYNC cycle"),
        ]
        return out

    def configure(self) -> None:
        """Check identity, write and read back every setting of every drive (before enable).

        Raises:
            BusError: naming the drive, the object, the expected and the found value.
        """
        for j, (d, node) in enumerate(zip(self.drives, self.nodes, strict=True)):
            access = SdoAccess(JOINTS[j], node, d.node_id, SDO_TIMEOUT_S)
            written = apply(access, self.drive_settings(j))
            written += set_interpolation_period(access, self.settings.stream_period_us)
            logger.debug("%s configured: %s", d.joint, ", ".join(written) or "as it was")

    def read_brakes(self) -> None:
        """Read every drive's holding brake (0x2050:01 fitted, :02 engage time) by SDO.

        A drive without the object (SDO abort) has no brake the host can count on.

        Raises:
            BusError: a drive did not answer.
        """
        for d, node in zip(self.drives, self.nodes, strict=True):
            try:
                brake = node.sdo[od.HOLDING_BRAKE]
                d.brake_fitted = bool(brake[od.HB_FITTED].raw)
                d.brake_engage_s = int(brake[od.HB_ENGAGE_TIME_MS].raw) / 1000.0
            except canopen.SdoAbortedError:
                d.brake_fitted, d.brake_engage_s = False, 0.0
            except canopen.SdoCommunicationError as err:
                raise sdo_error(d, "holding brake read (0x2050)", err) from err
