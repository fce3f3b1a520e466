"""The joint table of the dual 2-PPPR mechanism: one row per drive, defined once, here.

Every other place (host planning, recording, devices, the virtual drives) imports these facts
instead of writing them out again:

========  =====  =======  ======  ====  =======  =====  =====  ====================
joint     index  node id  kind    unit  scaling  stage  pair   axis
========  =====  =======  ======  ====  =======  =====  =====  ====================
J1        0      1        linear  mm    KYCT125  0      J5     x (feed)
J2        1      2        linear  mm    KYCT125  0      J6     y (lateral)
J3        2      3        linear  mm    KYCT125  0      J7     z (lift, carries the load)
J4        3      4        rotary  deg   KYCT140  0      J8     roll
J5..J8    4..7   5..8     as J1..J4             1      J1..J4
========  =====  =======  ======  ====  =======  =====  =====  ====================

Node ids are the defaults (a configuration may assign others, docs/protocol.md §1). The pose
of the segment has one vocabulary, :data:`POSE_TABLE` (x, y, z mm; yaw, pitch, roll deg):
:data:`POSE_FIELDS`, :data:`POSE_AXES` and :data:`RENAMED_POSE_KEYS` derive from it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from dockctl.protocol import objects as od
from dockctl.protocol.scaling import KYCT125_SCALING, KYCT140_SCALING, AxisKind, AxisScaling

#: Linear (mm) or rotary (degrees). The same enum as :class:`protocol.scaling.AxisKind`
#: (value = 0x2030:08), so a joint's kind and its scaling's kind are one fact.
JointKind = AxisKind

@dataclass(frozen=True)
class PoseField:
    """One of the six numbers of the segment pose.

    Attributes:
        name: the key wherever a pose meets a user or a file (``"yaw_deg"``).
        axis: the bare name (``"yaw"``): the ``jog`` axis, CSV column stems.
        unit: ``"mm"`` or ``"deg"``.
        meaning: what the number is, in words (schemas, help texts).
        former: the key older files used for it (``"alpha_deg"``), or None; a file that still
            spells it is refused with one line naming ``name``.
    """

    name: str
    axis: str
    unit: str
    meaning: str
    former: str | None = None


#: The pose of the segment, defined once: centre position (mm) then attitude (deg), composed
#: R = Rz(yaw)·Ry(pitch)·Rx(roll), segment -> world (docs/kinematics.md).
POSE_TABLE: tuple[PoseField, ...] = (
    PoseField("x_mm", "x", "mm", "segment centre x (mm), docking direction"),
    PoseField("y_mm", "y", "mm", "segment centre y (mm), lateral"),
    PoseField("z_mm", "z", "mm", "segment centre z (mm), up"),
    PoseField("yaw_deg", "yaw", "deg", "rotation about z (deg)", former="alpha_deg"),
    PoseField("pitch_deg", "pitch", "deg", "rotation about y (deg)", former="beta_deg"),
    PoseField("roll_deg", "roll", "deg", "rotation about x (deg)", former="gamma_deg"),
)

#: The six pose keys in pose order: ``("x_mm", "y_mm", "z_mm", "yaw_deg", "pitch_deg",
#: "roll_deg")``.
POSE_FIELDS: tuple[str, ...] = tuple(f.name for f in POSE_TABLE)
#: The six bare pose axes in pose order (``"x"`` … ``"roll"``).
POSE_AXES: tuple[str, ...] = tuple(f.axis for f in POSE_TABLE)
#: Former pose key -> its key now (``"alpha_deg"`` -> ``"yaw_deg"``).
RENAMED_POSE_KEYS: dict[str, str] = {f.former: f.name for f in POSE_TABLE if f.former}


def renamed_pose_key(keys: Iterable[object]) -> tuple[str, str] | None:
    """The first former pose key among ``keys`` and its key now, or None."""
    for key in keys:
        if key in RENAMED_POSE_KEYS:
            return key, RENAMED_POSE_KEYS[key]
    return None

#: The joint axes in stage order.
AXES: tuple[str, ...] = ("x", "y", "z", "roll")

#: Joints per stage.
JOINTS_PER_STAGE = len(AXES)


@dataclass(frozen=True)
class Identity:
    """0x1018:01..03 of a drive product (the serial number 0x1018:04 is per device)."""

    vendor_id: int
    product_code: int
    revision: int


#: The identity each product reports; the host checks it at connect.
IDENTITY: dict[AxisKind, Identity] = {
    AxisKind.LINEAR: Identity(od.KYCT_VENDOR_ID, od.PRODUCT_CODE_LINEAR, od.REVISION_LINEAR),
    AxisKind.ROTARY: Identity(od.KYCT_VENDOR_ID, od.PRODUCT_CODE_ROTARY, od.REVISION_ROTARY),
}

#: Product names by kind (docs and messages).
PRODUCT_NAME: dict[AxisKind, str] = {AxisKind.LINEAR: "KYCT125", AxisKind.ROTARY: "KYCT140"}


@dataclass(frozen=True)
class Joint:
    """One joint (one drive) of the mechanism.

    Attributes:
        name: ``"J1"`` .. ``"J8"``.
        index: 0..7, the joint's place in every per-joint vector.
        node_id: default CANopen node id.
        kind: linear (ball-screw stage) or rotary (worm-gear table).
        unit: ``"mm"`` or ``"deg"`` (positions at every boundary).
        scaling: the drive's count unit (what the host writes to 0x608F/0x6091/0x6092).
        stage: 0 (J1-J4) or 1 (J5-J8).
        pair: name of the joint on the same axis of the other stage.
        axis: ``"x"``, ``"y"``, ``"z"`` or ``"roll"``.
    """

    name: str
    index: int
    node_id: int
    kind: AxisKind
    unit: str
    scaling: AxisScaling
    stage: int
    pair: str
    axis: str

    @property
    def identity(self) -> Identity:
        """0x1018:01..03 the joint's drive product reports."""
        return IDENTITY[self.kind]

    @property
    def product(self) -> str:
        """``"KYCT125"`` or ``"KYCT140"``."""
        return PRODUCT_NAME[self.kind]

    @property
    def carries_load(self) -> bool:
        """A lift (z): the segment's weight back-drives it when its motor is de-energised."""
        return self.axis == "z"


