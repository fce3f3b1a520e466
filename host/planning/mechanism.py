"""The dual 2-PPPR mechanism: two 4-axis stages under the segment, loaded from YAML.

The joint table is fixed by the kinematics: J1 feed (x), J2 lateral (y), J3 lift (z), J4 roll
for stage 1; J5-J8 the same for stage 2. Linear joints are in mm, roll joints in degrees; the
YAML keys carry the unit (``half_stroke_mm`` / ``half_stroke_deg`` ...), so a roll joint given in
mm is refused rather than silently misread.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from dockctl.host.configuration.files import find_config
from dockctl.host.configuration.yaml_files import Section, load_yaml_mapping
from dockctl.host.errors import ConfigError, InputError
from dockctl.host.planning.paper_frame import Frame, pose_from_frame
from dockctl.host.planning.pose import POSE_FIELDS, Pose, renamed_pose_message
from dockctl.protocol.joints import JOINT_NAMES, JOINT_UNITS, JOINTS  # noqa: F401 (re-exported)
from dockctl.protocol.joints import renamed_pose_key

MECHANISM_CONFIG = "mechanism.yaml"
"""The default platform (paper Table 4 strokes), found by ``find_config``."""



class Axis(enum.Enum):
    """What a joint moves: a support point along a world axis, or the segment roll."""

    X = "x"
    Y = "y"
    Z = "z"
    ROLL = "roll"




@dataclass(frozen=True)
class JointSpec:
    """One joint: stroke and motion limits in its native unit (mm for x/y/z, deg for roll).

    Attributes:
        name: ``J1`` .. ``J8``.
        stage: 1 or 2.
        axis: the world axis the joint moves its support point along, or ROLL.
        half_stroke: the stroke is ±half_stroke around the zero pose (mm or deg).
        max_velocity: |v| limit (mm/s or deg/s).
        max_accel: |a| limit (mm/s² or deg/s²).
        max_jerk: |jerk| limit (mm/s³ or deg/s³).
    """

    name: str
    stage: int
    axis: Axis
    half_stroke: float
    max_velocity: float
    max_accel: float
    max_jerk: float

    @property
    def unit(self) -> str:
        """``"deg"`` for the roll joints, else ``"mm"``."""
        return "deg" if self.axis is Axis.ROLL else "mm"

    def limit(self, order: int) -> float:
        """The bound on the ``order``-th derivative (0 stroke, 1 v, 2 a, 3 jerk)."""
        return (self.half_stroke, self.max_velocity, self.max_accel, self.max_jerk)[order]


@dataclass(frozen=True)
class Mechanism:
    """The whole platform.

    Attributes:
        name: free text.
        support_x_mm: (stage 1, stage 2) positions of the support points on the segment axis,
            in the segment frame, mm (default ∓1150: 2300 mm apart, symmetric).
        zero_pose: the pose at which every joint reads zero (mid-stroke).
        joints: J1..J8.
        source: the file it was loaded from ("" if built in code).
    """

    name: str
    support_x_mm: tuple[float, float]
    zero_pose: Pose
    joints: tuple[JointSpec, ...]
    source: str = ""

    @property
    def half_span_mm(self) -> float:
        """Half the distance between the support points (the L of 1/cos(pitch)), mm."""
        return 0.5 * (self.support_x_mm[1] - self.support_x_mm[0])

    def limits_array(self) -> np.ndarray:
        """Limits as an array (4, 8): rows stroke, velocity, accel, jerk; native units."""
        return np.array([[j.limit(k) for j in self.joints] for k in range(4)], dtype=float)

    def limits_dict(self) -> dict[str, dict[str, float]]:
        """Limits keyed by joint name with unit-carrying keys (for plan.json)."""
        out = {}
        for j in self.joints:
            u = j.unit
            out[j.name] = {
                f"half_stroke_{u}": j.half_stroke,
                f"max_velocity_{u}_s": j.max_velocity,
                f"max_accel_{u}_s2": j.max_accel,
                f"max_jerk_{u}_s3": j.max_jerk,
            }
        return out


def _read_pose(sec: Section) -> Pose:
    found = renamed_pose_key(sec.data)
    if found is not None:  # a file written before the one vocabulary
        raise sec.error(found[0], renamed_pose_message(sec.data))
    frame = Frame(sec.str("frame", Frame.OURS.value, choices=[f.value for f in Frame]))
    values = [
        sec.float(n, minval=-1e5, maxval=1e5)
        if n.endswith("_mm")
        else sec.float(n, minval=-80.0, maxval=80.0)
        for n in POSE_FIELDS
    ]
    sec.finish()
    try:
        return pose_from_frame(values, frame)
    except InputError as err:
        raise ConfigError(f"{sec.path}: {sec.where}: {err}") from err


def _read_joint(sec: Section, index: int) -> JointSpec:
    joint = JOINTS[index]  # the fixed joint table: name, axis, unit, stage
    name, axis = joint.name, Axis(joint.axis)
    got_name = sec.str("name")
    if got_name != name:
        raise sec.error(
            "name",
            f"joint {index + 1} must be named {name!r} (fixed joint table), got {got_name!r}",
        )
    got_axis = sec.str("axis", choices=[a.value for a in Axis])
    if got_axis != axis.value:
        raise sec.error(
            "axis", f"{name} must be axis {axis.value!r} (fixed joint table), got {got_axis!r}"
        )
    u = joint.unit
    stroke_max = 90.0 if axis is Axis.ROLL else 5000.0
    spec = JointSpec(
        name=name,
        stage=joint.stage + 1,
        axis=axis,
        half_stroke=sec.float(f"half_stroke_{u}", above=0.0, maxval=stroke_max),
        max_velocity=sec.float(f"max_velocity_{u}_s", above=0.0, maxval=1e4),
        max_accel=sec.float(f"max_accel_{u}_s2", above=0.0, maxval=1e5),
        max_jerk=sec.float(f"max_jerk_{u}_s3", above=0.0, maxval=1e6),
    )
    sec.finish()
    return spec


def load_mechanism(path: str | Path | None = None) -> Mechanism:
    """Load and check a mechanism YAML file.

    Args:
        path: the YAML file (default: ``mechanism.yaml`` found by ``find_config``).

    Returns:
        The frozen Mechanism.

    Raises:
        ConfigError: missing file, malformed YAML, unknown or missing key, a value that is not a
            finite number within its bounds, or a joint table not in the fixed J1..J8 order.
    """
    path = find_config(MECHANISM_CONFIG, path, option="--mechanism").path
    top = Section(load_yaml_mapping(path), path, "")
    name = top.str("name", "")
    support = top.section("support_points")
    x1 = support.float("stage1_x_mm", minval=-1e4, maxval=1e4)
    x2 = support.float("stage2_x_mm", minval=-1e4, maxval=1e4)
    if x2 - x1 < 100.0:
        raise support.error(
            "stage2_x_mm", f"must be at least 100 mm beyond stage1_x_mm ({x1}), got {x2}"
        )
    support.finish()
    zero_pose = _read_pose(top.section("zero_pose"))
    raw_joints = top.list("joints")
    if len(raw_joints) != 8:
        raise top.error("joints", f"expected 8 joints J1..J8, got {len(raw_joints)}")
    joints = tuple(
        _read_joint(Section(item, path, f"joints[{i}]"), i) for i, item in enumerate(raw_joints)
    )
    top.finish()
    return Mechanism(
        name=name, support_x_mm=(x1, x2), zero_pose=zero_pose, joints=joints, source=str(path)
    )
