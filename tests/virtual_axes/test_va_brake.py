"""The lifts' holding brake (0x2050, statusword bit 14): engages within its engage time when the
power stage turns off (disable, FAULT, node reset), released while energised; ground truth on
the manual clock (1 kHz drive tick)."""

from __future__ import annotations

from pathlib import Path

import pytest
from va_rig import Rig

from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import SW_BRAKE_ENGAGED, OpMode, State, state_from_statusword
from dockctl.protocol.frames import NmtCommandSpecifier
from dockctl.protocol.pdo import FeedbackPdo
from dockctl.virtual_axes.brake import HoldingBrake
from dockctl.virtual_axes.drive_config import config_from_dict, load_config
from dockctl.virtual_axes.errors import ConfigError

SHIPPED = Path(__file__).resolve().parents[2] / "configs" / "virtual-drives.yaml"
PP = OpMode.PROFILE_POSITION
SPEED_MM_S = 4.0
ENGAGE_S = 0.05
NODE = 3


def braked(brake: bool = True) -> dict:
    return {"axes": {"J3": {"initial_position_mm": 0.0, "backdrive_speed_mm_s": SPEED_MM_S,
                            "brake": brake, "brake_engage_time_s": ENGAGE_S}}}


def statusword(rig: Rig) -> int:
    return rig.sdo_read(NODE, od.STATUSWORD)


def test_the_brake_alone_engages_after_its_engage_time() -> None:
    b = HoldingBrake(True, 3)
    assert b.engaged  # spring-applied: holds at power-on
    b.release()
    assert not b.engaged
    assert [b.hold_tick() for _ in range(4)] == [False, False, False, True]
    none = HoldingBrake(False, 3)
    none.release()
    assert not any(none.hold_tick() for _ in range(10)) and not none.engaged


def test_objects_report_the_brake(rig_factory) -> None:
    rig = rig_factory(braked())
    assert rig.sdo_read(NODE, od.HOLDING_BRAKE, od.HB_FITTED) == 1
    assert rig.sdo_read(NODE, od.HOLDING_BRAKE, od.HB_ENGAGE_TIME_MS) == 50
    assert rig.sdo_read(NODE, od.HOLDING_BRAKE, od.HB_ENGAGED) == 1
    assert statusword(rig) & SW_BRAKE_ENGAGED
    assert rig.sdo_read(1, od.HOLDING_BRAKE, od.HB_FITTED) == 0  # J1: no brake
    assert not rig.sdo_read(1, od.STATUSWORD) & SW_BRAKE_ENGAGED
    rig.enable(NODE, PP)
    rig.step(5)
    assert rig.sdo_read(NODE, od.HOLDING_BRAKE, od.HB_ENGAGED) == 0
    assert not statusword(rig) & SW_BRAKE_ENGAGED


def test_a_disabled_lift_sinks_only_while_the_brake_engages(rig_factory) -> None:
    rig = rig_factory(braked())
    rig.enable(NODE, PP)
    rig.step(100)
    held = rig.drives.true_position("J3")
    rig.control(NODE, 0x0000, PP)  # disable voltage (transition 9): power stage off
    rig.step(2000)
    assert state_from_statusword(statusword(rig)) is State.SWITCH_ON_DISABLED
    assert statusword(rig) & SW_BRAKE_ENGAGED
    sunk = held - rig.drives.true_position("J3")
    assert sunk == pytest.approx(SPEED_MM_S * ENGAGE_S, abs=0.002)  # 0.2 mm, then nothing


def test_without_a_brake_the_lift_sinks_as_before(rig_factory) -> None:
    rig = rig_factory(braked(brake=False))
    rig.enable(NODE, PP)
    rig.step(100)
    held = rig.drives.true_position("J3")
    rig.control(NODE, 0x0000, PP)
    rig.step(1000)
    assert not statusword(rig) & SW_BRAKE_ENGAGED
    assert held - rig.drives.true_position("J3") == pytest.approx(SPEED_MM_S, abs=0.01)


