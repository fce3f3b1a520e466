"""Scaling (counts <-> mm/deg), COB-IDs and the stream's slot and SYNC arithmetic."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from dockctl.protocol import cobid, scaling, timing
from dockctl.protocol.cobid import Function
from dockctl.protocol.errors import DecodeError, EncodeError, ScalingError


def test_kyct125_count_is_one_micrometre() -> None:
    s = scaling.KYCT125_SCALING
    assert s.counts_per_unit == pytest.approx(1000.0)
    assert s.to_counts(12.345) == 12345
    assert s.from_counts(-250000) == pytest.approx(-250.0)
    assert s.unit == "mm"


def test_kyct140_count_is_0_0004_degree() -> None:
    s = scaling.KYCT140_SCALING
    assert s.counts_per_unit == pytest.approx(2500.0)
    assert s.to_counts(360.0) == 900000
    assert s.from_counts(1) == pytest.approx(0.0004)
    assert s.unit == "deg"


def test_scaling_objects_are_the_sdo_writes() -> None:
    objects = scaling.KYCT140_SCALING.objects()
    assert objects[(0x608F, 1)] == 10000 and objects[(0x6091, 1)] == 90
    assert objects[(0x6092, 1)] == 360000


@given(st.floats(-2000.0, 2000.0))
def test_round_trip_within_half_a_count(position_mm: float) -> None:
    s = scaling.KYCT125_SCALING
    assert abs(s.from_counts(s.to_counts(position_mm)) - position_mm) <= 0.5 / 1000 + 1e-12


@pytest.mark.parametrize("bad", [math.nan, math.inf, 3e6])
def test_to_counts_rejects(bad: float) -> None:
    with pytest.raises(EncodeError):
        scaling.KYCT125_SCALING.to_counts(bad)


def test_invalid_scaling() -> None:
    with pytest.raises(ScalingError):
        scaling.AxisScaling(scaling.AxisKind.LINEAR, 0, 1, 1, 1, 5000, 1)
    with pytest.raises(ScalingError):
        scaling.AxisScaling(scaling.AxisKind.LINEAR, 5000, 1, 1, 1, 5000.0, 1)  # type: ignore


def test_velocity_to_counts() -> None:
    assert scaling.KYCT125_SCALING.velocity_to_counts(-20.0) == 20000
    with pytest.raises(EncodeError):
        scaling.KYCT125_SCALING.velocity_to_counts(math.nan)


def test_cob_ids() -> None:
    assert cobid.cob_id(Function.TPDO1, 1) == 0x181
    assert cobid.cob_id(Function.RPDO2, 8) == 0x308
    assert cobid.cob_id(Function.HEARTBEAT, cobid.HOST_NODE_ID) == 0x77F
    assert cobid.cob_id(Function.NMT) == 0
    assert cobid.parse_cob_id(0x080) == (Function.SYNC, None)
    assert cobid.parse_cob_id(0x085) == (Function.EMCY, 5)
    assert cobid.parse_cob_id(0x5FF) == (Function.SDO_TX, 0x7F)
    with pytest.raises(EncodeError):
        cobid.cob_id(Function.SYNC, 1)
    with pytest.raises(EncodeError):
        cobid.cob_id(Function.TPDO1)
    with pytest.raises(EncodeError):
        cobid.cob_id(Function.TPDO1, 0)
    with pytest.raises(DecodeError):
        cobid.parse_cob_id(0x800)


@given(
    st.sampled_from([f for f in Function if f not in (Function.NMT, Function.SYNC, Function.TIME)]),
    st.integers(1, 127),
)
def test_cob_id_round_trip(function: Function, node_id: int) -> None:
    assert cobid.parse_cob_id(cobid.cob_id(function, node_id)) == (function, node_id)


@given(st.integers(0, 10**7), st.integers(-32767, 32767))
def test_unwrap_slot(reference: int, offset: int) -> None:
    slot = reference + offset
    if slot >= 0:
        assert timing.unwrap_slot(timing.slot_to_wire(slot), reference) == slot


def test_interpolation_period() -> None:
    period = timing.InterpolationPeriod.from_period_us(4000)
    assert (period.units, period.index, period.period_us) == (4, -3, 4000)
    assert timing.InterpolationPeriod.from_period_us(2500).period_us == 2500
    with pytest.raises(EncodeError):
        timing.InterpolationPeriod.from_period_us(0)
    with pytest.raises(EncodeError):
        timing.InterpolationPeriod(0, -3)


def test_lookahead_slots() -> None:
    assert timing.DEFAULT_PERIOD_US == 10_000 and timing.DEFAULT_LOOKAHEAD_S == 1.0
    assert timing.slots_for(timing.DEFAULT_LOOKAHEAD_S, timing.DEFAULT_PERIOD_US) == 100
    assert timing.slots_for(0.3, 2000) == 150
    assert timing.slots_for(1.0, 4000) == 250


@pytest.mark.parametrize("period_us", [4000, 10_000])
def test_the_buffer_holds_the_default_lookahead_and_margin(period_us: int) -> None:
    """0x60C4:01/02 default: a 1 s lookahead plus the margin fits at 10 ms and at 4 ms."""
    needed = timing.DEFAULT_LOOKAHEAD_S + timing.LOOKAHEAD_MARGIN_S
    assert timing.slots_for(needed, period_us) <= timing.DEFAULT_BUFFER_SIZE


def test_sync_counter() -> None:
    assert timing.sync_counter_after(240) == 1
    assert timing.sync_counter_after(1, 239) == 240
    assert timing.sync_counter_steps(240, 2) == 2
    assert timing.sync_counter_steps(5, 5) == 240
    with pytest.raises(DecodeError):
        timing.sync_counter_steps(0, 1)


def test_heartbeat_budget() -> None:
    assert timing.HOST_HEARTBEAT_TIMEOUT_MS == 250 == 5 * timing.HOST_HEARTBEAT_PERIOD_MS
