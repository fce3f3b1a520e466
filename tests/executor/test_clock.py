"""StreamClock and BusClock: the slot arithmetic and bus time, without a bus."""

from __future__ import annotations

import math

import pytest

from dockctl.host.executor.clock import BUFFER_GUARD_SLOTS, StreamClock, StreamTiming
from dockctl.host.transport.bus_clock import BusClock

PERIOD = 0.01


def _clock(slots=1000, lookahead=100, buffer=512, joints=2) -> StreamClock:
    return StreamClock(StreamTiming(PERIOD, slots, lookahead, buffer), joints)


def test_before_the_start_only_the_prefill_may_be_sent():
    c = _clock()
    assert c.horizon(123.0) == 100  # slots 0..lookahead
    assert c.drive_slot(123.0) == -math.inf


def test_until_every_drive_reports_the_host_clock_decides():
    c = _clock()
    c.start(1000.0)
    c.report(0, 10, 1000.1)  # only one of two drives so far
    assert c.drive_slot(1000.5) == pytest.approx(50.0)
    assert c.horizon(1000.5) == 150


def test_the_slowest_drive_sets_the_pace_extrapolated_from_its_frame_stamp():
    c = _clock()
    c.start(1000.0)
    c.report(0, 40, 1000.40)
    c.report(1, 30, 1000.40)  # a drive 10 slots behind (its clock runs late)
    # handled 0.2 s late (receive backlog): the stamps still say where the drives are now
    assert c.drive_slot(1000.60) == pytest.approx(50.0)
    assert c.horizon(1000.60) == 150
    assert c.margin_s(149, 1000.60) == pytest.approx(0.99)


def test_a_starved_drive_never_gets_more_than_its_buffer():
    c = _clock(buffer=120)
    c.start(1000.0)
    c.report(0, 5, 1000.05)
    c.report(1, 5, 1000.05)
    # the estimate runs far ahead (no newer report for 1 s), the buffer caps the horizon
    assert c.horizon(1001.05) == 5 + 120 - BUFFER_GUARD_SLOTS


def test_older_reports_do_not_move_the_clock_back():
    c = _clock(joints=1)
    c.start(0.0)
    c.report(0, 20, 0.2)
    c.report(0, 19, 0.19)  # a late frame of an earlier period
    assert c.reported_slot() == 20


def test_horizon_stops_at_the_last_slot_and_completion():
    c = _clock(slots=50)
    c.start(0.0)
    assert c.horizon(10.0) == 49
    assert not c.complete(48) and c.complete(49)


def test_plausible_rejects_a_free_running_counter():
    c = _clock()
    c.start(1000.0)
    assert c.plausible(12, 1000.12, 64)
    assert not c.plausible(1761, 1000.001, 64)


def test_lookahead_must_fit_the_drives_buffer():
    with pytest.raises(ValueError, match="0x60C4"):
        StreamTiming(PERIOD, 1000, 510, 512)


def test_bus_time_ages_frames_by_the_newest_stamp_not_by_the_handling_time():
    b = BusClock()
    b.on_frame(100.00, handled_s=100.40)  # heartbeat of a drive, handled 0.4 s late
    b.on_frame(100.25, handled_s=100.45)  # another drive's frame
    assert b.age_s(100.00) == pytest.approx(0.25)
    assert b.backlog_s(100.46) == pytest.approx(0.20)
    assert b.stats().max_s == pytest.approx(0.40)


def test_silence_is_told_apart_from_a_busy_receive_thread():
    b = BusClock()
    b.on_frame(10.0, handled_s=10.6)  # still handling old frames: busy, 0.6 s behind
    assert b.busy(10.62) and b.backlog_s(10.62) == pytest.approx(0.6)
    assert not b.busy(11.0) and b.backlog_s(11.0) == 0.0
    assert b.silence_s(11.0) == pytest.approx(1.0)
    assert b.age_s(None) == math.inf


def test_own_echoes_are_dropped_by_id_only_on_ids_a_drive_never_sends():
    from dockctl.host.transport.link import _master_only

    for base in (0x200, 0x300, 0x400, 0x500, 0x600):  # RPDO1-4, SDO requests
        assert all(_master_only(base + n) for n in range(1, 128))
    for base in (0x080, 0x180, 0x280, 0x380, 0x480, 0x580, 0x700):  # EMCY, TPDOs, SDO, NMT EC
        assert not any(_master_only(base + n) for n in range(1, 128))
