"""Our PDO codecs and python-canopen's PdoMap, built from the shipped EDS, agree byte for byte."""

from __future__ import annotations

import canopen
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from protocol_strategies import i32, statuswords, u16, u32

from dockctl import protocol as p
from dockctl.protocol.eds import EDS_PATH


@pytest.fixture(scope="module")
def node() -> canopen.RemoteNode:
    network = canopen.Network()  # never connected
    remote = canopen.RemoteNode(7, str(EDS_PATH))
    network.add_node(remote)
    remote.rpdo.read(from_od=True)
    remote.tpdo.read(from_od=True)
    return remote


@settings(max_examples=200, deadline=None)
@given(u16, st.sampled_from(p.OpMode), i32, u16, st.booleans(), i32, u32)
def test_rpdos_pack_like_python_canopen(
    node, controlword, mode, position, slot, end, target, velocity
) -> None:
    rpdo1, rpdo2, rpdo3 = node.rpdo[1], node.rpdo[2], node.rpdo[3]
    rpdo1[0].raw, rpdo1[1].raw = controlword, mode.value
    assert (rpdo1.cob_id, bytes(rpdo1.data)) == p.encode(p.ControlPdo(7, controlword, mode))
    flags = p.SetpointFlags.END if end else p.SetpointFlags.NONE
    rpdo2[0].raw, rpdo2[1].raw, rpdo2[2].raw = position, slot, int(flags)
    assert (rpdo2.cob_id, bytes(rpdo2.data)) == p.encode(p.SetpointPdo(7, position, slot, flags))
    rpdo3[0].raw, rpdo3[1].raw = target, velocity
    assert (rpdo3.cob_id, bytes(rpdo3.data)) == p.encode(p.TargetPdo(7, target, velocity))


@settings(max_examples=200, deadline=None)
@given(i32, statuswords, u16, st.sampled_from(p.OpMode), st.sampled_from(p.EmcyCode))
def test_tpdos_unpack_like_python_canopen(node, position, statusword, counter, mode, code) -> None:
    can_id, data = p.encode(p.FeedbackPdo(7, position, statusword, counter))
    tpdo1 = node.tpdo[1]
    assert can_id == tpdo1.cob_id
    tpdo1.on_message(can_id, data, 0.0)
    assert [v.raw for v in tpdo1] == [position, statusword, counter]
    can_id, data = p.encode(p.StatusPdo(7, statusword, mode, code))
    tpdo2 = node.tpdo[2]
    assert can_id == tpdo2.cob_id
    tpdo2.on_message(can_id, data, 0.0)
    assert [v.raw for v in tpdo2] == [statusword, mode.value, code.value]
