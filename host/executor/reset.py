"""``dockctl reset``: leave E-STOP without letting a lift lose its torque (docs/protocol.md §11).

The procedure commands no drive before it has heard that drive's own report:

1. one master per bus: listen first, refuse (exit 4) when another host is heard, then the
   heartbeats and the identity of all eight (:meth:`Axes.connect`), and every drive's
   configuration checked and written again where it differs (:meth:`Axes.configure`): a drive
   that rebooted (NMT reset node, a power cycle) has its defaults back, among them the quick
   stop option 2 (ramp, then power off), which would de-energise a lift right after step 3
   put it in QUICK STOP ACTIVE; the drives' watch of this host's heartbeat (0x1016:01) is
   switched on again with it;
2. NMT Start, then wait for each drive's TPDO2 stamped after it (the drive sends one at
   once on entering OPERATIONAL, and every 0x1801:05 ms);
3. per drive, from the state it reported: a joint with ``hold_after_stop`` (a lift under
   the segment) in QUICK STOP ACTIVE goes straight back to OPERATION ENABLED (transition 16),
   one that is de-energised (SWITCH ON DISABLED after a fault reset, ...) is enabled where it
   stands (2, 3, 4), and every lift then ends in QUICK STOP ACTIVE by controlword (11),
   holding; a drive in FAULT gets a fault reset (bit 7 rising, 15); the other joints end in
   SWITCH ON DISABLED (12 from QUICK STOP ACTIVE, 9 / 10 / 7 from the enabled states). The mode
   byte of every frame is the mode the drive reported, so no frame changes a mode;
4. each drive's final state is taken from its own report after the command, and a lift's
   from a report after that (still QUICK STOP ACTIVE, not only passing through it); each
   drive's active limit switches are read (0x60FD) and named; a drive whose heartbeat was
   lost meanwhile fails the reset; then the e-stop latch 0x2060 is cleared on every drive.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from dockctl.host.devices.axes import Axes
from dockctl.host.devices.drive import RemoteDrive
from dockctl.host.devices.latch import clear_estop_latches
from dockctl.host.errors import BusError
from dockctl.host.transport.bus_clock import wall_time_s
from dockctl.protocol.cia402 import Command, OpMode, State
from dockctl.protocol.emcy import describe_emcy
from dockctl.protocol.frames import NmtCommandSpecifier

logger = logging.getLogger(__name__)

_ENERGISED = (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE)
_DE_ENERGISED = (State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON, State.SWITCHED_ON)


@dataclass(frozen=True)
class DriveReset:
    """What reset did to one drive, as the drive reported it.

    Attributes:
        joint: J1..J8.
        found: the CiA 402 state reported after NMT Start (None: no report, not commanded).
        left: the state reported after the last command (None: no report).
        error: 0x603F reported with ``left`` (0 = no error).
        holding: the joint is to hold (``hold_after_stop``) and reported an energised state.
        limits: the limit switches the drive reported active (0x60FD), e.g. ``positive``.
    """

    joint: str
    found: State | None
    left: State | None
    error: int
    holding: bool
    limits: tuple[str, ...] = ()

    def to_json(self) -> dict:
        return {"joint": self.joint, "found": self.found.value if self.found else None,
                "left": self.left.value if self.left else None, "error_code": self.error,
                "holding": self.holding, "limit_switches": list(self.limits)}

    def line(self) -> str:
        if self.found is None:
            return f"{self.joint}: no state reported after NMT Start: not commanded"
        left = self.left.value if self.left else "no report"
        text = f"{self.joint}: {left}" + (", holding" if self.holding else "")
        if self.error:
            text += f", {describe_emcy(self.error)}"
        for side in self.limits:
            text += f", {side} limit switch active: move it off the switch first"
        return text + f" (found {self.found.value})"


def _reported_after(d: RemoteDrive, t_s: float) -> bool:
    return d.status_frame_s is not None and d.status_frame_s > t_s and d.state is not None


def _step(axes: Axes, drives: list[RemoteDrive], command: Command, want: State,
          failures: dict[str, str]) -> list[RemoteDrive]:
    """One controlword by RPDO1 to each of ``drives`` at once (each in the mode it reported:
    no frame changes a mode), then each one's report of ``want``; returns those that reported
    it, the others go to ``failures``. A pair of lifts moves through each step together."""
    sent = wall_time_s()
    for d in drives:
        d.send_control(command.value, d.op_mode or OpMode.NO_MODE)
    done = []
    for d in drives:
        try:
            d.wait_for(lambda x: _reported_after(x, sent) and x.state is want,
                       axes.settings.state_timeout_s, want.value)
            done.append(d)
            failures.pop(d.joint, None)
        except BusError as err:
            failures[d.joint] = str(err)
    return done


def _in(drives: list[RemoteDrive], state: State) -> list[RemoteDrive]:
    return [d for d in drives if d.state is state]


def _fault_reset(axes: Axes, drives: list[RemoteDrive], failures: dict[str, str]) -> None:
    """Transition 15 on the rising edge of bit 7. The last controlword a drive received may
    have had bit 7 set already (another process sent it): then bit 7 low (shutdown, no
    transition in FAULT) and high again."""
    done = _step(axes, drives, Command.FAULT_RESET, State.SWITCH_ON_DISABLED, failures)
    again = [d for d in drives if d not in done]
    for d in again:
        d.send_control(Command.SHUTDOWN.value, d.op_mode or OpMode.NO_MODE)
    _step(axes, again, Command.FAULT_RESET, State.SWITCH_ON_DISABLED, failures)


def _hold(axes: Axes, lifts: list[RemoteDrive], failures: dict[str, str]) -> None:
    """Every lift ends energised in QUICK STOP ACTIVE, holding (module docstring, step 3)."""
    # transition 16 from QUICK STOP ACTIVE: never through a power-off
    _step(axes, _in(lifts, State.QUICK_STOP_ACTIVE), Command.ENABLE_OPERATION,
          State.OPERATION_ENABLED, failures)
    # a lift that is not holding now: enabled where it stands (2, 3, 4)
    _step(axes, _in(lifts, State.SWITCH_ON_DISABLED), Command.SHUTDOWN,
          State.READY_TO_SWITCH_ON, failures)
    _step(axes, _in(lifts, State.READY_TO_SWITCH_ON), Command.SWITCH_ON, State.SWITCHED_ON,
          failures)
    _step(axes, _in(lifts, State.SWITCHED_ON), Command.ENABLE_OPERATION,
          State.OPERATION_ENABLED, failures)
    _step(axes, _in(lifts, State.OPERATION_ENABLED), Command.QUICK_STOP,
          State.QUICK_STOP_ACTIVE, failures)  # transition 11: holding


def _still_holding(axes: Axes, lifts: list[RemoteDrive], failures: dict[str, str]) -> None:
    """Each lift's next report after the hold step must still say QUICK STOP ACTIVE: a drive
    whose quick stop option powers off after the ramp passes through that state only."""
    since = wall_time_s()
    for d in lifts:
        try:
            d.wait_for(lambda x: _reported_after(x, since), axes.settings.state_timeout_s,
                       "a report after QUICK STOP ACTIVE")
        except BusError as err:
            failures[d.joint] = str(err)
            continue
        if d.state is not State.QUICK_STOP_ACTIVE:
            failures[d.joint] = (f"{d.joint} (node {d.node_id}): {d.state.value} after QUICK "
                                 "STOP ACTIVE: not holding")


def _limit_switches(axes: Axes, failures: dict[str, str]) -> list[tuple[str, ...]]:
    """Each drive's active limit switches (0x60FD). A reset stands still, so a drive reports
    no limit by EMCY; the reset still succeeds (a machine left latched could not be moved off
    the switch) and names the switch in the drive's line."""
    out: list[tuple[str, ...]] = []
    for j, d in enumerate(axes.drives):
        try:
            out.append(axes.limit_switches(j))
        except BusError as err:
            failures[d.joint] = str(err)
            out.append(())
    return out


