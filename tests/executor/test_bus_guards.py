"""The guards before and around motion, on scripted inputs: the start check (no step, ever),
every EMCY with an error code trips, and a second transmitter on the bus trips."""

from __future__ import annotations

from types import SimpleNamespace

import can
import numpy as np
import pytest
from dockctl.host.devices.state import Machine
from dockctl.host.errors import MotionAborted
from dockctl.host.executor.config import load_machine_config
from dockctl.host.executor.integrity import BusIntegrity
from dockctl.host.executor.monitor import FeedbackMonitor
from dockctl.host.executor.safety import Safety
from dockctl.host.executor.session import monitor_limits
from dockctl.host.executor.start_check import check_stream_start
from dockctl.host.planning import Pose, inverse, load_mechanism
from dockctl.host.recording import NullRecorder
from dockctl.protocol import emcy
from dockctl.protocol.pdo import FeedbackPdo

PERIOD_S = 0.01


class _Link:
    def __init__(self) -> None:
        self.sent = []

    def send_message(self, can_id, data):
        self.sent.append((can_id, bytes(data)))


class _Events(NullRecorder):
    def __init__(self) -> None:
        self.events = []

    def event(self, kind, reason="", **fields):
        self.events.append((kind.value, reason))


@pytest.fixture(scope="module")
def mech():
    return load_mechanism()


def _safety():
    link = _Link()
    return Safety(link, Machine()), link


# ---- no step, ever ----------------------------------------------------------------------------
def _plan_from(mech, measured: np.ndarray, dx_mm: float = 5.0) -> np.ndarray:
    """A smooth x move from the pose fitted to ``measured`` (what dock and jog stream)."""
    from dockctl.host.planning import forward

    start = np.asarray(forward(mech, measured).poses, dtype=float)
    n = 400
    s = np.linspace(0.0, 1.0, n)
    s = s ** 3 * (10 - 15 * s + 6 * s ** 2)  # quintic rest-to-rest, 4 s
    poses = start + np.outer(s, [dx_mm, 0, 0, 0, 0, 0])
    return inverse(mech, poses)


def _rigid(mech) -> np.ndarray:
    return inverse(mech, Pose.from_sequence([480.0, 143.0, 1215.0, 0, 0, 0]).as_array()[None])[0]


def test_a_stream_from_rigid_measured_joints_passes(mech):
    measured = _rigid(mech)
    measured = np.round(measured, 2)  # quantised to 10 µm lines
    check = check_stream_start(mech, measured, _plan_from(mech, measured), PERIOD_S, 2.0)
    assert abs(check.span_error_mm) < 0.02 and check.worst_ratio <= 1.0


@pytest.mark.parametrize("glitch_mm, words", [(1.5, "starts away from the measured joints"),
                                              (3.0, "no rigid segment")])
def test_a_glitched_idle_joint_is_refused_before_anything_moves(mech, glitch_mm, words):
    rigid = _rigid(mech)
    measured = rigid.copy()
    measured[0] += glitch_mm  # J1's encoder jumped while it was disabled
    with pytest.raises(MotionAborted) as err:
        check_stream_start(mech, measured, _plan_from(mech, measured), PERIOD_S, 2.0)
    text = str(err.value)
    assert words in text and "J1" in text and "dockctl home --joints J1,J5" in text


def test_roll_tables_that_disagree_at_rest_are_refused_before_anything_moves(mech):
    measured = _rigid(mech)
    measured[3] += 0.6  # J4's encoder jumped while it was disabled: a pitch-free, rigid pose
    with pytest.raises(MotionAborted) as err:
        check_stream_start(mech, measured, _plan_from(mech, measured), PERIOD_S, 2.0)
    text = str(err.value)
    assert "J4 and J8 disagree by 0.600 deg" in text and "dockctl home --joints J4,J8" in text
    measured[3] -= 0.6 - 0.0008  # two counts apart: the same segment
    check_stream_start(mech, measured, _plan_from(mech, measured), PERIOD_S, 2.0)


def test_a_step_written_over_slot_0_is_refused_by_its_speed(mech):
    """What dock did: slot 0 = the measured joints, slot 1 on = the rigid plan."""
    rigid = _rigid(mech)
    measured = rigid.copy()
    measured[0] += 1.5
    sp = _plan_from(mech, measured)
    sp[0] = measured
    with pytest.raises(MotionAborted, match=r"first setpoint moves J[15] at 75\.0 mm/s"):
        check_stream_start(mech, measured, sp, PERIOD_S, 2.0)


