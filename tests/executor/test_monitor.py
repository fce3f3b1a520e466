"""FeedbackMonitor on scripted feedback: assembling one record per period from eight frames."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from dockctl.host.devices.drive import Feedback
from dockctl.host.devices.state import Machine
from dockctl.host.executor.clock import SendCounter, StreamClock, StreamTiming
from dockctl.host.executor.config import load_machine_config
from dockctl.host.executor.monitor import FeedbackMonitor, StreamContext
from dockctl.host.executor.safety import Safety
from dockctl.host.executor.session import monitor_limits
from dockctl.host.planning import load_mechanism


class _Link:
    def __init__(self) -> None:
        self.sent = []

    def send_message(self, can_id, data):
        self.sent.append((can_id, bytes(data)))


def _monitor():
    cfg, mech = load_machine_config(), load_mechanism()
    link = _Link()
    safety = Safety(link, Machine())
    return FeedbackMonitor(monitor_limits(cfg), mech, safety, None), safety, link


def _begin(mon, setpoints, start_s, period_s=0.004):
    """A stream whose whole profile is sent (no margin check) started at ``start_s``."""
    clock = StreamClock(StreamTiming(period_s, len(setpoints), 250, 512))
    clock.start(start_s)
    sent = SendCounter()
    sent.highest = len(setpoints) - 1
    mon.begin(StreamContext(np.asarray(setpoints, dtype=float), clock, sent))


def _fb(position, statusword, counter, t_s):
    return Feedback(position, statusword, counter, t_s, t_s)


DRIVES = [SimpleNamespace(joint=f"J{i}") for i in range(1, 9)]


def test_frames_sent_before_the_start_sync_never_merge_into_a_stream_period():
    """Regression: frames still in flight from before the start SYNC carry the free-running
    period counter c; they once sat in the pending table until the stream reached slot c and
    were then merged with that slot's real frames — a made-up pose that tripped the rigid-body
    check 7 s into a dock (3.5 mm 'strain')."""
    mon, safety, link = _monitor()
    t0 = 1000.0
    sp = np.zeros((3000, 8))
    sp[:, 0] = sp[:, 4] = 0.01 * np.arange(3000)
    _begin(mon, sp, t0)
    stale_slot = 1761
    # two drives' frames from before the start SYNC: old positions, counter 1761
    for j in (1, 5):
        mon.on_feedback(DRIVES[j], _fb(25.0 + j, 0x1237, stale_slot, t0 + 0.001))
    # the stream: every drive moves together along x (a rigid translation)
    for k in range(1800):
        x = 0.01 * k
        for j, d in enumerate(DRIVES):
            pos = x if j in (0, 4) else 0.0
            mon.on_feedback(d, _fb(pos, 0x1237, k % 65536, t0 + k * 0.004 + 0.0005))
    assert safety.tripped is None, safety.tripped
    assert mon.max_span_error_mm < 1e-9
    assert mon.stale_frames == 2
    assert mon.periods_complete == 1800
    assert not link.sent  # no e-stop frame


def test_a_real_strain_still_trips():
    mon, safety, link = _monitor()
    sp = np.zeros((100, 8))
    sp[:, 4] = 0.5 * np.arange(100)  # followed exactly: only the strain is wrong
    _begin(mon, sp, 0.0)
    for k in range(10):
        for j, d in enumerate(DRIVES):
            pos = 0.5 * k if j == 4 else 0.0  # stage 2 feeds, stage 1 does not
            mon.on_feedback(d, _fb(pos, 0x1237, k, k * 0.004))
    assert safety.tripped is not None and "rigid-body" in safety.tripped.reason
    assert link.sent == [(0x000, bytes((0x80, 0x00)))]  # the e-stop frame 000#8000


def test_a_silence_trips_only_if_it_lasts_while_the_host_runs():
    """A host the OS did not run for 0.4 s wakes to a silence it cannot tell from a dead bus;
    its receive thread then handles the queued frames at once. Only a silence that stays
    while the host runs (no frame handled for SILENCE_CONFIRM_S) trips."""
    from dockctl.host.executor.monitor import SILENCE_CONFIRM_S, Watchdog
    from dockctl.host.transport.bus_clock import BusClock

    limits = monitor_limits(load_machine_config())
    clock = BusClock()
    dog = Watchdog(clock, [], limits, safety=None)
    clock.on_frame(100.0, 100.0)
    woke = 100.0 + limits.heartbeat_timeout_s + 0.1
    assert dog.problem(False, woke) is None  # first sight of the silence
    clock.on_frame(woke - 0.001, woke + 0.002)  # the queued frames, handled on waking
    assert dog.problem(False, woke + SILENCE_CONFIRM_S + 0.01) is None
    # the bus really silent: first sight, then the same silence SILENCE_CONFIRM_S later
    later = woke + 1.0
    assert dog.problem(False, later) is None
    reason, _ = dog.problem(False, later + SILENCE_CONFIRM_S + 0.001)
    assert reason.startswith("no frame from any drive")


def test_the_previous_commands_host_heartbeat_loss_is_not_a_trip():
    """A held lift parked in QUICK STOP ACTIVE reports "host heartbeat lost" 250 ms after the
    previous command's heartbeat ended; if that EMCY reaches the next command before its own
    heartbeat could have timed out, it is the drive's parked state, not a trip. After that,
    the same EMCY is this host's heartbeat lost and trips."""
    from dockctl.protocol.emcy import EmcyCode, decode
    from dockctl.protocol.frames import Emcy

    mon, safety, _ = _monitor()
    started = 1000.0
    mon.previous_master_until_s = lambda: started + 0.25
    emcy = decode(*Emcy(3, EmcyCode.HOST_HEARTBEAT_LOST, 0x11, 0x0217, 0, 0).encode())
    j3 = SimpleNamespace(joint="J3", emcy_frame_s=started + 0.1)
    mon.on_emcy(j3, emcy)
    assert safety.tripped is None
    j3.emcy_frame_s = started + 0.3
    mon.on_emcy(j3, emcy)
    assert safety.tripped is not None and "host heartbeat lost" in safety.tripped.reason
