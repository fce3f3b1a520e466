"""The hold verdict after a stop (host/executor/hold.py), a pure function of a window of
feedback: positions on frame timestamps and the statusword."""

from __future__ import annotations

import dataclasses
import time
from types import SimpleNamespace

import numpy as np
import pytest

from dockctl.host.executor.hold import (
    Hold,
    HoldSample,
    HoldWatch,
    classify_hold,
    hold_summary,
    lift_alarm,
)
from dockctl.host.executor.hold_sdo import sdo_hold
from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import SW_BRAKE_ENGAGED, SW_TARGET_REACHED, State, statusword_for
from dockctl.protocol.joints import JOINTS

PERIOD_S = 0.01
QSA = statusword_for(State.QUICK_STOP_ACTIVE) | SW_TARGET_REACHED
FAULT = statusword_for(State.FAULT)
DISABLED = statusword_for(State.SWITCH_ON_DISABLED)
STILL_MM = 0.02


def window(positions, statusword: int, t0: float = 100.0) -> list[HoldSample]:
    return [HoldSample(t0 + i * PERIOD_S, float(p), statusword) for i, p in enumerate(positions)]


def grating(mm: np.ndarray) -> np.ndarray:
    """Positions as a 10 µm grating reports them."""
    return np.floor(mm / 0.01) * 0.01


def test_still_and_energised_is_held_by_torque() -> None:
    v = classify_hold("J3", "mm", window([5.0] * 50, QSA), STILL_MM, lift=True)
    assert v.hold is Hold.TORQUE and v.held and v.still
    assert v.speed_per_s == 0.0 and v.moved == 0.0 and v.frames == 50
    assert v.text() == "J3 held by torque"


def test_still_with_the_brake_engaged_is_held_by_brake() -> None:
    v = classify_hold("J3", "mm", window([5.0, 5.01, 5.0, 5.0], FAULT | SW_BRAKE_ENGAGED),
                      STILL_MM, lift=True)
    assert v.hold is Hold.BRAKE and v.state == State.FAULT.value


def test_still_without_torque_or_brake_is_released() -> None:
    v = classify_hold("J1", "mm", window([1.0] * 10, DISABLED), STILL_MM)
    assert v.hold is Hold.RELEASED and v.still and not v.held


def test_a_sinking_lift_is_not_held_with_its_speed() -> None:
    t = np.arange(50) * PERIOD_S
    v = classify_hold("J3", "mm", window(grating(5.0 - 2.0 * t), FAULT), STILL_MM, lift=True)
    assert v.hold is Hold.NOT_HELD and not v.still
    assert v.speed_per_s == pytest.approx(-2.0, abs=0.05)
    assert v.moved == pytest.approx(0.98, abs=0.02)
    assert v.text() == f"J3 NOT HELD (moving {v.speed_per_s:+.2f} mm/s)"


def test_moving_is_not_held_even_when_energised_or_braked() -> None:
    t = np.arange(50) * PERIOD_S
    for word in (QSA, FAULT | SW_BRAKE_ENGAGED):
        v = classify_hold("J7", "mm", window(grating(3.0 - 0.1 * t), word), STILL_MM)
        assert v.hold is Hold.NOT_HELD, word  # 0.05 mm in the window: more than 0.02


def test_one_grating_line_of_flicker_is_still() -> None:
    v = classify_hold("J3", "mm", window([5.0, 5.01] * 25, QSA), STILL_MM)
    assert v.hold is Hold.TORQUE


def test_rotary_units() -> None:
    t = np.arange(50) * PERIOD_S
    v = classify_hold("J4", "deg", window(1.0 + 0.5 * t, DISABLED), 0.005)
    assert v.hold is Hold.NOT_HELD and v.text() == "J4 NOT HELD (moving +0.50 deg/s)"


def test_no_feedback_is_not_verified() -> None:
    assert classify_hold("J3", "mm", [], STILL_MM).hold is Hold.NOT_VERIFIED
    one = classify_hold("J3", "mm", window([1.0], QSA), STILL_MM)
    assert one.hold is Hold.NOT_VERIFIED and one.text() == "J3 NOT VERIFIED (no feedback)"


def test_the_watch_starts_when_the_ramp_has_ended() -> None:
    """Frames of the quick-stop ramp (bit 10 = 0) are not judged; the window starts at the
    first standstill frame and lasts window_s."""
    w = HoldWatch("J3", "mm", STILL_MM, window_s=0.2, brake_engage_s=None, lift=True)
    ramp = statusword_for(State.QUICK_STOP_ACTIVE)
    for i, p in enumerate(np.linspace(4.0, 5.0, 10)):
        w.feed(HoldSample(i * PERIOD_S, float(p), ramp))
    assert w.start_s is None
    for i in range(10, 60):
        w.feed(HoldSample(i * PERIOD_S, 5.0, QSA))
    assert w.done and w.start_s == pytest.approx(0.1)
    assert w.verdict().hold is Hold.TORQUE and w.verdict().frames == 21


def test_the_watch_waits_for_the_brake() -> None:
    """Power off with a brake fitted: the window starts when bit 14 reports it engaged."""
    w = HoldWatch("J3", "mm", STILL_MM, window_s=0.2, brake_engage_s=0.03, lift=True)
    for i in range(4):  # engaging: the lift sinks 2 mm/s for 30 ms
        w.feed(HoldSample(i * PERIOD_S, 5.0 - 0.02 * i, FAULT))
    for i in range(4, 40):
        w.feed(HoldSample(i * PERIOD_S, 4.94, FAULT | SW_BRAKE_ENGAGED))
    assert w.start_s == pytest.approx(0.04)
    assert w.verdict().hold is Hold.BRAKE


