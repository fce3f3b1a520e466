"""The measured fine alignment, and the poses of a dock from a fit.

Pure functions for the executor: nothing here opens a bus. ``align`` takes a ``measure()``
callable (a new measurement file, e.g. from ``command.run_measure_command``) and a
``jog(delta)``
callable (a pose jog of the mechanism) and loops: fit, remaining error, jog, until within
tolerance or out of iterations; a correction above the bound is a fault.
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from dockctl.host.errors import InputError
from dockctl.host.fitting import defaults
from dockctl.host.fitting.errors import AlignmentFault
from dockctl.host.fitting.fit import FitOptions, fit_measurement
from dockctl.host.fitting.measurement import Measurement, load_measurement
from dockctl.host.fitting.results import FitResult, pose_json
from dockctl.host.fitting.rigid import pose_difference
from dockctl.host.planning.kinematics import check_reachable
from dockctl.host.planning.mechanism import Mechanism
from dockctl.host.planning.pose import POSE_FIELDS, Pose

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class DockPoses:
    """Where ``dock --goal-from`` goes: the standoff pose, then a straight insertion.

    Attributes:
        standoff_pose: the fitted goal (planned to with the optimiser).
        insertion_pose: the contact pose, reached by a slow insertion along ``axis``.
        axis: unit vector (world) of the insertion; the attitude does not change.
        insertion_mm: the insertion length (the standoff), mm.
    """

    standoff_pose: Pose
    insertion_pose: Pose
    axis: tuple[float, float, float]
    insertion_mm: float


def dock_poses(fit: FitResult, mechanism: Mechanism) -> DockPoses:
    """The standoff and insertion poses of a fit, both checked against every joint's stroke.

    Raises:
        ReachError: either pose needs a joint beyond its stroke (naming the joint).
    """
    check_reachable(mechanism, fit.goal_pose.as_array(), "standoff pose")
    check_reachable(mechanism, fit.contact_pose.as_array(), "insertion pose")
    return DockPoses(fit.goal_pose, fit.contact_pose, fit.insertion_axis, fit.standoff_mm)


def dock_from_measurement(path: str | Path, mechanism: Mechanism,
                          options: FitOptions = FitOptions(),
                          encoder_pose: Pose | None = None) -> tuple[FitResult, DockPoses]:
    """``dock --goal-from FILE`` before any motion: load, fit, and the two poses of the dock.

    Raises:
        ConfigError: a bad measurement file; FitError, ReachError: a refused fit (exit 2).
    """
    fit = fit_measurement(load_measurement(path), mechanism, options, encoder_pose)
    return fit, dock_poses(fit, mechanism)


class AlignTarget(enum.Enum):
    """Which fitted pose the alignment drives the segment to."""

    STANDOFF = "standoff"  # the goal: align before the insertion
    CONTACT = "contact"  # the contact pose: align after it


@dataclass(frozen=True)
class AlignSettings:
    """Tolerances and bounds of the fine alignment (mm, deg).

    Attributes:
        tolerance_mm, tolerance_deg: converged means the estimated remaining error after
            the last measurement is within both.
        stop_fraction: the loop stops jogging before ``max_iterations`` only when the
            estimate is within this fraction of the tolerances: with 8 targets at 15 µm the
            estimate is itself uncertain by about the tolerance (0.019 mm 3-D RMS), and
            another jog still helps (docs/fitting.md: 46 of 50 runs truly within 0.02 mm,
            against 34 when stopping at the tolerance itself).
        max_iterations: measurements at most (each may be followed by one jog).
        max_correction_mm, max_correction_deg: a larger correction is a fault, not jogged.
        target: which fitted pose to align to.
        fuse: estimate the remaining error from every measurement so far, each carried
            forward by the jogs made since (a jog is taken to move by what was asked: the
            drives close their loop on 1 µm counts); its noise falls as 1/sqrt(n). If the
            estimate says done while the latest measurement alone is beyond the tolerance
            (jogs that fell short), the older measurements are dropped. False: the latest
            measurement alone.
        fit: options of every fit.
    """

    tolerance_mm: float = defaults.ALIGN_TOLERANCE_MM
    tolerance_deg: float = defaults.ALIGN_TOLERANCE_DEG
    stop_fraction: float = 0.5
    max_iterations: int = defaults.ALIGN_MAX_ITERATIONS
    max_correction_mm: float = defaults.ALIGN_MAX_CORRECTION_MM
    max_correction_deg: float = defaults.ALIGN_MAX_CORRECTION_DEG
    target: AlignTarget = AlignTarget.STANDOFF
    fuse: bool = True
    fit: FitOptions = FitOptions(trials=0)

    def __post_init__(self) -> None:
        for name in ("tolerance_mm", "tolerance_deg", "max_correction_mm",
                     "max_correction_deg"):
            if not getattr(self, name) > 0.0:
                raise InputError(f"align {name} must be > 0, got {getattr(self, name)}")
        if not 0.0 < self.stop_fraction <= 1.0:
            raise InputError(f"align stop_fraction must be in (0, 1], got {self.stop_fraction}")
        if self.max_iterations < 1:
            raise InputError(f"align max_iterations must be >= 1, got {self.max_iterations}")

    def within(self, error_mm: float, error_deg: float, fraction: float | None = None) -> bool:
        """Whether an estimated remaining error is within ``fraction`` of the tolerances
        (default ``stop_fraction``: early enough to stop jogging)."""
        f = self.stop_fraction if fraction is None else fraction
        return error_mm <= f * self.tolerance_mm and error_deg <= f * self.tolerance_deg


@dataclass(frozen=True)
class AlignIteration:
    """One measurement of the alignment.

    Attributes:
        index: 1-based.
        source: the measurement file.
        current_pose, target_pose: fitted from this measurement.
        measured_error_mm: |Δxyz| of target - current of this measurement alone.
        correction: the estimated remaining error, target - current per pose component
            (mm, deg), from every measurement so far (``fuse``): the jog asked for.
        error_mm, error_deg: |Δxyz| and max |Δangle| of the correction.
        jogged: whether the correction was applied.
        max_residual_mm: the fit's largest point residual.
    """

    index: int
    source: str
    current_pose: Pose
    target_pose: Pose
    measured_error_mm: float
    correction: tuple[float, ...]
    error_mm: float
    error_deg: float
    jogged: bool
    max_residual_mm: float

    def to_json(self) -> dict:
        """The record as a JSON-ready dict."""
        return {"index": self.index, "source": self.source,
                "current_pose": pose_json(self.current_pose),
                "target_pose": pose_json(self.target_pose),
                "measured_error_mm": self.measured_error_mm,
                "correction": dict(zip(POSE_FIELDS, self.correction)),
                "error_mm": self.error_mm, "error_deg": self.error_deg, "jogged": self.jogged,
                "max_residual_mm": self.max_residual_mm}


@dataclass(frozen=True)
class AlignResult:
    """Every iteration of an alignment and whether it ended within tolerance."""

    iterations: tuple[AlignIteration, ...]
    converged: bool

    def to_json(self) -> dict:
        """The result as a JSON-ready dict."""
        return {"converged": self.converged, "iterations": [i.to_json() for i in self.iterations]}


def _measured_error(fit: FitResult, settings: AlignSettings) -> np.ndarray:
    """target - current of one fit, (6,) mm and deg."""
    target = fit.goal_pose if settings.target is AlignTarget.STANDOFF else fit.contact_pose
    return pose_difference(target.as_array(), fit.current_pose.as_array())


def _iteration(index: int, fit: FitResult, settings: AlignSettings, measured: np.ndarray,
               estimate: np.ndarray) -> AlignIteration:
    target = fit.goal_pose if settings.target is AlignTarget.STANDOFF else fit.contact_pose
    return AlignIteration(
        index=index, source=fit.source, current_pose=fit.current_pose, target_pose=target,
        measured_error_mm=float(np.linalg.norm(measured[:3])),
        correction=tuple(float(v) for v in estimate),
        error_mm=float(np.linalg.norm(estimate[:3])),
        error_deg=float(np.max(np.abs(estimate[3:]))), jogged=False,
        max_residual_mm=max(r.residual_mm for r in fit.residuals()),
    )


def _inconsistent(settings: AlignSettings, measured: np.ndarray, estimate: np.ndarray) -> bool:
    """The fused estimate says done but this measurement alone is beyond the tolerance.

    The fusion assumes that every jog moved by what was asked; a mechanism that falls short
    would otherwise be declared aligned on the strength of old measurements.
    """
    return (settings.within(float(np.linalg.norm(estimate[:3])),
                            float(np.max(np.abs(estimate[3:]))))
            and (float(np.linalg.norm(measured[:3])) > settings.tolerance_mm
                 or float(np.max(np.abs(measured[3:]))) > settings.tolerance_deg))


def align(measure: Callable[[], str | Path | Measurement], jog: Callable[[Pose], None],
          mechanism: Mechanism, settings: AlignSettings = AlignSettings(),
          encoder_pose: Callable[[], Pose] | None = None) -> AlignResult:
    """Measure, fit, jog by the remaining error; repeat until within tolerance.

    Args:
        measure: returns a new measurement (a file path or a parsed Measurement).
        jog: applies a relative pose jog; its argument is the correction as a Pose of
            increments (mm, deg), added componentwise to the current pose.
        mechanism: for the reach checks of every fit.
        settings: tolerances, bounds and iteration count.
        encoder_pose: if given, every fit is cross-checked against the encoders' pose.

    Returns:
        Every iteration; ``converged`` if the last estimate was within tolerance (an early
        stop needs it within ``stop_fraction`` of it).

    Raises:
        AlignmentFault: a correction above ``max_correction_*`` (nothing jogged), carrying the
            iterations so far.
        FitError, ReachError, ConfigError: a measurement that cannot be fitted.
    """
    records: list[AlignIteration] = []
    errors: list[np.ndarray] = []  # each measurement's error, carried forward by later jogs
    for index in range(1, settings.max_iterations + 1):
        got = measure()
        m = got if isinstance(got, Measurement) else load_measurement(got)
        enc = encoder_pose() if encoder_pose is not None else None
        fit = fit_measurement(m, mechanism, settings.fit, enc)
        measured = _measured_error(fit, settings)
        errors.append(measured)
        estimate = np.mean(errors, axis=0) if settings.fuse else measured
        if _inconsistent(settings, measured, estimate):
            errors, estimate = [measured], measured  # earlier jogs did not move as asked
        it = _iteration(index, fit, settings, measured, estimate)
        logger.info("align %d: error %.4f mm / %.5f deg (measured %.4f mm)", index,
                    it.error_mm, it.error_deg, it.measured_error_mm)
        if settings.within(it.error_mm, it.error_deg):
            records.append(it)
            return AlignResult(tuple(records), converged=True)
        worst = max((estimate, measured), key=lambda e: float(np.linalg.norm(e[:3])))
        worst_mm, worst_deg = float(np.linalg.norm(worst[:3])), float(np.max(np.abs(worst[3:])))
        if worst_mm > settings.max_correction_mm or worst_deg > settings.max_correction_deg:
            records.append(it)  # the bound holds for this measurement alone too: averaging
            raise AlignmentFault(  # must not hide a segment that was knocked away
                f"align iteration {index}: correction {worst_mm:.3f} mm / {worst_deg:.4f} deg "
                f"exceeds the bound {settings.max_correction_mm:g} mm / "
                f"{settings.max_correction_deg:g} deg: not jogged", tuple(records))
        if index == settings.max_iterations:  # a last jog nobody measures would be unverified
            records.append(it)
            break
        jog(Pose.from_sequence(it.correction))
        errors = [e - estimate for e in errors]
        records.append(replace(it, jogged=True))
    last = records[-1]  # the last measurement: within the tolerance itself?
    return AlignResult(tuple(records), settings.within(last.error_mm, last.error_deg, 1.0))
