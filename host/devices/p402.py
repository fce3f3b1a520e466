"""The CiA 402 state machine of the eight drives: enable, change mode, release after a stop.

Every transition is commanded by RPDO controlword and confirmed from the statusword in feedback
(docs/protocol.md §8); a release after an e-stop goes by SDO, which works in PRE-OPERATIONAL.
Mixed into :class:`dockctl.host.devices.axes.Axes`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import canopen
from dockctl.host.devices.drive import RemoteDrive
from dockctl.host.devices.settings import AxesSettings
from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import Command, OpMode, State

logger = logging.getLogger(__name__)


class StateMachine402:
    """CiA 402 state changes of all (or some) of the drives, each waited for in feedback."""

    link: canopen.Network
    settings: AxesSettings
    drives: list[RemoteDrive]
    nodes: list[canopen.RemoteNode]

    def _all(self, command: Command, mode: OpMode, want: State, drives=None) -> None:
        drives = self.drives if drives is None else drives
        for d in drives:
            d.send_control(command.value, mode)
        for d in drives:
            d.wait_for(lambda x: x.state is want, self.settings.state_timeout_s, want.value)

    def enable(self, mode: OpMode) -> None:
        """Bring all drives to OPERATION ENABLED in ``mode`` (CiA 402 transitions 15, 2, 3, 4).

        Raises:
            BusError: a drive did not reach a state in time.
        """
        for d in self.drives:
            if d.state in (State.FAULT, None) or d.statusword is None:
                d.send_control(0, mode)
                d.send_control(Command.FAULT_RESET.value, mode)  # transition 15 (rising edge)
        for d in self.drives:
            d.wait_for(lambda x: x.state is not None and x.state is not State.FAULT,
                       self.settings.state_timeout_s, "fault reset")
        stopped = [d for d in self.drives if d.state is State.QUICK_STOP_ACTIVE]
        held = [d for j, d in enumerate(self.drives)
                if d in stopped and self.settings.hold_after_stop[j]]
        if held:  # a lift holding the segment: straight back to enabled (16), never released
            self._all(Command.ENABLE_OPERATION, mode, State.OPERATION_ENABLED, held)
        released = [d for d in stopped if d not in held]
        if released:  # e.g. left by a heartbeat loss: transition 12 first (no SHUTDOWN there)
            self._all(Command.DISABLE_VOLTAGE, mode, State.SWITCH_ON_DISABLED, released)
        # Drives already enabled (a holding lift among them) are never shut down on the way:
        # transition 8 would switch their power stage off.
        rest = [d for d in self.drives if d.state is not State.OPERATION_ENABLED]
        if rest:
            self._all(Command.SHUTDOWN, mode, State.READY_TO_SWITCH_ON, rest)  # transition 2
            self._all(Command.SWITCH_ON, mode, State.SWITCHED_ON, rest)  # transition 3
            self._all(Command.ENABLE_OPERATION, mode, State.OPERATION_ENABLED, rest)  # 4
        self.set_mode(mode)

    def set_mode(self, mode: OpMode, drives: Sequence[RemoteDrive] | None = None) -> None:
        """Change mode of operation while enabled; waits for 0x6061 to follow."""
        drives = self.drives if drives is None else drives
        for d in drives:
            d.send_control(Command.ENABLE_OPERATION.value, mode)
        for d in drives:
            d.wait_for(lambda x: x.op_mode is mode, self.settings.state_timeout_s,
                       f"mode {mode.name}")

    def disable(self, hold: Sequence[bool] = ()) -> list[str]:
        """Controlword disable voltage by SDO to every live drive not held; returns those.

        Works in PRE-OPERATIONAL. ``hold[j]`` true keeps joint ``j`` in QUICK STOP ACTIVE
        (holding torque: a lift must not drop).
        """
        released = []
        for j, (d, node) in enumerate(zip(self.drives, self.nodes, strict=True)):
            if j < len(hold) and hold[j]:
                continue
            if not self.alive(d):
                logger.warning("%s: heartbeat lost, not disabled by SDO", d.joint)
                continue
            try:
                node.sdo[od.CONTROLWORD].raw = Command.DISABLE_VOLTAGE.value
                released.append(d.joint)
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
                logger.error("%s: disable after e-stop failed: %s", d.joint, err)
        return released
