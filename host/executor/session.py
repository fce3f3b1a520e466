"""A session: the bus (or the embedded virtual axes), the link, the drives, the machine state,
the safety monitors and the recording, opened and closed together.

Every CLI verb that touches the drives runs inside one :class:`Session`. Closing always stops
the host heartbeat, closes the recording and shuts the bus down, also after an E-STOP, a
fault or Ctrl-C.
"""

from __future__ import annotations

import logging
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager

import can
from dockctl.host.configuration.files import find_config
from dockctl.host.devices.axes import Axes
from dockctl.host.devices.state import Machine, MachineEvent, StateChange
from dockctl.host.errors import BusError, MotionAborted
from dockctl.host.executor.config import VIRTUAL_DRIVES_CONFIG, MachineConfig
from dockctl.host.executor.integrity import BusIntegrity
from dockctl.host.executor.monitor import FeedbackMonitor, MonitorLimits, Watchdog
from dockctl.host.executor.safety import Safety
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.recording import Direction, EventKind, NullRecorder
from dockctl.host.transport.bus import BusConfig, load_embedded_backend, open_bus
from dockctl.host.transport.clock import wall_time_s
from dockctl.host.transport.link import CanLink
from dockctl.protocol.cia402 import Command, OpMode, State
from dockctl.protocol.frames import NmtCommandSpecifier, NmtState

logger = logging.getLogger(__name__)

