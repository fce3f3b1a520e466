"""StreamMonitor on scripted feedback: assembling one record per period from eight frames."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from dockctl.host.devices.drive import Feedback
from dockctl.host.devices.state import Machine
from dockctl.host.executor.config import load_machine_config
from dockctl.host.executor.safety import Safety, StreamMonitor
from dockctl.host.planning import load_mechanism


class _Link:
    def __init__(self) -> None:
        self.sent = []

    def send_message(self, can_id, data):
        self.sent.append((can_id, bytes(data)))


def _monitor(period_s=0.004):
    cfg, mech = load_machine_config(), load_mechanism()
    link = _Link()
    safety = Safety(link, Machine())
    return StreamMonitor(cfg, mech, safety, None, None, period_s), safety, link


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
    mon.setpoints = sp
    mon.reset_slots(0, t0)
    mon.active = True
    stale_slot = 1761
    # two drives' frames from before the start SYNC: old positions, counter 1761
    for j in (1, 5):
        mon.on_feedback(DRIVES[j], Feedback(25.0 + j, 0x1237, stale_slot, t0 + 0.001))
    # the stream: every drive moves together along x (a rigid translation)
    for k in range(0, 1800):
        x = 0.01 * k
        for j, d in enumerate(DRIVES):
            pos = x if j in (0, 4) else 0.0
            mon.on_feedback(d, Feedback(pos, 0x1237, k % 65536, t0 + k * 0.004 + 0.0005))
    assert safety.tripped is None, safety.tripped
    assert mon.max_span_error_mm < 1e-9
    assert mon.stale_frames == 2
    assert mon.periods_complete == 1800
    assert not link.sent  # no e-stop frame


def test_a_real_strain_still_trips():
    mon, safety, link = _monitor()
    mon.reset_slots(0, 0.0)
    mon.active = True
    for k in range(10):
        for j, d in enumerate(DRIVES):
            pos = 0.5 * k if j == 4 else 0.0  # stage 2 feeds, stage 1 does not
            mon.on_feedback(d, Feedback(pos, 0x1237, k, k * 0.004))
    assert safety.tripped is not None and "rigid-body" in safety.tripped.reason
    assert link.sent == [(0x000, bytes((0x80, 0x00)))]  # the e-stop frame 000#8000
