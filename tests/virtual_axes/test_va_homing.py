"""Homing mode (6) through raw frames: methods 17-22, 35, 37, home offset, un-homed after reset."""

from __future__ import annotations

import pytest

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import SW_HOMED, HomingStatus, OpMode, homing_status
from dockctl.protocol.emcy import EmcyCode, HomingFailure
from dockctl.protocol.frames import NmtCommandSpecifier

NODE = 2  # J2: linear, stroke ±50 mm, switches at ±52 mm, home switch edge at 0 mm


def start_homing(rig, method: int, offset: int = 0, node: int = NODE) -> None:
    rig.nmt(NmtCommandSpecifier.START, node)
    rig.sdo_write(node, od.HOMING_METHOD, 0, method, size=1, signed=True)
    rig.sdo_write(node, od.HOME_OFFSET, 0, offset, signed=True)
    rig.sdo_write(node, od.HOMING_SPEEDS, od.HOMING_SPEED_SEARCH_SWITCH, 20_000)  # 20 mm/s
    rig.sdo_write(node, od.HOMING_SPEEDS, od.HOMING_SPEED_SEARCH_ZERO, 1_000)  # 1 mm/s
    rig.sdo_write(node, od.HOMING_ACCELERATION, 0, 200_000)
    rig.enable(node, OpMode.HOMING)
    rig.control(node, 0x1F, OpMode.HOMING)


def wait_homing(rig, node: int = NODE, max_ticks: int = 20_000) -> HomingStatus:
    for _ in range(max_ticks // 50):
        rig.step(50)
        status = homing_status(rig.drives.drive(node).statusword)
        if status in (HomingStatus.COMPLETED, HomingStatus.ERROR_STANDSTILL):
            return status
    return status


def config(initial_mm: float, side: str = "positive") -> dict:
    return {"axes": {"J2": {"initial_position_mm": initial_mm, "home_switch_side": side}}}


@pytest.mark.parametrize(
    ("method", "initial_mm", "side", "edge_mm", "ends_above"),
    [
        (19, -8.0, "positive", 0.0, False),  # search +, latch moving −, stop below the edge
        (19, 6.0, "positive", 0.0, False),
        (20, -8.0, "positive", 0.0, True),  # last crossing moving +: stop above the edge
        (20, 6.0, "positive", 0.0, True),
        (21, 7.0, "negative", 0.0, True),
        (22, 7.0, "negative", 0.0, False),
        (17, -45.0, "positive", -52.0, True),  # negative limit switch at -52 mm
        (18, 46.0, "positive", 52.0, False),
    ],
)
def test_edge_methods_find_the_edge(
    rig_factory, method, initial_mm, side, edge_mm, ends_above
) -> None:
    rig = rig_factory(config(initial_mm, side))
    start_homing(rig, method, offset=0)
    assert wait_homing(rig) is HomingStatus.COMPLETED
    drive = rig.drives.drive(NODE)
    true_mm = rig.drives.true_position(NODE)
    # home position reads 0; the axis stopped within the latch braking distance of the edge
    assert abs(true_mm - edge_mm) < 0.05
    assert (true_mm > edge_mm) is ends_above
    assert drive.position_actual / 1000.0 == pytest.approx(true_mm - edge_mm, abs=0.011)
    sw = rig.sdo_read(NODE, od.STATUSWORD)
    assert sw & SW_HOMED
    assert not [e for e in drive.emcy_log if e[1] is not EmcyCode.NO_ERROR]


def test_home_offset_cia402_convention(rig_factory) -> None:
    """zero = home position + home offset: the home position reads −home offset."""
    rig = rig_factory(config(-8.0))
    start_homing(rig, 19, offset=-2500)
    assert wait_homing(rig) is HomingStatus.COMPLETED
    drive = rig.drives.drive(NODE)
    true_mm = rig.drives.true_position(NODE)
    assert drive.position_actual == pytest.approx(2500 + true_mm * 1000, abs=11)


@pytest.mark.parametrize("method", [35, 37])
def test_current_position_methods(rig_factory, method) -> None:
    rig = rig_factory(config(12.345))
    start_homing(rig, method, offset=-1000)
    assert wait_homing(rig, max_ticks=100) is HomingStatus.COMPLETED
    assert rig.sdo_read(NODE, od.POSITION_ACTUAL_VALUE, signed=True) == 1000
    assert rig.drives.true_position(NODE) == pytest.approx(12.345)


def test_wrong_home_switch_polarity_ends_in_a_homing_error(rig_factory) -> None:
    rig = rig_factory(config(6.0, "positive"))
    start_homing(rig, 21)  # expects a negative home switch: runs into the positive limit
    assert wait_homing(rig) is HomingStatus.ERROR_STANDSTILL
    drive = rig.drives.drive(NODE)
    assert (EmcyCode.HOMING_FAILED, HomingFailure.SWITCH_NOT_FOUND.value) in [
        (e[1], e[2]) for e in drive.emcy_log
    ]
    assert not drive.homed


def test_a_limit_switch_behind_the_axis_does_not_end_the_homing(rig_factory) -> None:
    """An axis resting on its negative limit switch (a de-energised lift sunk to its lower end)
    homes with method 19 upwards, away from the switch; only a switch in the direction of
    travel is a homing error (the test above)."""
    rig = rig_factory(config(-53.0, "positive"))  # the negative switch is active at -52 mm
    start_homing(rig, 19)
    assert wait_homing(rig, max_ticks=60_000) is HomingStatus.COMPLETED
    assert abs(rig.drives.true_position(NODE)) < 0.05
    assert rig.drives.drive(NODE).homed


def test_unsupported_method_is_refused_with_an_emcy(rig) -> None:
    start_homing(rig, 1)
    rig.step(5)
    drive = rig.drives.drive(NODE)
    assert homing_status(drive.statusword) is HomingStatus.ERROR_STANDSTILL
    assert drive.emcy_log[-1][1:] == (
        EmcyCode.HOMING_FAILED,
        HomingFailure.UNSUPPORTED_METHOD.value,
    )


def test_node_reset_unhomes_and_forgets_the_position(rig_factory) -> None:
    rig = rig_factory(config(3.0))
    start_homing(rig, 37)
    assert wait_homing(rig, max_ticks=100) is HomingStatus.COMPLETED
    assert rig.sdo_read(NODE, od.STATUSWORD) & SW_HOMED
    before_true = rig.drives.true_position(NODE)
    before_counts = rig.sdo_read(NODE, od.POSITION_ACTUAL_VALUE, signed=True)
    rig.take()
    rig.nmt(NmtCommandSpecifier.RESET_NODE, NODE)
    assert (0x700 + NODE, b"\x00") in rig.take(0x700 + NODE)  # boot-up
    assert not rig.sdo_read(NODE, od.STATUSWORD) & SW_HOMED
    assert rig.sdo_read(NODE, od.POSITION_ACTUAL_VALUE, signed=True) != before_counts
    assert rig.drives.true_position(NODE) == before_true
    rig.drives.faults.reset_node(NODE)  # the Python API does the same (power loss)
    assert not rig.drives.drive(NODE).homed


def test_limit_switch_search_from_inside_the_switch(rig_factory) -> None:
    """Method 18 starting on the switch (beyond +52 mm): leaves it first, then latches."""
    rig = rig_factory({"axes": {"J2": {"initial_position_mm": 52.5}}})
    start_homing(rig, 18)
    assert wait_homing(rig) is HomingStatus.COMPLETED
    assert abs(rig.drives.true_position(NODE) - 52.0) < 0.05
