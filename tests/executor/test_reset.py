"""The reset and the e-stop latch in one process, on the embedded drives of the shipped
configs/virtual-drives.yaml (lifts back-driven at 2 mm/s when de-energised): ground truth from
the drives' mechanics, not from what the host believes."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from dockctl.host.errors import MotionAborted
from dockctl.protocol import objects as od
from dockctl.protocol.cia402 import State

from executor_rig import open_session

SHIPPED = Path(__file__).resolve().parents[2] / "configs" / "virtual-drives.yaml"
LIFTS = ("J3", "J7")


def test_estop_latch_refuses_until_reset_and_reset_keeps_the_lifts(tmp_path, mech, machine_cfg):
    session, rec = open_session(tmp_path, mech, machine_cfg, drives=SHIPPED)
    try:
        session.connect()
        session.refuse_if_latched()  # fresh drives: nothing latched
        session.enable()
        session.axes.nodes[0].sdo[od.ABORT_CONNECTION_OPTION_CODE].raw = 1  # J1 faults on it
        session.safety.trip("test e-stop")
        session.estop_reaction()
        states = {r["joint"]: r["cia402"] for r in session.axes.read_status()}  # by SDO
        assert states["J1"] == "FAULT" and states["J3"] == "QUICK STOP ACTIVE", states
        with pytest.raises(MotionAborted, match=r"E-STOP latched since .* UTC \(\d+ s ago\): "
                           r"e-stop frame on the bus \(NMT command 0x80\).*dockctl reset"):
            session.refuse_if_latched()
        truth = session.backend.true_positions()
        result = {r.joint: r for r in session.reset()}
        time.sleep(1.0)  # a de-energised lift would sink 2 mm meanwhile
        after = session.backend.true_positions()
        for j in LIFTS:
            assert abs(after[j] - truth[j]) < 0.01, (j, truth[j], after[j])
            assert result[j].left is State.QUICK_STOP_ACTIVE and result[j].holding, result[j]
            assert result[j].error == 0, result[j]
        assert result["J1"].found is State.FAULT, result["J1"]
        assert result["J1"].left is State.SWITCH_ON_DISABLED, result["J1"]
        assert all(r.left is State.SWITCH_ON_DISABLED for j, r in result.items()
                   if j not in LIFTS)
        session.refuse_if_latched()  # cleared on every drive
    finally:
        session.close()
        rec.close()