def _still_heard(axes: Axes, failures: dict[str, str]) -> None:
    """A drive whose heartbeat stopped during the reset is not watched: it keeps its latch."""
    for d in axes.drives:
        if not axes.alive(d):
            failures[d.joint] = (f"{d.joint} (node {d.node_id}): no heartbeat since "
                                 "the reset began")


def reset_drives(axes: Axes, hold_after_stop: tuple[bool, ...]) -> list[DriveReset]:
    """The reset procedure (module docstring).

    Raises:
        BusError: another master, a drive not heard, or a drive that did not report the
            commanded state (named; the drives already handled keep their state).
    """
    axes.connect()
    axes.configure()  # 0x1016:01 too: a reset that dies half-way is caught like any host
    started = wall_time_s()
    axes.nmt(NmtCommandSpecifier.START)
    found: dict[str, State | None] = {}
    for d in axes.drives:
        try:
            d.wait_for(lambda x: _reported_after(x, started), axes.settings.state_timeout_s,
                       "TPDO2 after NMT Start")
            found[d.joint] = d.state
        except BusError as err:
            logger.error("reset: %s", err)
            found[d.joint] = None
    failures: dict[str, str] = {
        d.joint: f"{d.joint}: no state reported" for d in axes.drives if found[d.joint] is None}
    heard = [d for d in axes.drives if found[d.joint] is not None]
    _fault_reset(axes, _in(heard, State.FAULT), failures)
    ok = [d for d in heard if d.joint not in failures]
    lifts = [d for j, d in enumerate(axes.drives) if hold_after_stop[j] and d in ok]
    _hold(axes, lifts, failures)
    _still_holding(axes, [d for d in lifts if d.joint not in failures], failures)
    # 12 / 9 / 10 / 7 to SWITCH ON DISABLED; in SWITCH ON DISABLED the same word clears a
    # latched e-stop (0x603F) without a transition
    _step(axes, [d for j, d in enumerate(axes.drives) if not hold_after_stop[j] and d in ok],
          Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED, failures)
    limits = _limit_switches(axes, failures)
    _still_heard(axes, failures)
    out = [DriveReset(d.joint, found[d.joint], d.state if found[d.joint] else None,
                      int(getattr(d.error_code, "value", d.error_code)),
                      hold_after_stop[j] and d.state in _ENERGISED, limits[j])
           for j, d in enumerate(axes.drives)]
    if failures:
        raise ResetIncomplete(out, "; ".join(failures.values()))
    clear_estop_latches(axes)
    return out


class ResetIncomplete(BusError):
    """A drive could not be reset; ``drives`` says what each one reported."""

    def __init__(self, drives: list[DriveReset], why: str) -> None:
        super().__init__(f"reset incomplete ({why}); e-stop latch kept: "
                         + "; ".join(d.line() for d in drives))
        self.drives = drives
