"""Gravity on the lifts (J3/J7): a de-energised ball-screw lift back-drives downward, an
energised one holds exactly; on the drive's ground truth, manual clock."""

from __future__ import annotations

from pathlib import Path

import pytest
from va_rig import Rig

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import OpMode, State, state_from_statusword
from dockctl.protocol.frames import NmtCommandSpecifier
from dockctl.virtual_axes.drive_config import config_from_dict, load_config
from dockctl.virtual_axes.errors import ConfigError

SHIPPED = Path(__file__).resolve().parents[2] / "configs" / "virtual-drives.yaml"

PP = OpMode.PROFILE_POSITION
SPEED_MM_S = 4.0
LOADED = {"axes": {"J3": {"initial_position_mm": 0.0, "backdrive_speed_mm_s": SPEED_MM_S}}}
NODE = 3


def state_of(rig: Rig) -> State:
    return state_from_statusword(rig.sdo_read(NODE, od.STATUSWORD))


def quick_stop(rig: Rig, option: int) -> None:
    rig.sdo_write(NODE, od.QUICK_STOP_OPTION_CODE, 0, option, size=2, signed=True)
    rig.enable(NODE, PP)
    rig.control(NODE, 0x0002, PP)  # quick stop, transition 11
    rig.step(50)


def test_a_lift_in_quick_stop_active_holds_exactly_for_10_s(rig_factory) -> None:
    rig = rig_factory(LOADED)
    quick_stop(rig, 6)
    assert state_of(rig) is State.QUICK_STOP_ACTIVE
    held = rig.drives.true_position("J3")
    rig.step(10_000)
    assert state_of(rig) is State.QUICK_STOP_ACTIVE
    assert rig.drives.true_position("J3") == held


def test_a_disabled_lift_drops_at_the_backdrive_speed(rig_factory) -> None:
    rig = rig_factory(LOADED)
    rig.enable(NODE, PP)
    rig.step(100)
    held = rig.drives.true_position("J3")
    rig.step(1000)
    assert rig.drives.true_position("J3") == held  # OPERATION ENABLED: held
    rig.control(NODE, 0x0000, PP)  # disable voltage (transition 9)
    rig.step(1000)
    assert state_of(rig) is State.SWITCH_ON_DISABLED
    assert rig.drives.true_position("J3") == pytest.approx(held - SPEED_MM_S, abs=0.01)


def test_quick_stop_option_2_ends_disabled_and_the_lift_drops(rig_factory) -> None:
    """0x605A = 2 (the CiA 402 default): after the ramp SWITCH ON DISABLED, no holding torque."""
    rig = rig_factory(LOADED)
    quick_stop(rig, 2)
    assert state_of(rig) is State.SWITCH_ON_DISABLED
    before = rig.drives.true_position("J3")
    rig.step(500)
    assert rig.drives.true_position("J3") == pytest.approx(before - SPEED_MM_S / 2, abs=0.01)


def test_an_estop_with_option_6_keeps_the_lift_held(rig_factory) -> None:
    rig = rig_factory(LOADED)
    rig.sdo_write(NODE, od.QUICK_STOP_OPTION_CODE, 0, 6, size=2, signed=True)
    rig.enable(NODE, PP)
    rig.nmt(NmtCommandSpecifier.ENTER_PRE_OPERATIONAL)  # the e-stop frame 000#8000
    rig.step(50)
    held = rig.drives.true_position("J3")
    rig.step(10_000)
    assert state_of(rig) is State.QUICK_STOP_ACTIVE
    assert rig.drives.true_position("J3") == held


def test_a_dropping_lift_stops_at_its_end_stop(rig_factory) -> None:
    rig = rig_factory(LOADED)
    rig.step(20_000)  # never enabled: 4 mm/s for 20 s, the stop is 55 mm below zero
    p = rig.drives.drive(NODE).physics
    assert rig.drives.true_position("J3") == pytest.approx(p.neg_stop_au)


def test_unloaded_axes_and_the_shipped_config() -> None:
    default = config_from_dict(None)
    assert all(a.backdrive_speed_au_s == 0.0 for a in default.axes)
    shipped = {a.name: a.backdrive_speed_au_s for a in load_config(SHIPPED).axes}
    assert {n for n, v in shipped.items() if v > 0} == {"J3", "J7"}
    with pytest.raises(ConfigError, match="backdrive_speed_mm_s"):
        config_from_dict({"axes": {"J3": {"backdrive_speed_mm_s": -1}}})
    with pytest.raises(ConfigError, match="unknown key"):
        config_from_dict({"axes": {"J4": {"backdrive_speed_mm_s": 1}}})
