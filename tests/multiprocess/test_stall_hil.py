"""A stalled host across processes: the dock process B is stopped with SIGSTOP mid-stream and
continued with SIGCONT (every thread of B stalls: streaming, heartbeat, receive, recording).

Shorter than the lookahead (0.3 s) and the drives' host-heartbeat timeout (0.25 s), the motion
must end exactly as planned; longer, the drives stop themselves and B e-stops, never a jump.
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from dockctl.host.planning import load_mechanism
from dockctl.host.recording import read_recording
from mp_rig import (
    FINAL_DEG,
    FINAL_MM,
    LINEAR,
    STILL_MM,
    estop_events,
    first_estop,
    ik,
    start_long_dock,
    stopped_after_reset,
    stream_start_s,
    wait_until_moving,
    within,
)

pytestmark = pytest.mark.multiprocess

#: 20 mm/s at most (configs/mechanism.yaml) for one 4 ms period, with margin: a larger step
#: between consecutive feedback periods is a jump
from mp_rig import PERIOD_S

MAX_STEP_MM = 20.0 * PERIOD_S * 2.5


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


def _stall(axes, mech, out, name: str, stall_s: float):
    b, rec_path, goal = start_long_dock(axes, mech, out, name)
    try:
        wait_until_moving(axes, b)
        t_stop = b.signal(signal.SIGSTOP)
        time.sleep(stall_s)
        t_cont = b.signal(signal.SIGCONT)
        rc = b.wait(60)
        why = b.stderr + b.diagnosis()
    finally:
        b.close()
    return rc, why, read_recording(rec_path), ik(mech, goal), t_stop, t_cont


def _steps(rec) -> np.ndarray:
    """Per joint, |Δposition| between consecutive feedback records, scaled to one period.

    While B is SIGSTOPped the kernel may drop datagrams beyond its receive buffer, so two
    consecutive records can lie many periods apart on the drives' clock: the motion in
    between is not a jump. Each step is divided by the number of periods it spans
    (drive time), so the bound MAX_STEP_MM (2.5 × v_max per period) means the same with
    and without lost records.
    """
    fb = rec.feedback
    streaming = fb.host_time_s >= stream_start_s(rec)
    periods = np.maximum(np.abs(np.diff(fb.drive_time_s[streaming])) / PERIOD_S, 1.0)
    return np.abs(np.diff(fb.positions[streaming], axis=0)) / periods[:, None]


def test_short_host_stall_leaves_the_dock_as_planned(axes, mech, module_dir):
    rc, why, rec, want, t_stop, t_cont = _stall(axes, mech, module_dir, "stall-short", 0.1)
    assert rc == 0, why
    assert not estop_events(rec), [e.reason for e in estop_events(rec)]
    assert "final pose verified" in [e.reason for e in rec.events]
    assert within(rec.feedback.positions[-1], want, FINAL_MM, FINAL_DEG)
    assert _steps(rec)[:, LINEAR].max() < MAX_STEP_MM
    faults = [e.reason for e in rec.events if e.kind == "fault" and "NO_ERROR" not in e.reason]
    assert not faults, faults
    print(f"short stall: B stopped {t_cont - t_stop:.3f} s, dock finished as planned")


def test_long_host_stall_stops_the_drives_without_a_jump(axes, mech, module_dir):
    rc, why, rec, want, t_stop, t_cont = _stall(axes, mech, module_dir, "stall-long", 1.0)
    assert rc == 3, why
    assert not rec.salvaged, rec.salvage_reason
    trip = first_estop(rec)
    assert trip.host_time_s >= t_cont - 0.05, "B cannot have tripped while it was stopped"
    assert _steps(rec)[:, LINEAR].max() < MAX_STEP_MM, "the axes jumped"
    lost = [e for e in rec.events if e.kind == "fault" and "HOST_HEARTBEAT_LOST" in e.reason]
    assert {e.joint for e in lost} == {f"J{i}" for i in range(1, 9)}, (
        "the drives did not stop on the stalled host's heartbeat")
    q1, q2 = stopped_after_reset(axes, module_dir, "stall-long")
    assert abs(want[0] - q1[0]) > 1.0, "J1 reached its goal: the stall did not stop it"
    assert np.abs(q2 - q1)[LINEAR].max() <= STILL_MM, f"still moving: {q1} -> {q2}"
    print(f"long stall: B stopped {t_cont - t_stop:.3f} s; B's e-stop "
          f"{trip.host_time_s - t_cont:.3f} s after SIGCONT: {trip.reason!r}")
