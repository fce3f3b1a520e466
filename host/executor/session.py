"""A session: the bus (or the embedded virtual axes), the link, the drives, the machine state,
the safety monitors and the recording, opened and closed together.

Every CLI verb that touches the drives runs inside one :class:`Session`. Closing always stops
the host heartbeat, closes the recording and shuts the bus down, also after an E-STOP, a
fault or Ctrl-C.
"""

from __future__ import annotations

import logging
import time

import can
from dockctl.host.configuration.files import find_config
from dockctl.host.devices.axes import Axes
from dockctl.host.devices.latch import estop_latches, latch_line, stop_watching_host
from dockctl.host.devices.state import Machine, MachineEvent, MachineState, StateChange
from dockctl.host.errors import BusError, MotionAborted
from dockctl.host.executor.config import VIRTUAL_DRIVES_CONFIG, MachineConfig
from dockctl.host.executor.hold import HoldVerdict
from dockctl.host.executor.integrity import BusIntegrity
from dockctl.host.executor.monitor import FeedbackMonitor, MonitorLimits, Watchdog
from dockctl.host.executor.reset import DriveReset, reset_drives
from dockctl.host.executor.safety import Safety
from dockctl.host.executor.stop_reaction import estop_reaction
from dockctl.host.executor.stop_verify import brake_warnings, stop_error
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.recording import Direction, EventKind, NullRecorder
from dockctl.host.transport.bus import BusConfig, load_embedded_backend, open_bus
from dockctl.host.transport.link import CanLink
from dockctl.protocol.cia402 import Command, OpMode, State

logger = logging.getLogger(__name__)


def monitor_limits(cfg: MachineConfig) -> MonitorLimits:
    """The monitors' thresholds from the machine configuration."""
    return MonitorLimits(
        following_error_mm_deg=tuple(cfg.monitors.following_error_mm_deg),
        rigid_tolerance_mm=cfg.monitors.rigid_tolerance_mm,
        heartbeat_timeout_s=cfg.heartbeat_timeout_s,
        feedback_timeout_s=cfg.monitors.feedback_timeout_s,
        receive_backlog_limit_s=cfg.monitors.receive_backlog_limit_s,
        stream_margin_min_s=cfg.monitors.stream_margin_min_s,
    )