STANDSTILL_TIMEOUT_S = 5.0  # quick stop from 20 mm/s at the quick-stop deceleration: < 2 s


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
    def connect(self) -> None:
        """Heartbeats, identity, configuration, NMT start: the machine is CONNECTED."""
        self.axes.connect()
        self.integrity.arm()  # no other master was heard: from now on a second one is a fault
        self.axes.configure()
        self.axes.start()
        self.machine.handle(MachineEvent.CONNECT, "all eight drives answered")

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
            self.axes.close()
        finally:
            try:
                self.link.close()
            finally:
                if self.backend is not None:
                    self.backend.stop()
                    self.backend = None

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- e-stop -----------------------------------------------------------------------------
    def estop_reaction(self) -> float:
        """After a trip: wait for every drive's report, verify standstill, then disable.

        Everything is timed on frame timestamps: the latency is from the e-stop frame's send
        stamp to the last drive's EMCY 0x9000 (or, for a drive whose power stage was off, its
        PRE-OPERATIONAL heartbeat after the frame). The wait ends when every live drive has
        reported or when the host has handled frames stamped ``estop_timeout_s`` after the
        frame (a receive backlog makes no report look missing). "Stopped" means the positions
        stopped, read back from the drives. Joints with ``hold_after_stop`` (the lifts) stay
        in QUICK STOP ACTIVE, holding, until ``dockctl reset``; the others are disabled.

        Returns:
            The latency in s (inf if a drive did not report or the stop was someone else's).
        """
        sent = self.safety.estop_sent_s or wall_time_s()
        missing, earlier, latency = self._wait_estop_reports(sent)
        self.estop_latency_s = latency
        moving: list[str] = []
        released: list[str] = []
        if self.axes.nodes:
            moving = self.axes.wait_still(STANDSTILL_TIMEOUT_S, self.watchdog)
            released = self.axes.disable(hold=self.cfg.stop.hold_after_stop)
        if moving:
            self.recorder.event(EventKind.WARNING,
                                f"not verified still: {', '.join(moving)}")
        if missing:
            reason = f"no e-stop report from {', '.join(missing)}"
        elif earlier:
            reason = "all drives stopped (on an e-stop already on the bus)"
        else:
            reason = "all drives stopped"
        held = [d.joint for j, d in enumerate(self.axes.drives) if self.cfg.stop.hold_after_stop[j]]
        self.recorder.event(EventKind.ESTOP, reason,
                            latency_ms=None if missing or earlier else latency * 1000.0,
                            disabled=released, holding=held)
        return latency

    def _wait_estop_reports(self, sent_s: float) -> tuple[list[str], bool, float]:
        """(joints that never reported, whether the stop was on an earlier e-stop, latency s)."""
        drives = self.axes.drives
        clock = self.link.clock
        timeout = self.cfg.timeouts.estop_s

        def acked(d) -> bool:
            if d.estop_ack_s is not None:
                return True
            # A drive whose power stage was off sends no EMCY (docs/protocol.md §11): its
            # PRE-OPERATIONAL heartbeat after the frame is its acknowledgement.
            return d.state is not State.OPERATION_ENABLED and \
                d.nmt_state is NmtState.PRE_OPERATIONAL and (d.heartbeat_frame_s or 0.0) > sent_s

        host_deadline = time.monotonic() + timeout + self.cfg.monitors.receive_backlog_limit_s
        while time.monotonic() < host_deadline:
            # a drive that is lost (no heartbeat) cannot report: do not wait for it
            if all(acked(d) or not self.axes.alive(d) for d in drives):
                break
            if clock.newest_frame_s > sent_s + timeout:
                break
            time.sleep(0.002)  # the receive thread needs the GIL to take the reports in
        acks = [d.estop_ack_s for d in drives if d.estop_ack_s is not None]
        missing = [d.joint for d in drives if not acked(d)]
        # An ack older than our frame answered someone else's e-stop (another dockctl on a
        # shared bus): the drives had stopped before we sent ours, there is no latency to take.
        earlier = any(a < sent_s for a in acks)
        latency = max(acks) - sent_s if acks and not missing and not earlier else float("inf")
        return missing, earlier, latency

    def reset(self) -> None:
        """Leave E-STOP (docs/protocol.md §11): NMT start, then per joint.

        A holding joint (QUICK STOP ACTIVE, ``hold_after_stop``) goes straight back to
        OPERATION ENABLED (transition 16) so it never loses torque; a faulted one is reset;
        the others are disabled (enable with any motion command).
        """
        self.axes.nmt(NmtCommandSpecifier.START)
        for j, d in enumerate(self.axes.drives):
            if d.state is State.FAULT:
                d.send_control(0, OpMode.NO_MODE)
                d.send_control(Command.FAULT_RESET.value, OpMode.NO_MODE)
            elif d.state is State.QUICK_STOP_ACTIVE and self.cfg.stop.hold_after_stop[j]:
                d.send_control(Command.ENABLE_OPERATION.value, d.op_mode or OpMode.NO_MODE)
            else:
                d.send_control(Command.DISABLE_VOLTAGE.value, OpMode.NO_MODE)
        for d in self.axes.drives:
            d.estop_ack_s = None
        self.safety.clear()
        self.machine.reset()


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into KeyboardInterrupt (so it becomes an E-STOP like Ctrl-C)."""
    def handler(signum, frame):  # noqa: ARG001
        raise KeyboardInterrupt(f"signal {signum}")
    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextmanager
def motion_guard(session: Session, what: str) -> Iterator[None]:
    """Run a motion; Ctrl-C/SIGTERM or a monitor trip become an E-STOP and MotionAborted.

    Raises:
        MotionAborted: with the reason of the trip.
    """
    try:
        with sigterm_as_interrupt():
            yield
    except KeyboardInterrupt:
        session.safety.trip(f"operator interrupt during {what}")
        session.estop_reaction()
        raise MotionAborted(f"{what} interrupted: E-STOP") from None
    except (MotionAborted, BusError) as err:
        session.safety.trip(str(err))
        session.estop_reaction()
        reason = session.safety.tripped.reason if session.safety.tripped else str(err)
        raise MotionAborted(f"{what} aborted: {reason}") from err
    if session.safety.tripped is not None:
        session.estop_reaction()
        raise MotionAborted(f"{what} aborted: {session.safety.tripped.reason}")
