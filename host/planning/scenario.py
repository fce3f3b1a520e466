"""Scenario files: a start pose, a goal pose and (optionally) the mechanism to use.

Format (YAML, mm and degrees)::

    name: demo                       # optional
    mechanism: ../mechanism.yaml     # optional, relative to this file
    frame: ours                      # optional: ours (default) or paper
    start_pose: [500.19, 158.33, 1220.0, 1.5, 1.15, 2.3]   # x, y, z mm, yaw, pitch, roll deg
    goal_pose:  [455.40, 128.25, 1210.0, 0.31, 2.0, 7.9]

With ``frame: paper`` both poses are read in the paper's axes and angle signs (its eq. 3: first
coordinate lateral, second along the segment; pitch positive up) and converted to ours by
``frames.paper_to_ours`` (docs/kinematics.md, "The paper's frame"). ``Scenario`` always holds
poses in our frame; ``frame`` records how the file wrote them.

Used by ``dockctl plan --scenario`` and by the executor.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dockctl.host.configuration.files import find_config
from dockctl.host.configuration.yaml_files import Section, load_yaml_mapping
from dockctl.host.errors import ConfigError, InputError
from dockctl.host.planning.paper_frame import Frame, pose_from_frame
from dockctl.host.planning.pose import Pose


@dataclass(frozen=True)
class Scenario:
    """A docking move.

    Attributes:
        name: free text (the file stem if not given).
        start_pose, goal_pose: poses, mm and deg.
        mechanism_path: the mechanism file named by the scenario (resolved against the
            scenario's directory), or None to use the default.
        source: the scenario file.
        frame: the frame the file wrote its poses in (the poses here are always ours).
    """

    name: str
    start_pose: Pose
    goal_pose: Pose
    mechanism_path: Path | None = None
    source: str = ""
    frame: Frame = Frame.OURS


def _pose(sec: Section, key: str, frame: Frame = Frame.OURS) -> Pose:
    values = sec.list(key)
    if len(values) != 6:
        raise sec.error(
            key, f"expected 6 numbers [x, y, z mm, yaw, pitch, roll deg], got {len(values)}"
        )
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise sec.error(key, f"expected numbers, got {v!r}")
    try:
        return pose_from_frame(values, frame)
    except InputError as err:
        raise sec.error(key, str(err)) from err


def load_scenario(path: str | Path) -> Scenario:
    """Load a scenario YAML file.

    Args:
        path: the file.

    Returns:
        The frozen Scenario (no reachability check here: that needs the mechanism, see
        kinematics.check_reachable).

    Raises:
        ConfigError: missing file, malformed YAML, unknown key, a pose that is not six finite
            numbers.
    """
    path = find_config(f"scenarios/{Path(path).name}", path, option="--scenario").path
    top = Section(load_yaml_mapping(path), path, "")
    name = top.str("name", path.stem)
    mech = top.raw("mechanism", None)
    if mech is not None and not isinstance(mech, str):
        raise top.error("mechanism", f"expected a file path, got {mech!r}")
    frame = Frame(top.str("frame", Frame.OURS.value, choices=[f.value for f in Frame]))
    start = _pose(top, "start_pose", frame)
    goal = _pose(top, "goal_pose", frame)
    top.finish()
    mech_path = (path.parent / mech).resolve() if mech is not None else None
    if mech_path is not None and not mech_path.is_file():
        raise ConfigError(f"{path}: mechanism file {mech!r} not found ({mech_path})")
    return Scenario(
        name=name, start_pose=start, goal_pose=goal, mechanism_path=mech_path, source=str(path),
        frame=frame,
    )