class Session:
    """Everything one command needs to talk to the drives.

    Args:
        bus: where the drives are (``BusConfig(None)`` = embedded virtual axes).
        cfg: machine configuration.
        mech: mechanism.
        recorder: an open recording (or None: nothing recorded).
        backend_config: drive configuration file for the embedded backend.
    """

    def __init__(self, bus: BusConfig, cfg: MachineConfig, mech: Mechanism, recorder=None,
                 backend_config: str | None = None) -> None:
        self.bus_config = bus
        self.cfg = cfg
        self.mech = mech
        self.recorder = recorder if recorder is not None else NullRecorder()
        self.backend = None
        if bus.embedded:
            backend_cls = load_embedded_backend()
            drives = find_config(VIRTUAL_DRIVES_CONFIG, backend_config, option="--drive-config")
            self.backend = backend_cls(drives.path)
            kwargs = self.backend.start()
            try:
                raw_bus = can.Bus(**kwargs)
            except (can.CanError, OSError) as err:
                self.backend.stop()
                raise BusError(f"cannot open the embedded bus: {err}") from err
        else:
            raw_bus = open_bus(bus)
        self.link = CanLink(raw_bus)
        if recorder is not None:
            self.link.add_tap(self._record_frame)
        self.machine = Machine(on_change=self._record_state)
        self.safety = Safety(self.link, self.machine, self.recorder)
        self.limits = monitor_limits(cfg)
        self.monitor = FeedbackMonitor(self.limits, mech, self.safety, self.recorder)
        settings = cfg.axes_settings([j.limit(0) for j in mech.joints])
        self.axes = Axes(self.link, settings, on_emcy=self.monitor.on_emcy,
                         on_feedback=self.monitor.on_feedback)
        self.monitor.previous_master_until_s = self._previous_master_until_s
        self.watchdog = Watchdog(self.link.clock, self.axes.drives, self.limits, self.safety)
        self.integrity = BusIntegrity(self.safety, cfg.node_ids, cfg.stream.period_s,
                                      self.recorder)
        self.link.add_tap(self.integrity)
        self.estop_latency_s: float | None = None
        #: what held each joint after the last stop, from its feedback (empty before one)
        self.stop_verdicts: list[HoldVerdict] = []
        #: where a line no operator may miss goes (the CLI prints it on stderr)
        self.alarm = lambda text: logger.error("%s", text)
        self._enabled_here = False

    def _previous_master_until_s(self) -> float | None:
        """Frame time until which a drive's "host heartbeat lost" is the previous command's
        (None before this host's heartbeat starts)."""
        started = self.axes.host_heartbeat_started_s
        return None if started is None else started + self.cfg.timeouts.host_heartbeat_timeout_s

    # ---- recording taps ---------------------------------------------------------------------
    def _record_frame(self, msg: can.Message, direction: str) -> None:
        self.recorder.can_frame(msg, Direction.TX if direction == "tx" else Direction.RX)

    def _record_state(self, change: StateChange) -> None:
        self.recorder.event(EventKind.STATE, change.reason, state=change.new)

    # ---- lifecycle --------------------------------------------------------------------------
    def connect(self, check_latch: bool = True) -> None:
        """Heartbeats, identity, e-stop latch, configuration, NMT start: CONNECTED.

        Raises:
            MotionAborted: a drive keeps an e-stop that ``dockctl reset`` has not cleared
                (when and why, from 0x2060), unless ``check_latch`` is false (``estop``).
        """
        self.axes.connect()
        self.integrity.arm()  # no other master was heard: from now on a second one is a fault
        if check_latch:
            self.refuse_if_latched()
        self.axes.configure()
        self.axes.read_brakes()
        for line in brake_warnings(self.axes, self.cfg):
            self.recorder.event(EventKind.WARNING, line)
            self.alarm(line)
        self.axes.start()
        self.machine.handle(MachineEvent.CONNECT, "all eight drives answered")

    def refuse_if_latched(self) -> None:
        """Raise if any drive keeps an e-stop (0x2060, docs/protocol.md §11): nothing moves
        after an e-stop until ``dockctl reset``, whichever process or host tripped it.

        Raises:
            MotionAborted: one line naming when (UTC, by the drives' clocks) and why.
        """
        line = latch_line(estop_latches(self.axes))
        if line is not None:
            raise MotionAborted(f"refused: {line}; run dockctl reset")

    def listen(self) -> None:
        """Host heartbeat on, every drive's heartbeat seen: enough for SDO, nothing commanded."""
        self.axes.start_host_heartbeat()
        self.axes.wait_heartbeats()

    def enable(self, mode: OpMode = OpMode.PROFILE_POSITION) -> None:
        """CiA 402 OPERATION ENABLED on all drives: the machine is ENABLED (or HOMED)."""
        self.axes.enable(mode)
        self._enabled_here = True
        self.machine.handle(MachineEvent.ENABLE, "operation enabled")
        if self.machine.position_lost is not None:
            self.recorder.event(EventKind.WARNING, f"un-homed: {self.machine.position_lost}")
        self.machine.confirm_homed(all(d.homed for d in self.axes.drives), "drives report homed")

    def close(self) -> None:
        """Release the drives, stop the heartbeat, shut the bus (and embedded drives) down.

        A finished command leaves no drive enabled with nobody watching it: before the host
        heartbeat stops, the drives are disabled (controlword 0, transition 9/10/12), except
        the joints with ``hold_after_stop`` (the lifts, which the segment's weight would
        back-drive): those are put in QUICK STOP ACTIVE (transition 11; 0x605A = 6), where
        they keep holding until the next command enables them again (transition 16). A drive
        that then reports the lost host heartbeat stays there too. Idempotent.
        """
        try:
            # Only the session that enabled the drives releases them: a `dockctl status` on a
            # shared bus must leave another process's dock alone.
            if self._enabled_here and self.safety.tripped is None and \
                    not self.bus_config.embedded:
                for j, d in enumerate(self.axes.drives):
                    if d.state not in (State.OPERATION_ENABLED, State.SWITCHED_ON,
                                       State.READY_TO_SWITCH_ON):
                        continue
                    hold = self.cfg.stop.hold_after_stop[j] and d.state is State.OPERATION_ENABLED
                    command = Command.QUICK_STOP if hold else Command.DISABLE_VOLTAGE
                    try:
                        d.send_control(command.value, d.op_mode or OpMode.NO_MODE)
                    except BusError as err:
                        logger.warning("release on close: %s", err)
                time.sleep(0.02)
            self._leave_in_order()
            self.axes.close()
        finally:
            try:
                self.link.close()
            finally:
                if self.backend is not None:
                    self.backend.stop()
                    self.backend = None

    def _leave_in_order(self) -> None:
        """The orderly end of a command that produced the host heartbeat: 0x1016:01 = 0 on
        the drives (docs/protocol.md §3), so the stop of this heartbeat is no HOST_HEARTBEAT_LOST
        on the drives it leaves holding; a host that dies never gets here, and the drives catch
        it. The next command writes 0x1016:01 again at connect."""
        if self.bus_config.embedded or self.axes.host_heartbeat_started_s is None \
                or not self.axes.nodes:
            return
        try:
            failed = stop_watching_host(self.axes)
        except BusError as err:
            logger.warning("orderly end: %s", err)
            return
        if failed:
            logger.warning("orderly end: 0x1016:01 not cleared on %s", ", ".join(failed))

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- e-stop (stop_reaction.py) --------------------------------------------------------
    def estop_reaction(self) -> float:
        """After a trip: wait for every drive's report, then verify what holds each joint
        (:func:`~dockctl.host.executor.stop_reaction.estop_reaction`); the latency in s."""
        return estop_reaction(self)

    def stop_message(self, text: str) -> MotionAborted:
        """``text`` with what held each joint after the stop (the CLI's last line)."""
        return stop_error(text, self.stop_verdicts)

    def reset(self) -> list[DriveReset]:
        """Leave E-STOP (docs/protocol.md §11, ``host/executor/reset.py``): one master, each
        drive commanded only after its own report, lifts never through a power-off, faults
        reset, the e-stop latch cleared; returns what each drive reported at the end.

        Raises:
            BusError: another host on the bus, or a drive not heard or not reset (named).
        """
        result = reset_drives(self.axes, tuple(self.cfg.stop.hold_after_stop))
        if self.machine.state is MachineState.DISCONNECTED:  # a fresh process: dockctl reset
            self.machine.handle(MachineEvent.CONNECT, "reset")
        for d in self.axes.drives:
            d.estop_ack_s = None
        self.safety.clear()
        self.machine.reset()
        return result