def test_a_stream_breaking_a_jerk_limit_later_is_refused(mech):
    measured = _rigid(mech)
    sp = np.tile(measured, (300, 1))
    sp[150:, 1] += 0.002  # a 2 µm kink on J2 half way
    with pytest.raises(MotionAborted, match="J2's acceleration limit|J2's jerk limit"):
        check_stream_start(mech, measured, sp, PERIOD_S, 2.0)


# ---- every EMCY with an error code trips ------------------------------------------------------
def _monitor():
    cfg, mech = load_machine_config(), load_mechanism()
    safety, link = _safety()
    rec = _Events()
    mon = FeedbackMonitor(monitor_limits(cfg), mech, safety, rec)
    mon.previous_master_until_s = lambda: 0.0
    return mon, safety, rec


def _drive(joint="J1"):
    return SimpleNamespace(joint=joint, emcy_frame_s=1.0)


def test_an_emcy_whose_manufacturer_bytes_are_not_a_kyct_statusword_trips():
    mon, safety, rec = _monitor()
    mon.on_emcy(_drive(), emcy.decode(0x81, bytes.fromhex("104309ffffffffff")))
    assert safety.tripped is not None
    assert "0x4310" in safety.tripped.reason and "not a KYCT statusword" in safety.tripped.reason
    assert ("fault", "J1: temperature error 0x4310 (not a KYCT code) (manufacturer bytes not "
            "a KYCT statusword)") in rec.events


def test_error_reset_is_recorded_as_information_not_a_fault():
    mon, safety, rec = _monitor()
    mon.on_emcy(_drive("J3"), emcy.decode(0x83, bytes.fromhex("000000ffffffffff")))
    assert safety.tripped is None
    assert rec.events == [("info", "J3: NO_ERROR (0x0000)")]


# ---- bus integrity ----------------------------------------------------------------------------
def _msg(can_id: int, data: bytes, stamp: float) -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, timestamp=stamp, is_extended_id=False)


def _integrity():
    safety, link = _safety()
    guard = BusIntegrity(safety, range(1, 9), PERIOD_S, _Events())
    guard.arm()
    return guard, safety


def _tpdo1(counter: int, position: int = 1000) -> bytes:
    return FeedbackPdo(1, position, 0x1637, counter).encode()[1]


def test_one_tpdo1_per_period_is_no_finding_even_when_a_late_drive_catches_up():
    guard, safety = _integrity()
    t = 100.0
    for k in range(50):
        guard(_msg(0x181, _tpdo1(k), t + k * PERIOD_S), "rx")
    guard(_msg(0x181, _tpdo1(50), t + 50 * PERIOD_S + 0.0004), "rx")  # two back to back,
    guard(_msg(0x181, _tpdo1(51), t + 50 * PERIOD_S + 0.0008), "rx")  # counters +1: a stall
    guard(_msg(0x181, _tpdo1(0), t + 50 * PERIOD_S + 0.001), "rx")  # the start SYNC's restart
    assert safety.tripped is None


def test_a_forged_tpdo1_just_ahead_of_the_real_one_trips_naming_both_frames():
    guard, safety = _integrity()
    guard(_msg(0x181, _tpdo1(7), 100.0), "rx")
    guard(_msg(0x181, _tpdo1(8, 1245), 100.009), "rx")  # forged: the next counter, 0.245 mm
    guard(_msg(0x181, _tpdo1(8), 100.010), "rx")  # the drive's own
    reason = safety.tripped.reason
    assert "two TPDO1 from J1 (node 1)" in reason and "period counters 8 and 8" in reason
    assert "181#" + _tpdo1(8, 1245).hex().upper() + " at 100.009000 s" in reason


@pytest.mark.parametrize("can_id, data, words", [
    (0x080, bytes([5]), "SYNC 080#05"),
    (0x77F, bytes([5]), "host heartbeat 0x77F 77F#05"),
    (0x000, bytes([1, 0]), "NMT command 000#0100"),
    (0x000, bytes([0x80, 0]), "e-stop on the bus from another master (NMT 000#8000"),
    (0x703, bytes([0]), "J3 (node 3) booted mid-session (703#00"),
])
def test_a_second_master_or_a_reboot_trips_naming_the_frame(can_id, data, words):
    guard, safety = _integrity()
    guard(_msg(can_id, data, 55.5), "rx")
    assert safety.tripped is not None and words in safety.tripped.reason


def test_nothing_trips_before_the_session_owns_the_bus():
    safety, link = _safety()
    guard = BusIntegrity(safety, range(1, 9), PERIOD_S)
    guard(_msg(0x080, bytes([5]), 1.0), "rx")
    guard(_msg(0x701, bytes([0]), 1.0), "rx")
    guard(_msg(0x080, bytes([5]), 1.0), "tx")
    assert safety.tripped is None