def test_the_watch_judges_a_brake_that_never_reports() -> None:
    w = HoldWatch("J3", "mm", STILL_MM, window_s=0.2, brake_engage_s=0.03, lift=True)
    for i in range(100):
        w.feed(HoldSample(i * PERIOD_S, 5.0 - 0.02 * i, FAULT))
    assert w.done and w.start_s == pytest.approx(0.24)  # 30 ms + the 200 ms margin, then on
    v = w.verdict()
    assert v.hold is Hold.NOT_HELD and v.speed_per_s == pytest.approx(-2.0, abs=0.01)


def test_summary_and_alarm() -> None:
    held = classify_hold("J3", "mm", window([5.0] * 5, QSA), STILL_MM, lift=True)
    free = classify_hold("J1", "mm", window([1.0] * 5, DISABLED), STILL_MM)
    t = np.arange(50) * PERIOD_S
    sinking = classify_hold("J7", "mm", window(grating(5.0 - 2.0 * t), FAULT), STILL_MM,
                            lift=True)
    assert hold_summary([free, held]) == "J1 still (released), J3 held by torque"
    assert lift_alarm([free, held]) is None
    assert lift_alarm([free, held, sinking]) == (
        f"LIFT J7 NOT HELD (MOVING {sinking.speed_per_s:+.2f} MM/S)")
    assert lift_alarm([dataclasses.replace(sinking, lift=False)]) is None


def test_the_stop_error_says_it_per_joint_and_a_dropping_lift_loudest() -> None:
    from dockctl.host.executor.stop_verify import stop_error

    held = classify_hold("J7", "mm", window([5.0] * 5, QSA), STILL_MM, lift=True)
    t = np.arange(50) * PERIOD_S
    sinking = classify_hold("J3", "mm", window(grating(5.0 - 2.0 * t), FAULT), STILL_MM,
                            lift=True)
    calm = stop_error("dock aborted: J3: stall", [held])
    assert str(calm) == "dock aborted: J3: stall; after the stop: J7 held by torque"
    assert calm.alarm is None and calm.exit_code == 3
    loud = stop_error("dock aborted: J3: stall", [sinking, held])
    assert loud.alarm == f"LIFT J3 NOT HELD (MOVING {sinking.speed_per_s:+.2f} MM/S)"
    assert str(loud).startswith(loud.alarm + ". dock aborted")
    assert str(loud).endswith("J3 NOT HELD (moving "
                              f"{sinking.speed_per_s:+.2f} mm/s), J7 held by torque")


class _Drive:
    """A drive's kept TPDO1 frames (what RemoteDrive.feedback_after returns)."""

    def __init__(self, frames) -> None:
        self.frames = frames

    def feedback_after(self, frame_s: float):
        from dockctl.host.devices.drive import Feedback

        return [Feedback(p, sw, 0, t, t) for t, p, sw in self.frames if t > frame_s]


class _Clock:
    newest_frame_s = 0.0


def test_observe_gives_up_on_a_silent_drive_at_once() -> None:
    """Feedback from J3 for 0.6 s of bus time, none from J1: J3 judged, J1 NOT VERIFIED,
    without waiting for the settle timeout."""
    from dockctl.host.executor.hold import observe_holds

    t0 = 100.0
    j3 = _Drive([(t0 + 0.01 * i, 5.0, QSA) for i in range(1, 61)])
    clock = _Clock()
    clock.newest_frame_s = t0 + 0.6
    watches = [HoldWatch(n, "mm", STILL_MM, 0.5, None) for n in ("J1", "J3")]
    started = time.monotonic()
    v = observe_holds([_Drive([]), j3], watches, t0, clock, settle_timeout_s=5.0,
                      host_timeout_s=10.0, silent_s=0.5)
    assert time.monotonic() - started < 1.0
    assert [x.hold for x in v] == [Hold.NOT_VERIFIED, Hold.TORQUE]



class _Sdo:
    """The SDO uploads of one drive: position actual from ``positions_counts`` in turn."""

    def __init__(self, positions_counts, statusword: int) -> None:
        self._positions = iter(positions_counts)
        self._statusword = statusword

    def __getitem__(self, index: int):
        value = next(self._positions) if index == od.POSITION_ACTUAL_VALUE else self._statusword
        return SimpleNamespace(raw=value)


def _judged_by_sdo(positions_counts, statusword: int):
    drive = SimpleNamespace(joint="J3", scaling=JOINTS[2].scaling)
    node = SimpleNamespace(sdo=_Sdo(positions_counts, statusword))
    return sdo_hold(drive, node, HoldWatch("J3", "mm", STILL_MM, 0.15, None, lift=True))


def test_a_joint_whose_tpdo1_was_forged_is_judged_on_its_sdo_answers() -> None:
    v = _judged_by_sdo([12345] * 1000, QSA)
    assert v.hold is Hold.TORQUE and v.by == "SDO" and v.frames >= 2
    assert "read by SDO" in v.text() and v.to_json()["by"] == "SDO"


def test_a_joint_moving_under_its_sdo_answers_is_not_held() -> None:
    v = _judged_by_sdo(range(0, 1_000_000, 500), QSA)  # 0.5 mm per answer at 1000 counts/mm
    assert v.hold is Hold.NOT_HELD and v.by == "SDO", v
