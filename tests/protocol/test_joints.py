"""The joint table (protocol.joints): one row per drive, pairs, stages, kinds, scalings."""

from __future__ import annotations

import pytest

from dockctl import protocol as p
from dockctl.protocol import joints
from dockctl.protocol import objects as od


def test_the_table_has_eight_joints_in_index_and_node_order() -> None:
    assert joints.JOINT_NAMES == ("J1", "J2", "J3", "J4", "J5", "J6", "J7", "J8")
    assert [j.index for j in joints.JOINTS] == list(range(8))
    assert p.DEFAULT_JOINT_NODE_IDS == tuple(j.node_id for j in joints.JOINTS)
    assert len(set(p.DEFAULT_JOINT_NODE_IDS)) == 8


def test_stages_axes_and_pairs() -> None:
    assert [j.stage for j in joints.JOINTS] == [0, 0, 0, 0, 1, 1, 1, 1]
    assert [j.axis for j in joints.JOINTS] == ["x", "y", "z", "roll"] * 2
    for j in joints.JOINTS:
        partner = joints.joint(j.pair)
        assert partner.pair == j.name
        assert partner.axis == j.axis and partner.stage != j.stage
    assert [j.name for j in joints.JOINTS if j.carries_load] == ["J3", "J7"]


def test_kinds_units_scalings_and_identity() -> None:
    for j in joints.JOINTS:
        rotary = j.axis == "roll"
        assert j.kind is (p.JointKind.ROTARY if rotary else p.JointKind.LINEAR)
        assert j.unit == ("deg" if rotary else "mm") == j.scaling.unit
        assert j.scaling == (p.KYCT140_SCALING if rotary else p.KYCT125_SCALING)
        assert j.scaling.kind is j.kind
        assert j.identity.vendor_id == od.KYCT_VENDOR_ID
        assert j.identity.product_code == (140 if rotary else 125)
        assert j.product == ("KYCT140" if rotary else "KYCT125")
    assert joints.JOINT_UNITS == tuple(j.unit for j in joints.JOINTS)
    assert joints.IDENTITY[p.JointKind.LINEAR] != joints.IDENTITY[p.JointKind.ROTARY]


def test_lookup_by_name_or_index() -> None:
    assert joints.joint("J3") is joints.joint(2) is joints.joint("j3")
    for bad in ("J0", "J9", "x", 8, -1, True, None, 2.0):
        with pytest.raises(KeyError):
            joints.joint(bad)  # type: ignore[arg-type]


def test_pose_vocabulary() -> None:
    assert p.POSE_FIELDS == ("x_mm", "y_mm", "z_mm", "yaw_deg", "pitch_deg", "roll_deg")
