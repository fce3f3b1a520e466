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

import time
from dataclasses import dataclass

import canopen
from dockctl.host.errors import BusError
from dockctl.protocol import objects as od
from dockctl.protocol.errors import EncodeError
from dockctl.protocol.joints import Joint
from dockctl.protocol.timing import InterpolationPeriod, period_writes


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

    def write(self, setting: Setting) -> None:
        started = time.monotonic()
        var = self.node.sdo[setting.index]
        if not isinstance(var, canopen.sdo.Variable):
            var = var[setting.subindex]
        try:
            var.raw = setting.value
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            raise self._error(f"write {setting.what} = {setting.value}", setting.address, err,
                              started) from err

    def value(self, setting: Setting) -> int:
        """The value the drive holds now (signed or not as the object dictionary says)."""
        started = time.monotonic()
        var = self.node.sdo[setting.index]
        if not isinstance(var, canopen.sdo.Variable):
            var = var[setting.subindex]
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
