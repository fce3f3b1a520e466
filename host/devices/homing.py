"""Homing of the joints of one group together (CiA 402 homing mode 6, docs/protocol.md §10).

The homing parameters are written by SDO, the start is a rising controlword bit 4, and a drive's
result is read only from feedback sent after the start. Mixed into
:class:`dockctl.host.devices.axes.Axes` (which brings :meth:`set_mode`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

import canopen
from dockctl.host.devices.configure import sdo_error
from dockctl.host.devices.drive import RemoteDrive
from dockctl.host.devices.settings import AxesSettings, HomingSpec
from dockctl.host.errors import MotionAborted
from dockctl.host.transport.bus_clock import wall_time_s
from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import (
    CW_NEW_SETPOINT,
    SW_HOMING_ATTAINED,
    SW_HOMING_ERROR,
    SW_TARGET_REACHED,
    Command,
    OpMode,
    State,
)
from dockctl.protocol.emcy import EmcyCode, HomingFailure, describe_emcy


class Homing:
    """Homing parameters by SDO and the homing of one group, watched in feedback."""

    link: canopen.Network
    settings: AxesSettings
    drives: list[RemoteDrive]
    nodes: list[canopen.RemoteNode]

    def limit_switches(self, j: int) -> tuple[str, ...]:
        """The limit switches joint ``j``'s drive reports active in 0x60FD (read by SDO):
        ``("negative",)``, ``("positive",)``, both, or none.

        Raises:
            BusError: the drive did not answer or refused the read.
        """
        try:
            bits = int(self.nodes[j].sdo[od.DIGITAL_INPUTS].raw)
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            raise sdo_error(self.drives[j], "digital inputs (0x60FD) read", err) from err
        return tuple(side for side, bit in (("negative", od.DI_NEGATIVE_LIMIT_SWITCH),
                                            ("positive", od.DI_POSITIVE_LIMIT_SWITCH))
                     if bits & bit)

    def write_homing(self, j: int, spec: HomingSpec) -> None:
        """0x6098, 0x6099, 0x609A, 0x607C of joint ``j`` by SDO (BaseNode402 never does)."""
        d, node = self.drives[j], self.nodes[j]
        s = d.scaling
        try:
            node.sdo[od.HOMING_METHOD].raw = spec.method.value
            node.sdo[od.HOMING_SPEEDS][od.HOMING_SPEED_SEARCH_SWITCH].raw = \
                s.velocity_to_counts(spec.search_speed_mm_deg_s)
            node.sdo[od.HOMING_SPEEDS][od.HOMING_SPEED_SEARCH_ZERO].raw = \
                s.velocity_to_counts(spec.latch_speed_mm_deg_s)
            node.sdo[od.HOMING_ACCELERATION].raw = s.velocity_to_counts(spec.acceleration_mm_deg_s2)
            node.sdo[od.HOME_OFFSET].raw = s.to_counts(spec.offset_mm_deg)
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            raise sdo_error(d, "homing parameters", err) from err

    def home_group(self, joints: Sequence[int], abort: threading.Event,
                   check: Callable[[], None] | None = None) -> None:
        """Home the joints of one group together (CiA 402 homing mode 6).

        Raises:
            MotionAborted: a joint reported a homing error or timed out (named), or ``abort``.
        """
        drives = [self.drives[j] for j in joints]
        for j in joints:
            self.write_homing(j, self.settings.homing[j])
        self.set_mode(OpMode.HOMING, drives)
        started_s = wall_time_s()
        for d in drives:
            d.send_control(Command.ENABLE_OPERATION.value | CW_NEW_SETPOINT, OpMode.HOMING)
        self._wait_homing_started(drives, started_s, check)
        timeout = max(self.settings.homing[j].timeout_s for j in joints)
        deadline = time.monotonic() + timeout
        done: set[str] = set()
        try:
            while len(done) < len(drives):
                if check is not None:
                    check()  # monitors (heartbeat loss, trips) while homing
                if abort.is_set():
                    raise MotionAborted("homing aborted")
                for d in drives:
                    sw = d.statusword or 0
                    if d.joint in done:
                        continue
                    if sw & SW_HOMING_ERROR or d.state is State.FAULT:
                        raise MotionAborted(f"homing {d.joint} failed: {self._homing_reason(d)}")
                    if sw & SW_HOMING_ATTAINED and sw & SW_TARGET_REACHED:
                        done.add(d.joint)
                if time.monotonic() > deadline:
                    left = [d.joint for d in drives if d.joint not in done]
                    raise MotionAborted(f"homing {', '.join(left)} failed: not done within "
                                        f"{timeout:g} s")
                time.sleep(0.005)
        finally:
            for d in drives:
                d.send_control(Command.ENABLE_OPERATION.value, OpMode.HOMING)

    def _wait_homing_started(self, drives: Sequence[RemoteDrive], started_s: float,
                             check: Callable[[], None] | None = None) -> None:
        """Wait until each drive shows, in a frame sent after the start, that this homing runs.

        A drive that was homed before still reports "homing attained" (bit 12) and "target
        reached" (bit 10) until it has processed the rising bit 4; acting on those bits would
        read the previous homing's result (docs/protocol.md §10). The monitors run meanwhile
        (``check``): a drive set that dies here is a heartbeat loss, not a late acknowledgement.

        Raises:
            MotionAborted: a drive did not acknowledge within the state timeout.
        """
        def started(x: RemoteDrive) -> bool:
            fb = x.feedback
            if fb is None or fb.frame_s <= started_s:
                return False
            return not fb.statusword & SW_HOMING_ATTAINED or bool(fb.statusword & SW_HOMING_ERROR)
        deadline = time.monotonic() + self.settings.state_timeout_s
        while True:
            if check is not None:
                check()
            waiting = [d for d in drives if not started(d)]
            if not waiting:
                return
            if time.monotonic() > deadline:
                d = waiting[0]
                raise MotionAborted(f"homing {d.joint} failed: {d.joint} (node {d.node_id}): no "
                                    f"homing start acknowledged within "
                                    f"{self.settings.state_timeout_s:g} s")
            time.sleep(0.005)

    @staticmethod
    def _homing_reason(d: RemoteDrive) -> str:
        e = d.last_emcy
        if e is None:
            return "homing error reported (statusword bit 13)"
        if e.code is EmcyCode.HOMING_FAILED:
            try:
                return HomingFailure(e.detail).name.lower().replace("_", " ")
            except ValueError:
                return f"homing error, detail {e.detail}"
        return describe_emcy(e.code).replace("(0x", "(EMCY 0x", 1)
