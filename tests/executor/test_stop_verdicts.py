"""After a stop the host says, per joint, what its feedback showed holds it (embedded drives
with loaded, braked lifts): held by torque, held by brake, still (released) — in the session's
verdicts and in the recorded e-stop event, never "holding" for a joint that moved."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from dockctl.host.executor.hold import Hold
from dockctl.host.executor.home import home
from dockctl.host.recording import read_recording
from dockctl.protocol.cia402 import State
from executor_rig import open_session

BRAKED = Path(__file__).resolve().parent / "drives-braked-lifts.yaml"


@pytest.fixture
def braked(tmp_path, mech, machine_cfg):
    session, rec = open_session(tmp_path, mech, machine_cfg, drives=BRAKED)
    alarms: list[str] = []
    session.alarm = alarms.append
    try:
        session.connect()
        session.enable()
        home(session)
        yield session, rec, tmp_path / "run.mcap", alarms
    finally:
        session.close()
        rec.close()


def test_connect_reads_the_brakes(braked):
    session, _, _, alarms = braked
    fitted = {d.joint: (d.brake_fitted, d.brake_engage_s) for d in session.axes.drives}
    assert fitted["J3"] == (True, 0.03) and fitted["J7"] == (True, 0.03)
    assert all(not f for j, (f, _) in fitted.items() if j not in ("J3", "J7"))
    assert not alarms  # both lifts have a brake: nothing to warn about


def test_a_lift_fault_is_held_by_brake_and_so_recorded(braked):
    session, rec, path, alarms = braked
    session.backend.faults.trip_limit("J3", positive=False)  # J3: FAULT, power stage off
    deadline = time.monotonic() + 2.0
    while session.safety.tripped is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert session.safety.tripped is not None, "the limit switch EMCY did not trip"
    session.estop_reaction()
    at_verdict = session.backend.true_positions()
    v = {x.joint: x for x in session.stop_verdicts}
    assert v["J3"].hold is Hold.BRAKE and v["J3"].state == State.FAULT.value
    assert v["J7"].hold is Hold.TORQUE
    assert all(v[j].hold is Hold.RELEASED for j in ("J1", "J2", "J4", "J5", "J6", "J8"))
    assert all(x.frames >= 20 for x in v.values())  # 0.5 s of 10 ms feedback
    assert not alarms
    time.sleep(1.0)
    later = session.backend.true_positions()
    assert abs(later["J3"] - at_verdict["J3"]) < 1e-9 and abs(later["J7"] - at_verdict["J7"]) < 1e-9
    rec.flush()
    stop = [e for e in read_recording(path).events if e.kind == "estop"][-1]
    assert stop.reason == "all drives stopped"
    assert stop.fields["joints"]["J3"]["hold"] == "held by brake"
    assert sorted(stop.fields["holding"]) == ["J3", "J7"]
    assert stop.fields["not_held"] == []
    assert "J3 held by brake" in stop.fields["summary"]
    err = session.stop_message("dock aborted: J3: negative limit switch")
    assert err.alarm is None and str(err).endswith(stop.fields["summary"])
