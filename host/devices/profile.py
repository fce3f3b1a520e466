"""Profile-position moves (CiA 402 mode 1) of some joints, started together.

Mixed into :class:`dockctl.host.devices.axes.Axes` (which brings :meth:`set_mode`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import canopen
from dockctl.host.devices.drive import RemoteDrive
from dockctl.host.devices.settings import AxesSettings
from dockctl.host.errors import MotionAborted
from dockctl.protocol.cia402 import (
    CW_NEW_SETPOINT,
    SW_SETPOINT_ACKNOWLEDGE,
    SW_TARGET_REACHED,
    Command,
    OpMode,
    State,
)
from dockctl.protocol.emcy import describe_emcy


class ProfileMoves:
    """A profile move of some joints to targets, watched in feedback until reached."""

    link: canopen.Network
    settings: AxesSettings
    drives: list[RemoteDrive]
    nodes: list[canopen.RemoteNode]

    def profile_move(self, targets: dict[int, float], velocities: dict[int, float],
                     abort: threading.Event, timeout_s: float,
                     check: Callable[[], None] | None = None) -> None:
        """Profile-position (mode 1) move of some joints, started together.

        Args:
            targets: joint index -> position, mm/deg.
            velocities: joint index -> profile velocity, mm/s or deg/s (> 0).

        Raises:
            MotionAborted: a fault, ``abort``, or not reached in ``timeout_s``.
        """
        drives = [self.drives[j] for j in targets]
        self.set_mode(OpMode.PROFILE_POSITION, drives)
        for j in targets:
            self.drives[j].send_target(targets[j], velocities[j])
        for d in drives:
            d.send_control(Command.ENABLE_OPERATION.value | CW_NEW_SETPOINT,
                           OpMode.PROFILE_POSITION)
        for d in drives:
            d.wait_for(lambda x: bool((x.statusword or 0) & SW_SETPOINT_ACKNOWLEDGE)
                       or x.state is State.FAULT, self.settings.state_timeout_s,
                       "set-point acknowledge")
        for d in drives:
            d.send_control(Command.ENABLE_OPERATION.value, OpMode.PROFILE_POSITION)
        deadline = time.monotonic() + timeout_s
        time.sleep(2 * self.settings.stream_period_s)
        while True:
            if check is not None:
                check()  # monitors (heartbeat loss, trips) and /scene while moving
            if abort.is_set():
                raise MotionAborted("move aborted")
            faulted = [d for d in drives if d.state is not State.OPERATION_ENABLED]
            if faulted:
                d = faulted[0]
                raise MotionAborted(f"{d.joint} left OPERATION ENABLED during move "
                                    f"({d.state.value if d.state else '?'}, "
                                    f"{describe_emcy(d.error_code)})")
            if all((d.statusword or 0) & SW_TARGET_REACHED and d.position is not None
                   and abs(d.position - targets[j]) < 0.05 for j, d in zip(targets, drives)):
                return
            if time.monotonic() > deadline:
                raise MotionAborted(f"profile move not finished within {timeout_s:g} s")
            time.sleep(0.005)
