"""Host rules on a real bus: unknown EMCY codes trip, one master per bus, a passive status sends
nothing, the drives are configured and verified at connect, and the lifts hold after a stop."""

from __future__ import annotations

import struct
import threading
import time

import can
import pytest

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import State
from dockctl.protocol.joints import JOINTS
from dockctl.host.errors import BusError, MotionAborted
from dockctl.host.executor.status import status_report
from dockctl.host.recording import read_recording

from dockctl.host.devices.axes import Axes
from dockctl.host.executor.motion import run_stream
from dockctl.host.transport.link import CanLink

from executor_rig import line, open_session


def _raw_bus(session) -> can.BusABC:
    """A second, independent end of the embedded drives' virtual bus."""
    return can.Bus(interface="virtual", channel=session.backend.channel,
                   receive_own_messages=False)


def test_an_emcy_code_the_host_does_not_know_trips_and_is_recorded_with_its_bytes(homed):
    session, rec, path = homed
    goal, sp = line(session, [6.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    raw = _raw_bus(session)
    # J2 reports 0x4310 (CiA 301 "temperature"), a code no KYCT drive defines
    data = struct.pack("<HBHHB", 0x4310, 0x09, 0x0637, 0, 0)
    timer = threading.Timer(0.5, raw.send, args=(can.Message(arbitration_id=0x082, data=data,
                                                             is_extended_id=False),))
    timer.start()
    try:
        with pytest.raises(MotionAborted, match="J2: temperature error 0x4310"):
            run_stream(session, sp, goal, "test")
    finally:
        timer.cancel()
        raw.shutdown()
    rec.flush()
    faults = [e for e in read_recording(path).events if e.kind == "fault"]
    assert any((e.fields or {}).get("raw") == data.hex() for e in faults), faults


def test_a_second_master_on_the_bus_is_refused_before_anything_is_sent(tmp_path, mech,
                                                                       machine_cfg):
    session, rec = open_session(tmp_path, mech, machine_cfg)
    raw = _raw_bus(session)
    sent = []
    stop = threading.Event()

    def other_host() -> None:  # another dockctl's heartbeat, 77F#05 every 50 ms
        while not stop.wait(0.05):
            raw.send(can.Message(arbitration_id=0x77F, data=b"\x05", is_extended_id=False))
    session.link.add_tap(lambda msg, d: sent.append(msg) if d == "tx" else None)
    worker = threading.Thread(target=other_host)
    worker.start()
    try:
        with pytest.raises(BusError, match="another host is driving this bus"):
            session.connect()
        assert sent == [], "the refusing host sent frames"
    finally:
        stop.set()
        worker.join()
        raw.shutdown()
        session.close()
        rec.close()


def test_passive_status_sends_nothing_and_reads_the_pdos(homed):
    session, rec, path = homed
    # a second host on the same bus, as `dockctl status` in another terminal
    link = CanLink(_raw_bus(session))
    sent = []
    link.add_tap(lambda msg, d: sent.append(msg) if d == "tx" else None)
    axes = Axes(link, session.axes.settings)
    try:
        report = status_report(axes, session.mech)
    finally:
        axes.close()
        link.close()
    assert sent == []
    assert [d.cia402 for d in report.drives] == ["OPERATION ENABLED"] * 8
    assert all(d.homed for d in report.drives)
    assert abs(report.support_span_error_mm) < 0.05
    assert report.other_master == "host heartbeat 0x77F"  # the homed session's own heartbeat


def test_connect_writes_and_verifies_the_scaling_limits_and_quick_stop_option(homed):
    session, rec, path = homed
    for j, (d, node) in enumerate(zip(session.axes.drives, session.axes.nodes, strict=True)):
        joint = JOINTS[j]
        for (index, sub), value in joint.scaling.objects().items():
            assert node.sdo[index][sub].raw == value, (d.joint, hex(index), sub)
        limit = d.scaling.to_counts(session.mech.joints[j].limit(0))
        assert node.sdo[od.SOFTWARE_POSITION_LIMIT][od.SOFTWARE_POSITION_LIMIT_MAX].raw == limit
        assert node.sdo[od.SOFTWARE_POSITION_LIMIT][od.SOFTWARE_POSITION_LIMIT_MIN].raw == -limit
        assert node.sdo[od.QUICK_STOP_OPTION_CODE].raw == 6  # hold; the host releases


def test_a_drive_of_the_wrong_product_is_refused_at_connect(tmp_path, mech, machine_cfg):
    session, rec = open_session(tmp_path, mech, machine_cfg)
    try:
        drive = session.backend.drive_set.drives["J4"]
        with session.backend.drive_set.loop.lock:  # J4's table answers as a linear stage
            drive.values[(od.IDENTITY, od.IDENTITY_PRODUCT_CODE)] = JOINTS[0].identity.product_code
        with pytest.raises(BusError, match=r"J4 \(node 4\): 0x1018:02 product code is 125, "
                                           r"expected 140 \(KYCT140\)"):
            session.connect()
    finally:
        session.close()
        rec.close()


def test_after_an_estop_the_lifts_hold_and_the_rest_are_released(homed):
    session, rec, path = homed
    session.safety.trip("test e-stop")
    session.estop_reaction()
    states = [d.state for d in session.axes.drives]
    for j, state in enumerate(states):
        if JOINTS[j].carries_load:
            assert state is State.QUICK_STOP_ACTIVE, (JOINTS[j].name, state)
        else:
            assert state is not State.OPERATION_ENABLED, (JOINTS[j].name, state)
    before = session.backend.true_positions()
    time.sleep(1.0)  # the segment's weight back-drives a released lift at 2 mm/s
    after = session.backend.true_positions()
    for name in ("J3", "J7"):
        assert after[name] == before[name], (name, before[name], after[name])