def test_a_fault_engages_the_brake_and_feedback_keeps_coming(rig_factory) -> None:
    """A limit switch trips mid-move: FAULT (no torque), the brake holds; TPDO1 keeps flowing
    in FAULT so a host sees the lift stand."""
    rig = rig_factory(braked())
    rig.enable(NODE, PP)
    rig.step(50)
    rig.drives.faults.trip_limit("J3", positive=False)
    rig.step(300)
    assert state_from_statusword(statusword(rig)) is State.FAULT
    at_fault = rig.drives.true_position("J3")
    rig.take()
    rig.step(1000)
    assert at_fault - rig.drives.true_position("J3") <= SPEED_MM_S * ENGAGE_S + 1e-9
    feedback = [FeedbackPdo.decode(c, d) for c, d in rig.take(0x180 + NODE)]
    assert len(feedback) >= 90  # every 10 ms
    assert all(state_from_statusword(f.statusword) is State.FAULT for f in feedback)
    assert all(f.statusword & SW_BRAKE_ENGAGED for f in feedback)
    assert len({f.position_counts for f in feedback}) == 1


def test_a_node_reset_engages_the_brake(rig_factory) -> None:
    rig = rig_factory(braked())
    rig.enable(NODE, PP)
    rig.step(100)
    held = rig.drives.true_position("J3")
    rig.nmt(NmtCommandSpecifier.RESET_NODE, NODE)  # reboot: no torque, defaults
    rig.step(2000)
    assert held - rig.drives.true_position("J3") <= SPEED_MM_S * ENGAGE_S + 1e-9
    assert rig.sdo_read(NODE, od.HOLDING_BRAKE, od.HB_FITTED) == 1  # hardware: kept
    assert statusword(rig) & SW_BRAKE_ENGAGED


def test_an_energised_lift_holds_with_the_brake_open(rig_factory) -> None:
    rig = rig_factory(braked())
    rig.sdo_write(NODE, od.QUICK_STOP_OPTION_CODE, 0, 6, size=2, signed=True)
    rig.enable(NODE, PP)
    rig.nmt(NmtCommandSpecifier.ENTER_PRE_OPERATIONAL)  # e-stop: QUICK STOP ACTIVE
    rig.step(50)
    held = rig.drives.true_position("J3")
    rig.step(2000)
    assert state_from_statusword(statusword(rig)) is State.QUICK_STOP_ACTIVE
    assert not statusword(rig) & SW_BRAKE_ENGAGED
    assert rig.drives.true_position("J3") == held


def test_brake_config() -> None:
    shipped = {a.name: a for a in load_config(SHIPPED).axes}
    assert {n for n, a in shipped.items() if a.brake_fitted} == {"J3", "J7"}
    assert all(0.0 < a.brake_engage_time_s <= 0.1 for a in shipped.values() if a.brake_fitted)
    assert not any(a.brake_fitted for a in config_from_dict(None).axes)
    with pytest.raises(ConfigError, match="brake="):
        config_from_dict({"axes": {"J3": {"brake": "yes"}}})
    with pytest.raises(ConfigError, match="brake_engage_time_s"):
        config_from_dict({"axes": {"J3": {"brake": True, "brake_engage_time_s": 5}}})


def test_the_true_position_object_is_the_ground_truth(rig_factory) -> None:
    rig = rig_factory(braked(brake=False))
    rig.step(500)  # never enabled: sinking at 4 mm/s
    truth = rig.sdo_read(NODE, od.AXIS_PHYSICS, od.AP_TRUE_POSITION_COUNTS, signed=True)
    # the SDO exchange itself takes a few ticks (4 µm each)
    assert truth == pytest.approx(rig.drives.true_position("J3") * 1000, abs=20)
    assert truth == pytest.approx(-2000, abs=30)