def _build() -> tuple[Joint, ...]:
    joints = []
    for stage in (0, 1):
        for place, axis in enumerate(AXES):
            index = stage * JOINTS_PER_STAGE + place
            rotary = axis == "roll"
            kind = AxisKind.ROTARY if rotary else AxisKind.LINEAR
            pair_index = (index + JOINTS_PER_STAGE) % (2 * JOINTS_PER_STAGE)
            joints.append(
                Joint(
                    name=f"J{index + 1}",
                    index=index,
                    node_id=index + 1,
                    kind=kind,
                    unit="deg" if rotary else "mm",
                    scaling=KYCT140_SCALING if rotary else KYCT125_SCALING,
                    stage=stage,
                    pair=f"J{pair_index + 1}",
                    axis=axis,
                )
            )
    return tuple(joints)


#: J1..J8 in index order.
JOINTS: tuple[Joint, ...] = _build()
#: ``("J1", ..., "J8")``.
JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)
#: ``("mm", "mm", "mm", "deg", ...)`` in joint order.
JOINT_UNITS: tuple[str, ...] = tuple(j.unit for j in JOINTS)
_BY_NAME = {j.name: j for j in JOINTS}


def joint(name_or_index: str | int) -> Joint:
    """The joint named ``"J1"``..``"J8"`` (case-insensitive) or with index 0..7.

    Raises:
        KeyError: no such joint (the message names the value and what is allowed).
    """
    if isinstance(name_or_index, bool):
        raise KeyError(f"joint {name_or_index!r}: expected J1..J8 or 0..7")
    if isinstance(name_or_index, int):
        if 0 <= name_or_index < len(JOINTS):
            return JOINTS[name_or_index]
        raise KeyError(f"joint index {name_or_index} outside 0..{len(JOINTS) - 1}")
    if isinstance(name_or_index, str):
        found = _BY_NAME.get(name_or_index.strip().upper())
        if found is not None:
            return found
    raise KeyError(f"joint {name_or_index!r}: expected one of {', '.join(JOINT_NAMES)}")


__all__ = [
    "AXES",
    "IDENTITY",
    "JOINTS",
    "JOINTS_PER_STAGE",
    "JOINT_NAMES",
    "JOINT_UNITS",
    "POSE_AXES",
    "POSE_FIELDS",
    "POSE_TABLE",
    "PRODUCT_NAME",
    "RENAMED_POSE_KEYS",
    "Identity",
    "Joint",
    "JointKind",
    "PoseField",
    "joint",
    "renamed_pose_key",
]
