"""E-stops across processes: ``dockctl estop`` from process C while ``dockctl dock`` streams in
process B, and Ctrl-C / SIGTERM to B; the virtual axes run in process A (one per module, on its
own udp_multicast port, interface-local group only).

Each asserts that B stopped mid-move with the right exit code and recorded reason, and that the
drives stand still where the recording left them (positions heard from the test process after
``dockctl reset``).
"""

from __future__ import annotations

import signal

import numpy as np
import pytest
from dockctl.host.planning import load_mechanism
from dockctl.host.recording import read_recording
from mp_rig import (
    LINEAR,
    STILL_MM,
    assert_mid_move_stop,
    bus_args,
    estop_events,
    first_estop,
    ik,
    run_dockctl,
    start_long_dock,
    stopped_after_reset,
    wait_until_moving,
)

pytestmark = pytest.mark.multiprocess


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


# ---- 2. dockctl estop from process C while B docks --------------------------------------------
@pytest.fixture(scope="module")
def estop_run(axes, mech, module_dir):
    b, rec_path, goal = start_long_dock(axes, mech, module_dir, "estop")
    try:
        wait_until_moving(axes, b)
        c = run_dockctl(["estop", *bus_args(axes.port), "--json"], module_dir, "estop-C", 30)
        rc_b = b.wait(40)
        stderr_b = b.stderr + b.diagnosis()
    finally:
        b.close()
    q1, q2 = stopped_after_reset(axes, module_dir, "estop")
    return rc_b, stderr_b, c, read_recording(rec_path), ik(mech, goal), q1, q2


def test_estop_from_a_third_process_stops_the_dock(estop_run):
    rc_b, stderr_b, c, rec, want, q1, q2 = estop_run
    assert rc_b == 3, stderr_b
    assert "Traceback" not in stderr_b
    assert c.rc == 0, c.stderr + c.diagnosis
    out = c.json()
    assert out["sent"] is True
    assert out["acknowledged_nodes"] == list(range(1, 9)), out
    assert not rec.salvaged
    faults = [e for e in rec.events if e.kind == "fault" and "NETWORK_ESTOP" in e.reason]
    assert {e.joint for e in faults} == {f"J{i}" for i in range(1, 9)}, "B saw no EMCY 0x9000"
    assert_mid_move_stop(rec, want, q1, "estop")
    assert np.abs(q2 - q1)[LINEAR].max() <= STILL_MM, f"still moving: {q1} -> {q2}"
    first_emcy = min(e.host_time_s for e in faults)
    print(f"estop: C latency {out['latency_ms']:.1f} ms; B tripped "
          f"{(first_estop(rec).host_time_s - first_emcy) * 1000:.0f} ms after the first EMCY "
          f"0x9000 ({first_estop(rec).reason!r}); J1 {q1[0] - rec.feedback.positions[-1][0]:+.3f}"
          f" mm after the last recorded feedback {c.diagnosis}")


def test_estop_from_a_third_process_is_recorded_as_the_drives_estop(estop_run):
    rc_b, stderr_b, _, rec, *_ = estop_run
    if rc_b != 3:
        pytest.fail(f"precondition: B did not exit 3: {stderr_b}")
    trip = first_estop(rec)
    text = trip.reason.lower()
    assert any(w in text for w in ("e-stop", "estop", "0x9000")), trip.reason
    first_emcy = min(e.host_time_s for e in rec.events
                     if e.kind == "fault" and "NETWORK_ESTOP" in e.reason)
    assert trip.host_time_s - first_emcy < 0.1


def test_estop_latency_recorded_is_not_negative(estop_run):
    rc_b, stderr_b, _, rec, *_ = estop_run
    if rc_b != 3:
        pytest.fail(f"precondition: B did not exit 3: {stderr_b}")
    done = [e for e in estop_events(rec) if e.reason.startswith("all drives stopped")]
    assert done, [(e.reason, dict(e.fields)) for e in estop_events(rec)]
    for e in done:  # a latency, or none when the drives had stopped on someone else's e-stop
        latency = (e.fields or {}).get("latency_ms")
        assert latency is None or latency >= 0.0, (e.reason, dict(e.fields))


# ---- 5. Ctrl-C and SIGTERM to B ---------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupt_of_the_dock_is_an_estop(sig, axes, mech, module_dir):
    name = f"int-{sig.name}"
    b, rec_path, goal = start_long_dock(axes, mech, module_dir, name)
    try:
        wait_until_moving(axes, b)
        t_sig = b.signal(sig)
        rc = b.wait(30)
        stderr = b.stderr
        why = stderr + b.diagnosis()
    finally:
        b.close()
    assert rc == 3, why
    assert "Traceback" not in stderr
    last = stderr.strip().splitlines()[-1]
    # the last line says what held each joint after the stop, read from its feedback
    assert last.startswith("dockctl dock: dock interrupted: E-STOP; after the stop: "), stderr
    assert "J3 held by torque" in last and "J7 held by torque" in last, last
    rec = read_recording(rec_path)
    assert not rec.salvaged, rec.salvage_reason
    assert "operator interrupt" in first_estop(rec).reason
    assert any(e.reason == "all drives stopped" for e in estop_events(rec)), (
        [e.reason for e in estop_events(rec)])
    q1, q2 = stopped_after_reset(axes, module_dir, name)
    assert_mid_move_stop(rec, ik(mech, goal), q1, sig.name)
    assert np.abs(q2 - q1)[LINEAR].max() <= STILL_MM, f"still moving: {q1} -> {q2}"
    print(f"{sig.name}: B exited {b.ended_s - t_sig:.2f} s after the signal; e-stop "
          f"{(first_estop(rec).host_time_s - t_sig) * 1000:.0f} ms after it")
