"""The host's reaction to a trip, and the guard every motion runs under.

:func:`estop_reaction` waits, in bus time, for every drive's report of the e-stop and then has
:func:`~dockctl.host.executor.stop_verify.verify_stop` judge what holds each joint;
:func:`motion_guard` turns Ctrl-C, SIGTERM, a monitor's trip or a bus error during a motion
into that E-STOP and one :class:`~dockctl.host.errors.MotionAborted`.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from dockctl.host.errors import BusError, MotionAborted
from dockctl.host.executor.hold import HoldVerdict
from dockctl.host.executor.stop_verify import record_stop, verify_stop
from dockctl.host.transport.bus_clock import wall_time_s
from dockctl.protocol.cia402 import State
from dockctl.protocol.frames import NmtState

if TYPE_CHECKING:
    from dockctl.host.executor.session import Session


def estop_reaction(session: Session) -> float:
    """After a trip: wait for every drive's report, then verify what holds each joint.

    Everything is timed on frame timestamps: the latency is from the e-stop frame's send
    stamp to the last drive's EMCY 0x9000 (or, for a drive whose power stage was off, its
    PRE-OPERATIONAL heartbeat after the frame). The wait ends when every live drive has
    reported or when the host has handled frames stamped ``estop_timeout_s`` after the
    frame (a receive backlog makes no report look missing). Then
    :func:`~dockctl.host.executor.stop_verify.verify_stop`: the drives report again (NMT
    start), the joints without ``hold_after_stop`` are disabled once settled, and each
    joint is judged on its TPDO1 feedback: held by torque, held by brake, still
    (released), or NOT HELD with its speed. "Stopped" and "holding" are recorded only of
    what the feedback showed; a lift not held raises the alarm.

    Returns:
        The latency in s (inf if a drive did not report or the stop was someone else's).
    """
    sent = session.safety.estop_sent_s or wall_time_s()
    missing, earlier, latency = _wait_estop_reports(session, sent)
    session.estop_latency_s = latency
    released: list[str] = []
    verdicts: list[HoldVerdict] = []
    if session.axes.nodes:
        released, verdicts = verify_stop(session.axes, session.cfg, session.link.clock,
                                         frozenset(session.integrity.forged_joints))
    session.stop_verdicts = verdicts
    alarm = record_stop(session.recorder, verdicts, missing, earlier, latency, released,
                        connected=bool(session.axes.nodes))
    if alarm:
        session.alarm(alarm)
    return latency


def _wait_estop_reports(session: Session, sent_s: float) -> tuple[list[str], bool, float]:
    """(joints that never reported, whether the stop was on an earlier e-stop, latency s)."""
    drives = session.axes.drives
    clock = session.link.clock
    timeout = session.cfg.timeouts.estop_s

    def acked(d) -> bool:
        if d.estop_ack_s is not None:
            return True
        # A drive whose power stage was off sends no EMCY (docs/protocol.md §11): its
        # PRE-OPERATIONAL heartbeat after the frame is its acknowledgement.
        return d.state is not State.OPERATION_ENABLED and \
            d.nmt_state is NmtState.PRE_OPERATIONAL and (d.heartbeat_frame_s or 0.0) > sent_s

    host_deadline = time.monotonic() + timeout + session.cfg.monitors.receive_backlog_limit_s
    while time.monotonic() < host_deadline:
        # a drive that is lost (no heartbeat) cannot report: do not wait for it
        if all(acked(d) or not session.axes.alive(d) for d in drives):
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


#: how often the guard's own thread runs the watchdog (heartbeats, silence, backlog)
GUARD_PERIOD_S = 0.02


@contextmanager
def _watching(session: Session) -> Iterator[None]:
    """The watchdog's heartbeat, silence and backlog checks on a thread of their own for the
    whole motion: the motion thread also runs them in its loops, but not while it blocks in
    an SDO transfer or a wait for a drive's report (up to the SDO timeout), where a drive
    that went silent would otherwise be found only when that call gives up."""
    done = threading.Event()

    def run() -> None:
        while not done.wait(GUARD_PERIOD_S):
            session.watchdog.check()

    t = threading.Thread(target=run, name="motion-guard-watchdog", daemon=True)
    t.start()
    try:
        yield
    finally:
        done.set()
        t.join(1.0)


@contextmanager
def motion_guard(session: Session, what: str) -> Iterator[None]:
    """Run a motion; Ctrl-C/SIGTERM or a monitor trip become an E-STOP and MotionAborted.

    Raises:
        MotionAborted: with the reason of the trip (the watchdog's, e.g. a lost heartbeat,
            where it tripped before the call that failed gave up).
    """
    try:
        with sigterm_as_interrupt(), _watching(session):
            yield
    except KeyboardInterrupt:
        session.safety.trip(f"operator interrupt during {what}")
        session.estop_reaction()
        raise session.stop_message(f"{what} interrupted: E-STOP") from None
    except (MotionAborted, BusError) as err:
        session.safety.trip(str(err))
        session.estop_reaction()
        reason = session.safety.tripped.reason if session.safety.tripped else str(err)
        if reason != str(err):
            reason += f" (then: {err})"
        raise session.stop_message(f"{what} aborted: {reason}") from err
    if session.safety.tripped is not None:
        session.estop_reaction()
        raise session.stop_message(f"{what} aborted: {session.safety.tripped.reason}")
