"""Position fitting: the docking goal from measured targets, and the measured fine alignment.

    from dockctl.host.fitting import load_measurement, fit_measurement, FitOptions
    m = load_measurement("configs/measurements/demo.yaml")   # ConfigError (exit 2) on bad input
    fit = fit_measurement(m, load_mechanism())               # FitError / ReachError (exit 2)
    fit.current_pose, fit.goal_pose, fit.goal_sigma, fit.to_json()
    fit, poses = dock_from_measurement(path, mechanism)      # `dock --goal-from`: the fit and
    poses.standoff_pose, poses.insertion_pose, poses.axis    # the two poses, reach-checked
    result = align(measure, jog, mechanism, AlignSettings())  # AlignmentFault (exit 3)

Format, conventions and choices: docs/fitting.md.
"""

from dockctl.host.fitting.align import (
    AlignIteration,
    AlignResult,
    AlignSettings,
    AlignTarget,
    DockPoses,
    align,
    dock_from_measurement,
    dock_poses,
)
from dockctl.host.fitting.command import run_measure_command
from dockctl.host.fitting.errors import AlignmentFault, FitError
from dockctl.host.fitting.fit import FitOptions, fit_measurement
from dockctl.host.fitting.measurement import (
    FORMAT,
    Accuracy,
    Insertion,
    Measurement,
    Point,
    load_measurement,
)
from dockctl.host.fitting.results import FitResult, GroupFit, PointResidual
from dockctl.host.fitting.rigid import Transform, check_geometry, fit_rigid

__all__ = [
    "FORMAT",
    "Accuracy",
    "AlignIteration",
    "AlignResult",
    "AlignSettings",
    "AlignTarget",
    "AlignmentFault",
    "DockPoses",
    "FitError",
    "FitOptions",
    "FitResult",
    "GroupFit",
    "Insertion",
    "Measurement",
    "Point",
    "PointResidual",
    "Transform",
    "align",
    "check_geometry",
    "dock_from_measurement",
    "dock_poses",
    "fit_measurement",
    "fit_rigid",
    "load_measurement",
    "run_measure_command",
]
