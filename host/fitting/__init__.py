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

import importlib
import sys
import types
from typing import Any

#: Where each public name lives: imported on first use (PEP 562), so that reading and refusing
#: a measurement file does not first import scipy (``dockctl fit`` refuses a bad file sooner).
_HOME = {
    "AlignIteration": "align", "AlignResult": "align", "AlignSettings": "align",
    "AlignTarget": "align", "DockPoses": "align", "align": "align",
    "dock_from_measurement": "align", "dock_poses": "align",
    "run_measure_command": "command",
    "AlignmentFault": "errors", "FitError": "errors",
    "FitOptions": "fit", "check_encoder_pose": "fit", "fit_measurement": "fit",
    "FORMAT": "measurement", "Accuracy": "measurement", "Insertion": "measurement",
    "Measurement": "measurement", "Point": "measurement", "load_measurement": "measurement",
    "FitResult": "results", "GroupFit": "results", "PointResidual": "results",
    "Transform": "rigid", "check_geometry": "rigid", "fit_rigid": "rigid",
}


class _Package(types.ModuleType):
    """``align`` is both a sub-module and the function it defines: importing the sub-module
    would set the package's ``align`` to the module; the function stays the public name."""

    @property
    def align(self) -> Any:
        return importlib.import_module(f"{__name__}.align").align

    @align.setter
    def align(self, _module: Any) -> None:
        pass  # the import system's binding of the sub-module: ``align`` stays the function


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
    globals()[name] = value
    return value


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
    "check_encoder_pose",
    "check_geometry",
    "dock_from_measurement",
    "dock_poses",
    "fit_measurement",
    "fit_rigid",
    "load_measurement",
    "run_measure_command",
]
